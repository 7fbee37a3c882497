"""How each enforcer's cost grows with the problem (``grfbench scale``): constraint rows and MPC horizon.

Two axes, both on the observations of one recorded run (the ERG's, the paper's four-face pyramid), evenly
subsampled and replayed as :mod:`bench.timing.kernel_layers` does (kernel layer: the compiled step in a compiled
loop; Python-call layer: ``command`` from Python), interleaved in blocks:

* **pyramid**: 4, 8 and 16 faces per foot, outer and inner (:func:`governors.tip.pyramid_faces`): the same
  observations with the pyramid's face normals and coefficient (``friction_faces``, ``mu_s``); rows per
  stance pair ``2 (F + 1)`` = 10, 18, 34 (the MPC has that many per stage);
* **horizon**: the MPC's ``N`` (:data:`HORIZONS`), ``10 N`` rows, ``3 N`` variables;
* **mixed**: rows of three kinds (friction faces, unilateral, force bound, docs/tip.md): the outer pyramids of 4, 8
  and 16 faces (:data:`MIXED_FACES`) with the force bound ``F_max - n_leg . u >= 0`` on, ``2 (F + 2)`` = 12, 20, 36
  rows per stance pair. ``F_max`` is chosen from the data (:func:`bound_force`): the median over the observations
  of the target's largest TIP axial stance force ``max_i n_leg,i . u_i`` (``a = K (x_r - x_p)``), so that the bound
  binds the target on about half the steps. The ratio table (:func:`mixed_ratio_table`) gives each enforcer's cost
  there against its own 10-row cost (the paper's pyramid, no bound) measured in the same run.

The pyramid and horizon axes replay the observations with the bound off (``force_max_N = inf``, the hips not
given): exactly the paper's rows and today's kernels, whatever the recorded run had. The mixed axis needs the
stance hips in the observations (``grfbench scale`` records its run with the bound rows present but never binding,
``force_max_N = 1e9``, so that the hips are observed and the motion is the paper's).

Per enforcer and layer a least-squares line through ``log(median time)`` against ``log(rows)`` (or
``log(N)``) gives the exponent (:func:`fit_exponents`). The pyramids are checked for consistency on the
same forces (:func:`consistency_table`): the target's TIP forces violate the pyramids in the order the sets
nest (outer 4 <= outer 8 <= outer 16 <= cone <= inner 16 <= inner 8 <= inner 4 steps: more outer faces a
tighter set, never a looser one; more inner faces a looser set inside the cone), and every enforcer that
keeps its rows stays within its pyramid's bound on the Euclidean friction ratio ``|u_t| / u_z``
(``mu_s / cos(pi / F)`` outer, ``mu_s`` inner). On the mixed axis every strict enforcer (:data:`STRICT_ENFORCERS`)
also keeps its faces and the force-bound rows, ``n_leg . u <= F_max + FORCE_TOL_N``, on every step it claims.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pandas as pd

import governors
from bench.timing.kernel_layers import build_kernels, kernel_replay, median_ns
from bench.timing.kernel_loops import pack_observations
from bench.timing.replay import replay_timing
from governors import tip
from governors.base import Observation
from plant.exceptions import InputError

PYRAMIDS: tuple[tuple[int, str], ...] = tuple((n, kind) for kind in tip.PYRAMID_KINDS for n in tip.PYRAMID_FACE_COUNTS)
"""The pyramids of the rows axis: (faces per foot, outer | inner)."""
MIXED_FACES: tuple[int, ...] = tuple(tip.PYRAMID_FACE_COUNTS)
"""The outer pyramids of the mixed axis (faces per foot), each with the force bound: 12, 20, 36 rows."""
REFERENCE_PYRAMID = (tip.FACES_PER_FOOT, "outer")
"""The 10-row configuration (the paper's pyramid, no bound) the mixed axis' ratios are taken against."""
HORIZONS: tuple[int, ...] = (5, 10, 20, 40)
"""The MPC horizons of the horizon axis."""
DEFAULT_OBSERVATIONS = 1000
"""Replayed observations per configuration (``--observations``)."""
DEFAULT_REPETITIONS = 3
"""Passes over them (``--repetitions``)."""
FORCE_TOL_N = 1e-4
"""Allowance on every face row for solver tolerances [N]: ``c_k u_x + s_k u_y - mu u_z <= FORCE_TOL_N`` on every
step. OSQP stops at a residual of ``eps_abs + eps_rel |A x|`` (1e-6 + 1e-6 x ~20 N, about 2e-5 N: the ``qp``
enforcer's faces miss by up to 2.1e-5 N on slippery); the exact active sets miss by rounding only. The same
1e-4 N as tests/governors/test_pyramid_faces.py. Forces within the faces are within the ratio bound (the corners'
radius)."""
STRICT_ENFORCERS = ("erg_recover", "qp", "mpc")
"""Enforcers that keep their rows on every step they do not fall back (the literal ``erg`` need not: Algorithm 1
lets ``x_w`` cross the boundary, docs/erg.md); their commanded forces are checked against the ratio bound."""


def make_factory(label: str, **options: Any) -> Callable[[], Any]:
    """A factory of the enforcer ``NAME`` or ``NAME:SOLVER`` with ``options``."""
    return functools.partial(governors.make, label, **options)


def with_pyramid(observations: Sequence[Observation], n_faces: int, kind: str, mu_s: float) -> list[Observation]:
    """The observations with the pyramid ``(n_faces, kind)`` for the friction coefficient ``mu_s``: its face
    normals as ``friction_faces`` and its face coefficient as ``mu_s`` (as the harness passes ``[model]``)."""
    faces = tip.pyramid_faces(n_faces, kind)
    mu = tip.face_coefficient(mu_s, n_faces, kind)
    return [dataclasses.replace(o, friction_faces=faces, mu_s=mu) for o in observations]


def without_bound(observations: Sequence[Observation]) -> list[Observation]:
    """The observations with the force bound off (``force_max_N = inf``, the hips not given): the paper's rows."""
    from governors.base import NO_HIPS

    return [o if not math.isfinite(o.force_max_N) else dataclasses.replace(o, force_max_N=math.inf,
                                                                            stance_hips=NO_HIPS)
            for o in observations]


def has_hips(observations: Sequence[Observation]) -> bool:
    """True if every observation gives finite stance hips (what the mixed axis needs)."""
    return all(np.isfinite(np.asarray(o.stance_hips, dtype=float)).all() for o in observations)


def axial_forces(observations: Sequence[Observation], u: np.ndarray) -> np.ndarray:
    """The axial stance forces ``n_leg,i . u_i`` (n, 2) [N] of the forces ``u`` (n, 2, 3), the legs' axes from each
    observation's stance feet to its hips (:func:`governors.tip.leg_axes`)."""
    out = np.full(u.shape[:2], np.nan)
    for i, o in enumerate(observations):
        out[i] = (tip.leg_axes(o.stance_feet, o.stance_hips) * u[i]).sum(axis=1)
    return out


def bound_force(observations: Sequence[Observation]) -> float:
    """The mixed axis' ``F_max`` [N]: the median over the observations of the target's largest TIP axial stance
    force ``max_i n_leg,i . u_i`` (the unconstrained ``a = K (x_r - x_p)``), rounded to 1e-3 N; the target then
    exceeds it on about half the steps, so the bound binds on part of them."""
    axial = np.nanmax(axial_forces(observations, target_forces(observations)), axis=1)
    axial = axial[np.isfinite(axial)]
    if not axial.size:
        raise InputError("observations", "no finite target force", "a recorded run with stance steps")
    return round(float(np.median(axial)), 3)


def with_mixed_rows(observations: Sequence[Observation], n_faces: int, mu_s: float,
                    force_max_N: float) -> list[Observation]:
    """The observations with the outer pyramid of ``n_faces`` and the force bound ``force_max_N`` [N] on (the
    observations' own hips): ``2 (n_faces + 2)`` rows of three kinds."""
    return [dataclasses.replace(o, force_max_N=float(force_max_N))
            for o in with_pyramid(observations, n_faces, "outer", mu_s)]


@dataclass(frozen=True)
class ScaleResult:
    """Every measurement of ``grfbench scale``: ``timing`` one row per (axis, configuration, enforcer, layer),
    ``fits`` the exponents, ``consistency`` the pyramid checks; ``errors`` the enforcers that failed."""

    timing: pd.DataFrame
    fits: pd.DataFrame
    consistency: pd.DataFrame
    errors: dict[str, str]
    force_max_N: float = math.nan
    """The mixed axis' ``F_max`` [N] (:func:`bound_force`; NaN without the axis)."""

    @property
    def mixed(self) -> pd.DataFrame:
        """The mixed axis' ratio table (:func:`mixed_ratio_table`)."""
        return mixed_ratio_table(self.timing)


def _timing_rows(axis: str, config: Mapping[str, Any], rows: int, kernel: Mapping[str, Any],
                 calls: Mapping[str, np.ndarray]) -> list[dict]:
    out = []
    for label, samples in kernel.items():
        out.append({"axis": axis, **config, "rows": rows, "enforcer": label, "layer": "kernel",
                    "median_us": median_ns(samples.ns) / 1e3, "p99_us": float(np.percentile(samples.ns, 99)) / 1e3,
                    "calls": int(samples.ns.size)})
    for label, ns in calls.items():
        if np.size(ns):
            out.append({"axis": axis, **config, "rows": rows, "enforcer": label, "layer": "python call",
                        "median_us": median_ns(ns) / 1e3, "p99_us": float(np.percentile(ns, 99)) / 1e3,
                        "calls": int(np.size(ns))})
    return out


def time_configuration(observations: Sequence[Observation], factories: Mapping[str, Callable[[], Any]], *,
                       repetitions: int, block_size: int) -> tuple[dict, dict, dict[str, str]]:
    """Kernel and Python-call samples of every enforcer on ``observations`` (one configuration)."""
    arrays = pack_observations(observations)
    kernels = build_kernels(factories, arrays, observations[0])
    kernel = kernel_replay(kernels, arrays.n, repetitions=repetitions, block_size=block_size)
    replayed = replay_timing(observations, dict(factories), repetitions=repetitions, block_size=block_size,
                             reference="erg")
    return kernel, dict(replayed.call_ns), dict(replayed.errors)


def commanded_forces(observations: Sequence[Observation], factory: Callable[[], Any]) -> tuple[np.ndarray, np.ndarray]:
    """``(grf (n, 2, 3) [N], kept (n,))``: the TIP forces the enforcer commands on ``observations`` (NaN without
    a prediction), and the steps on which it claims its rows: neither a fallback nor a model it reports
    infeasible (``erg_recover``'s ``model_infeasible``: the CoM outside the support, no feasible point)."""
    enforcer = factory()
    enforcer.reset(observations[0])
    grf = np.full((len(observations), 2, 3), np.nan)
    kept = np.zeros(len(observations), bool)
    for i, o in enumerate(observations):
        cmd = enforcer.command(o)
        kept[i] = not cmd.fallback and "infeasible" not in cmd.status
        if cmd.grf is not None:
            grf[i] = cmd.grf
    return grf, kept


def target_forces(observations: Sequence[Observation]) -> np.ndarray:
    """The TIP forces (n, 2, 3) [N] of the unconstrained target ``a = K (x_r - x_p)`` (enforcer-independent)."""
    from governors.tip_fast import grf_from_acceleration

    out = np.full((len(observations), 2, 3), np.nan)
    u = np.empty((2, 3))
    for i, o in enumerate(observations):
        if grf_from_acceleration(o.x_p, o.stance_feet, o.K @ (o.x_r - o.x_p), o.mass, u):
            out[i] = u
    return out


def violated_steps(u: np.ndarray, n_faces: int | None, kind: str, mu_s: float, tol_N: float = 0.0) -> int:
    """Steps whose forces ``u`` (n, 2, 3) violate a face of the pyramid (``n_faces`` None: the cone) by more than
    ``tol_N``."""
    ok = np.isfinite(u).all(axis=(1, 2))
    u = u[ok]
    if n_faces is None:
        margin = mu_s * u[..., 2] - np.hypot(u[..., 0], u[..., 1])
    else:
        faces = tip.pyramid_faces(n_faces, kind)
        mu = tip.face_coefficient(mu_s, n_faces, kind)
        margin = (mu * u[..., 2:3] - (u[..., 0:1] * faces[:, 0] + u[..., 1:2] * faces[:, 1])).min(axis=-1)
    return int(np.count_nonzero((margin < -tol_N).any(axis=1)))


def ratio_bound(mu_s: float, n_faces: int, kind: str) -> float:
    """The largest Euclidean friction ratio ``|u_t| / u_z`` the pyramid admits: its corners' radius."""
    mu = tip.face_coefficient(mu_s, n_faces, kind)
    return mu / math.cos(math.pi / n_faces)


def consistency_table(observations: Sequence[Observation], labels: Sequence[str], mu_s: float,
                      factories: Callable[[str], Callable[[], Any]] = make_factory) -> pd.DataFrame:
    """The pyramid checks (module docstring): per pyramid the target's violated steps and whether they fall in
    the nesting order; per enforcer the largest commanded friction ratio against the pyramid's bound."""
    target = target_forces(observations)
    order = ([(n, "outer") for n in tip.PYRAMID_FACE_COUNTS] + [(None, "cone")]
             + [(n, "inner") for n in reversed(tip.PYRAMID_FACE_COUNTS)])
    counts = [violated_steps(target, n, kind, mu_s) for n, kind in order]
    nested = all(a <= b for a, b in zip(counts, counts[1:]))
    rows = [{"check": "target violated steps", "faces": "cone" if n is None else n, "pyramid": kind, "enforcer": "",
             "value": float(c), "bound": math.nan,
             "ok": nested} for (n, kind), c in zip(order, counts)]
    for n, kind in PYRAMIDS:
        obs = with_pyramid(observations, n, kind, mu_s)
        bound = ratio_bound(mu_s, n, kind)
        for label in labels:
            grf, kept = commanded_forces(obs, factories(label))
            u = grf[kept]
            u = u[np.isfinite(u).all(axis=(1, 2)) & (u[..., 2] > 0).all(axis=1)]
            tangential = np.hypot(u[..., 0], u[..., 1])
            ratio = float((tangential / u[..., 2]).max()) if u.size else math.nan
            # kept within the pyramid: every face row to the solver tolerance (a face missed by e N moves a corner
            # of an F-face pyramid out by e / sin(pi / F), so the ratio bound itself is checked only through the faces)
            faces = tip.pyramid_faces(n, kind)
            mu = tip.face_coefficient(mu_s, n, kind)
            excess = (float((u[..., 0:1] * faces[:, 0] + u[..., 1:2] * faces[:, 1] - mu * u[..., 2:3]).max())
                      if u.size else math.nan)
            strict = label.partition(":")[0] in STRICT_ENFORCERS
            rows.append({"check": "max friction ratio", "faces": n, "pyramid": kind, "enforcer": label,
                         "value": ratio, "bound": bound,
                         "ok": (excess <= FORCE_TOL_N) if strict else None})
    return pd.DataFrame(rows)


def mixed_consistency(observations: Sequence[Observation], labels: Sequence[str], mu_s: float, force_max_N: float,
                      faces_axis: Sequence[int] = MIXED_FACES,
                      factories: Callable[[str], Callable[[], Any]] = make_factory) -> pd.DataFrame:
    """The mixed axis' checks: the target's steps beyond ``F_max`` (the bound binds on part of the steps: neither
    none nor all), and per pyramid and strict enforcer the largest excess of a kept step over its rows: a friction
    face ``c_k u_x + s_k u_y - mu u_z`` and the force bound ``n_leg . u - F_max``, each within :data:`FORCE_TOL_N`."""
    target = np.nanmax(axial_forces(observations, target_forces(observations)), axis=1)
    finite = target[np.isfinite(target)]
    beyond = int(np.count_nonzero(finite > force_max_N))
    rows = [{"check": "target steps beyond F_max", "faces": "", "pyramid": "mixed", "enforcer": "",
             "value": float(beyond), "bound": float(finite.size), "ok": 0 < beyond < finite.size}]
    for n in faces_axis:
        obs = with_mixed_rows(observations, n, mu_s, force_max_N)
        faces = tip.pyramid_faces(n, "outer")
        for label in labels:
            if label.partition(":")[0] not in STRICT_ENFORCERS:
                continue
            grf, kept = commanded_forces(obs, factories(label))
            ok = kept & np.isfinite(grf).all(axis=(1, 2))
            u = grf[ok]
            face = (float((u[..., 0:1] * faces[:, 0] + u[..., 1:2] * faces[:, 1] - mu_s * u[..., 2:3]).max())
                    if u.size else math.nan)
            axial = axial_forces([o for o, k in zip(obs, ok) if k], u)
            bound = float(axial.max() - force_max_N) if u.size else math.nan
            rows.append({"check": "max face excess (mixed)", "faces": n, "pyramid": "mixed", "enforcer": label,
                         "value": face, "bound": FORCE_TOL_N, "ok": bool(face <= FORCE_TOL_N)})
            rows.append({"check": "max force-bound excess", "faces": n, "pyramid": "mixed", "enforcer": label,
                         "value": bound, "bound": FORCE_TOL_N, "ok": bool(bound <= FORCE_TOL_N)})
    return pd.DataFrame(rows)


MIXED_RATIO_COLUMNS = ("enforcer", "layer", "median_us_10", "median_us_12", "ratio_12", "median_us_20", "ratio_20",
                       "median_us_36", "ratio_36")


def mixed_ratio_table(timing: pd.DataFrame) -> pd.DataFrame:
    """Per enforcer and layer: the median cost [us] at each row count of the mixed axis (12, 20, 36) and its ratio to
    the same enforcer's median in the same layer at 10 rows (the pyramid axis' paper pyramid, no bound), both from
    the same ``timing`` (one run); empty without the mixed axis."""
    if timing.empty or "axis" not in timing or not (timing["axis"] == "mixed").any():
        return pd.DataFrame(columns=list(MIXED_RATIO_COLUMNS))
    base = timing[(timing["axis"] == "pyramid") & (timing["faces"] == REFERENCE_PYRAMID[0])
                  & (timing["pyramid"] == REFERENCE_PYRAMID[1])]
    base = base.set_index(["enforcer", "layer"])["median_us"]
    mixed = timing[timing["axis"] == "mixed"]
    out = []
    for (label, layer), g in mixed.groupby(["enforcer", "layer"], sort=False):
        ref = float(base.get((label, layer), math.nan))
        row = {"enforcer": label, "layer": layer, "median_us_10": ref}
        for rows, median in zip(g["rows"].astype(int), g["median_us"].astype(float)):
            row[f"median_us_{rows}"] = median
            row[f"ratio_{rows}"] = median / ref if ref > 0 else math.nan
        out.append(row)
    frame = pd.DataFrame(out)
    extra = [c for c in frame.columns if c not in MIXED_RATIO_COLUMNS]
    return frame.reindex(columns=[*MIXED_RATIO_COLUMNS, *extra])


def fit_exponents(timing: pd.DataFrame) -> pd.DataFrame:
    """Per (axis, enforcer, layer) the slope of ``log(median_us)`` against ``log(rows)`` (pyramid axis, every
    pyramid; mixed axis, its three row counts) or ``log(horizon)`` (horizon axis), with the points it used; NaN with
    fewer than two sizes."""
    rows = []
    for (axis, label, layer), g in timing.groupby(["axis", "enforcer", "layer"], sort=False):
        by_rows = axis != "horizon"
        x = g["rows"] if by_rows else g["horizon"]
        x, y = np.log(x.to_numpy(float)), np.log(g["median_us"].to_numpy(float))
        ok = np.isfinite(x) & np.isfinite(y)
        slope = float(np.polyfit(x[ok], y[ok], 1)[0]) if np.unique(x[ok]).size >= 2 else math.nan
        rows.append({"axis": axis, "enforcer": label, "layer": layer, "against": "rows" if by_rows else "N",
                     "exponent": slope, "points": int(ok.sum())})
    return pd.DataFrame(rows)


def _check_distinct(field: str, values: list) -> None:
    """Refuse a size given twice: its rows would be duplicated and the fit would have fewer distinct sizes."""
    repeated = sorted({repr(v) for v in values if values.count(v) > 1})
    if repeated:
        raise InputError(field, values, f"distinct values ({', '.join(repeated)} repeats)")


def scale(observations: Sequence[Observation], labels: Sequence[str], mpc_labels: Sequence[str], mu_s: float, *,
          max_observations: int | None = DEFAULT_OBSERVATIONS, repetitions: int = DEFAULT_REPETITIONS,
          block_size: int = 50, horizons: Sequence[int] = HORIZONS, pyramids: Sequence[tuple[int, str]] = PYRAMIDS,
          mixed: Sequence[int] | None = None, force_max_N: float | None = None,
          options: Mapping[str, Mapping[str, Any]] | None = None, progress: bool = False) -> ScaleResult:
    """Measure the axes (module docstring) on ``observations`` (a recorded run with the four-face pyramid).

    Parameters
    ----------
    labels : the enforcers of the pyramid axis (``NAME`` or ``NAME:SOLVER``, plus ``none`` as the floor);
    mpc_labels : the MPC backends of the horizon axis (``mpc:gi_numba`` has a kernel);
    mu_s : the plant's friction coefficient (the pyramids' coefficients are derived from it);
    mixed : the outer pyramids of the mixed axis (``()``: no mixed axis; None: :data:`MIXED_FACES` if the
        observations give the stance hips, which the axis needs, else none);
    force_max_N : its ``F_max`` [N] (None: :func:`bound_force` of the observations);
    options : per label, extra enforcer options (``--option``).
    """
    from bench.timing.replay import subsample

    _check_distinct("horizons", list(horizons))
    _check_distinct("pyramids", [tuple(p) for p in pyramids])
    recorded = subsample(list(observations), max_observations)
    if not recorded:
        raise InputError("observations", "[]", "a recorded run with at least one observation")
    mixed = (MIXED_FACES if has_hips(recorded) else ()) if mixed is None else tuple(mixed)
    _check_distinct("mixed", list(mixed))
    obs = without_bound(recorded)  # the pyramid and horizon axes: exactly the paper's rows
    if mixed and not has_hips(recorded):
        raise InputError("observations", "no stance hips", "a recorded run whose observations give the stance hips "
                         "(the mixed axis' force bound; record with the bound on, e.g. force_max_N = 1e9)")
    f_max = (bound_force(recorded) if force_max_N is None else float(force_max_N)) if mixed else math.nan
    options = {k: dict(v) for k, v in (options or {}).items()}
    errors: dict[str, str] = {}
    timing_rows: list[dict] = []
    configs = [("pyramid", {"faces": n, "pyramid": kind, "horizon": math.nan}, with_pyramid(obs, n, kind, mu_s),
                {label: make_factory(label, **options.get(label.partition(":")[0], {})) for label in labels})
               for n, kind in pyramids]
    configs += [("horizon", {"faces": tip.FACES_PER_FOOT, "pyramid": "outer", "horizon": N}, obs,
                 {label: make_factory(label, **{**options.get("mpc", {}), "horizon": N}) for label in mpc_labels})
                for N in horizons]
    configs += [("mixed", {"faces": n, "pyramid": "outer", "horizon": math.nan},
                 with_mixed_rows(recorded, n, mu_s, f_max),
                 {label: make_factory(label, **options.get(label.partition(":")[0], {})) for label in labels})
                for n in mixed]
    bar = _progress(len(configs), progress)
    for axis, config, config_obs, factories in configs:
        if axis in ("pyramid", "mixed"):
            rows = tip.n_rows(config_obs[0].friction_faces, config_obs[0].n_bound_rows)
        else:
            rows = tip.N_ROWS * int(config["horizon"])
        kernel, calls, errs = time_configuration(config_obs, factories, repetitions=repetitions, block_size=block_size)
        errors.update({f"{label} ({axis} {config})": e for label, e in errs.items()})
        timing_rows += _timing_rows(axis, config, rows, kernel, {k: v for k, v in calls.items() if k not in errs})
        bar.update(1)
    bar.close()
    timing = pd.DataFrame(timing_rows)
    strict = [label for label in labels if label != "none"]
    factory_of = lambda label: make_factory(label, **options.get(label.partition(":")[0], {}))  # noqa: E731
    consistency = consistency_table(obs, strict, mu_s, factory_of)
    if mixed:
        consistency = pd.concat([consistency, mixed_consistency(recorded, strict, mu_s, f_max, mixed, factory_of)],
                                ignore_index=True)
    return ScaleResult(timing=timing, fits=fit_exponents(timing), consistency=consistency, errors=errors,
                       force_max_N=f_max)


def _progress(total: int, enabled: bool):
    if enabled:
        from tqdm import tqdm

        return tqdm(total=total, desc="scaling configurations", unit="config", leave=False)

    class _NoBar:
        def update(self, n: int = 1) -> None:
            pass

        def close(self) -> None:
            pass

    return _NoBar()
