"""The ``[randomize]`` scenario table: what one trial of ``grfbench robust`` draws, and the draws themselves.

A robustness map runs many *trials* per cell of a grid (docs/benchmark.md, "Robustness maps"). What varies
from one trial to the next is declared in the scenario::

    [randomize]
    com_offset_m = [0.0, 0.02, 0.0]   # half-widths of a uniform draw added to initial.com_offset_m [m]
    push_t_s = 0.1                    # each push starts at its t_s + U(-0.1, 0.1) s
    push_cone_deg = 20.0              # each push's direction uniform in a 20 deg cone about its own
    push_yaw_deg = 0.0                # or: turned about the vertical by U(-w, w) deg (horizontal pushes stay so)
    sensing_seed = true               # each trial its own [run] seed (the sensor noise's draws)

Every randomised quantity is realised as an ordinary scenario key (``initial.com_offset_m``,
``events[i].t_s``, ``events[i].force_N``, ``run.seed``), so a trial is the scenario with a few ``--set`` overrides
and can be rerun alone with ``grfbench run``. A plain ``run`` / ``compare`` / ``sweep`` ignores the table: it runs
the nominal scenario.

Common random numbers: the draws of trial ``k`` of a cell depend only on ``(seed, cell, k)``, never on
the enforcer, so every enforcer meets the same disturbances, and a paired comparison (McNemar) is
possible. Each randomised quantity has its own random stream (:data:`STREAMS`, append-only), so declaring
one more quantity leaves the draws of the others unchanged; the cell enters through the text of its
coordinates (:func:`cell_key`), so adding values to a grid leaves the draws of the existing cells unchanged.

A push's magnitude is never drawn: it is what a map varies (``--vary events[0].force_magnitude_N=...``); the
direction draws keep it. A width is checked against the scenario when it is parsed: a window that would move
a push outside the run, a push draw without a push, a seed draw without sensor noise are errors naming the key.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from plant.exceptions import ScenarioError

#: Random stream of each randomised quantity: the index is part of its seed, so never reorder or reuse one.
STREAMS: dict[str, int] = {"com_offset_m": 0, "push_t_s": 1, "push_cone_deg": 2, "push_yaw_deg": 3, "sensing_seed": 4}

#: The keys of ``[randomize]``, in the order of their streams.
RANDOMIZE_KEYS: tuple[str, ...] = tuple(sorted(STREAMS, key=STREAMS.get))

#: Their defaults (nothing drawn): the ``[randomize]`` entry of :data:`bench.scenario.DEFAULTS`.
RANDOMIZE_DEFAULTS: dict[str, Any] = {"com_offset_m": [0.0, 0.0, 0.0], "push_t_s": 0.0, "push_cone_deg": 0.0,
                                      "push_yaw_deg": 0.0, "sensing_seed": False}

MAX_CONE_DEG = 90.0
"""Widest push cone and yaw fan, half-angle [deg] (a hemisphere about the nominal direction)."""

SEED_LIMIT = 2**31 - 1
"""A drawn ``run.seed`` lies in ``[0, SEED_LIMIT)``."""


@dataclass(frozen=True)
class Randomize:
    """The parsed ``[randomize]`` table (every width zero: nothing is drawn).

    Attributes
    ----------
    com_offset_m : tuple of 3 floats
        Half-widths ``(w_x, w_y, w_z)`` [m] of the uniform draw ``U(-w, w)`` added, per axis, to the
        scenario's ``initial.com_offset_m`` (the body's initial displacement from its standing pose above
        the feet, world frame).
    push_t_s : float
        Half-width ``w`` [s] of the window of every push: it starts at its ``t_s + U(-w, w)`` (one draw
        per push).
    push_cone_deg : float
        Half-angle [deg] of the cone about each push's nominal direction: the force points uniformly
        (in solid angle) within it, its magnitude kept.
    push_yaw_deg : float
        Half-width [deg] of a turn of each push's force about the world vertical, ``U(-w, w)`` (a horizontal
        push stays horizontal); not with ``push_cone_deg``.
    sensing_seed : bool
        Each trial draws its own ``[run] seed``, so the sensor noise differs from trial to trial (the same
        for every enforcer).
    """

    com_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    push_t_s: float = 0.0
    push_cone_deg: float = 0.0
    push_yaw_deg: float = 0.0
    sensing_seed: bool = False

    @property
    def active(self) -> bool:
        """True when a trial draws anything."""
        return any(w > 0.0 for w in self.com_offset_m) or self.pushes or self.sensing_seed

    @property
    def pushes(self) -> bool:
        """True when a trial draws something of the pushes."""
        return self.push_t_s > 0.0 or self.push_cone_deg > 0.0 or self.push_yaw_deg > 0.0

    def describe(self) -> list[str]:
        """One line per randomised quantity, for reports."""
        lines = []
        if any(w > 0.0 for w in self.com_offset_m):
            widths = ", ".join(f"{w:g}" for w in self.com_offset_m)
            lines.append(f"initial CoM offset: nominal `initial.com_offset_m` + U(-w, w) per axis, w = [{widths}] m")
        if self.push_t_s > 0.0:
            lines.append(f"push time: each push's `t_s` + U(-w, w), w = {self.push_t_s:g} s")
        if self.push_cone_deg > 0.0:
            lines.append(f"push direction: uniform (in solid angle) within {self.push_cone_deg:g} deg of each push's "
                         "nominal direction, magnitude kept")
        if self.push_yaw_deg > 0.0:
            lines.append("push direction: each push turned about the vertical by U(-w, w), "
                         f"w = {self.push_yaw_deg:g} deg, magnitude kept")
        if self.sensing_seed:
            lines.append("sensor noise: each trial its own `run.seed`")
        return lines

    def to_table(self) -> dict[str, Any]:
        """The table as it would be written in TOML (only non-default keys)."""
        out: dict[str, Any] = {}
        if any(w > 0.0 for w in self.com_offset_m):
            out["com_offset_m"] = list(self.com_offset_m)
        for key in ("push_t_s", "push_cone_deg", "push_yaw_deg"):
            if getattr(self, key) > 0.0:
                out[key] = getattr(self, key)
        if self.sensing_seed:
            out["sensing_seed"] = True
        return out


def parse_randomize(source: str, table: Mapping[str, Any]) -> Randomize:
    """Validate a ``[randomize]`` table.

    Raises
    ------
    ScenarioError
        Naming ``randomize.KEY`` for an unknown key or a bad value (widths are finite and >= 0).
    """
    for key in table:
        if key not in STREAMS:
            raise ScenarioError(source, f"randomize.{key}", table[key],
                                f"a key of [randomize], one of: {', '.join(RANDOMIZE_KEYS)}")
    widths = table.get("com_offset_m", [0.0, 0.0, 0.0])
    if isinstance(widths, np.ndarray):
        widths = widths.tolist()
    if not isinstance(widths, (list, tuple)) or len(widths) != 3:
        raise ScenarioError(source, "randomize.com_offset_m", widths, "a list of 3 half-widths >= 0 [m]")
    checked = []
    for i, w in enumerate(widths):
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w < 0.0:
            raise ScenarioError(source, f"randomize.com_offset_m[{i}]", w, "a finite half-width >= 0 [m]")
        checked.append(float(w))
    scalars = {}
    for key, (top, unit) in {"push_t_s": (math.inf, "s"), "push_cone_deg": (MAX_CONE_DEG, "deg"),
                             "push_yaw_deg": (MAX_CONE_DEG, "deg")}.items():
        w = table.get(key, 0.0)
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or not 0.0 <= w <= top:
            bound = f" and <= {top:g}" if math.isfinite(top) else ""
            raise ScenarioError(source, f"randomize.{key}", w, f"a finite half-width >= 0{bound} [{unit}]")
        scalars[key] = float(w)
    if scalars["push_cone_deg"] > 0.0 and scalars["push_yaw_deg"] > 0.0:
        raise ScenarioError(source, "randomize.push_yaw_deg", scalars["push_yaw_deg"],
                            "0 when randomize.push_cone_deg is set (one direction draw per push: a cone or a yaw fan)")
    seeded = table.get("sensing_seed", False)
    if not isinstance(seeded, bool):
        raise ScenarioError(source, "randomize.sensing_seed", seeded, "true or false")
    return Randomize(com_offset_m=(checked[0], checked[1], checked[2]), sensing_seed=seeded, **scalars)


def check_against(source: str, spec: Randomize, events: Any, event_tables: Any, sensing: Any, *,
                  end_s: float) -> None:
    """Check that what ``spec`` draws exists in the scenario and stays inside its bounds.

    Parameters
    ----------
    source : str
        For the messages.
    events : tuple of Event
        The parsed events (:func:`bench.scenario.events.parse_events`).
    event_tables : list of dict or None
        The ``[[events]]`` tables in file order (the draws address them as ``events[i]``).
    sensing : SensingNoise
        The parsed ``[sensing]``.
    end_s : float
        End of the run [s].

    Raises
    ------
    ScenarioError
        Naming ``randomize.KEY``: a push draw in a scenario without a push, a window that moves a push before
        t = 0 or past the end of the run, a seed draw in a scenario without sensor noise.
    """
    pushes = [(k, e) for k, e in enumerate(event_tables or []) if isinstance(e, Mapping) and e.get("type") == "push"]
    for key in ("push_t_s", "push_cone_deg", "push_yaw_deg"):
        if getattr(spec, key) > 0.0 and not pushes:
            raise ScenarioError(source, f"randomize.{key}", getattr(spec, key),
                                "0 in a scenario without a push event (nothing to draw: add a [[events]] push)")
    w = spec.push_t_s
    if w > 0.0:
        for k, e in pushes:
            t, duration = float(e["t_s"]), float(e["duration_s"])
            if t - w < 0.0 or t + w + duration > end_s:
                raise ScenarioError(source, "randomize.push_t_s", w,
                                    f"a window that keeps events[{k}] ({t:g} s for {duration:g} s) inside the run "
                                    f"[0, {end_s:g}] s: at most {max(0.0, min(t, end_s - t - duration)):g} s")
    if spec.sensing_seed and not sensing.active:
        raise ScenarioError(source, "randomize.sensing_seed", True,
                            "false in a scenario without sensor noise ([sensing] all zero: the seed changes nothing)")


# ------------------------------------------------------------------ the draws
def cell_key(coordinates: Mapping[str, Any]) -> str:
    """The canonical text of a cell's coordinates, e.g. ``"ground.mu_s=0.1;target.speed_mps=0.3"`` (keys sorted)."""
    return ";".join(f"{k}={_canonical_number(v)}" for k, v in sorted(coordinates.items()))


def _canonical_number(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))


def trial_entropy(seed: int, cell: str, trial: int) -> list[int]:
    """The entropy of trial ``trial`` of cell ``cell`` (:func:`cell_key`) under ``seed``:
    ``[seed, hash(cell), trial]``."""
    digest = int.from_bytes(hashlib.sha256(cell.encode("utf-8")).digest()[:16], "big")
    return [int(seed), digest, int(trial)]


def stream(seed: int, cell: str, trial: int, name: str) -> np.random.Generator:
    """The random generator of quantity ``name`` (a :data:`STREAMS` key) for one trial: PCG64 seeded by
    ``SeedSequence(trial_entropy(...), spawn_key=(STREAMS[name],))``."""
    sequence = np.random.SeedSequence(trial_entropy(seed, cell, trial), spawn_key=(STREAMS[name],))
    return np.random.Generator(np.random.PCG64(sequence))


def draw_trial(scenario: Any, seed: int, cell: str, trial: int) -> dict[str, Any]:
    """The scenario overrides of one trial (empty when the scenario randomises nothing).

    Parameters
    ----------
    scenario : Scenario
        The cell's scenario (the base scenario with the cell's coordinates applied): supplies the
        ``[randomize]`` table (``scenario.randomize``) and the nominal values the draws are added to.
    seed : int
        The run's seed (``--seed``), >= 0.
    cell : str
        :func:`cell_key` of the cell.
    trial : int
        Trial index within the cell, >= 0.

    Returns
    -------
    dict
        Dotted scenario key -> value, e.g. ``{"initial.com_offset_m": [0.0, 0.0123, 0.0]}``.
    """
    spec: Randomize = scenario.randomize
    out: dict[str, Any] = {}
    widths = np.asarray(spec.com_offset_m, dtype=float)
    if np.any(widths > 0.0):
        rng = stream(seed, cell, trial, "com_offset_m")
        unit = rng.uniform(-1.0, 1.0, size=3)
        nominal = np.asarray(scenario.initial_com_offset_m, dtype=float)
        out["initial.com_offset_m"] = [float(v) for v in nominal + unit * widths]
    tables = scenario.data.get("events") or []
    pushes = [(k, e) for k, e in enumerate(tables) if isinstance(e, Mapping) and e.get("type") == "push"]
    if spec.push_t_s > 0.0 and pushes:
        rng = stream(seed, cell, trial, "push_t_s")
        shifts = rng.uniform(-spec.push_t_s, spec.push_t_s, size=len(pushes))
        for (k, e), shift in zip(pushes, shifts):
            out[f"events[{k}].t_s"] = float(e["t_s"]) + float(shift)
    if spec.push_cone_deg > 0.0 and pushes:
        rng = stream(seed, cell, trial, "push_cone_deg")
        for k, e in pushes:
            out[f"events[{k}].force_N"] = [float(v) for v in cone_direction(e["force_N"], spec.push_cone_deg, rng)]
    if spec.push_yaw_deg > 0.0 and pushes:
        rng = stream(seed, cell, trial, "push_yaw_deg")
        for k, e in pushes:
            turn = math.radians(rng.uniform(-spec.push_yaw_deg, spec.push_yaw_deg))
            f = np.asarray(e["force_N"], dtype=float)
            c, s_ = math.cos(turn), math.sin(turn)
            out[f"events[{k}].force_N"] = [float(c * f[0] - s_ * f[1]), float(s_ * f[0] + c * f[1]), float(f[2])]
    if spec.sensing_seed:
        rng = stream(seed, cell, trial, "sensing_seed")
        out["run.seed"] = int(rng.integers(0, SEED_LIMIT))
    return out


def cone_direction(force: Any, half_angle_deg: float, rng: np.random.Generator) -> np.ndarray:
    """``force`` turned to a direction drawn uniformly (in solid angle) within ``half_angle_deg`` of its own,
    its magnitude kept [N]: ``cos(theta) ~ U(cos(half_angle), 1)``, the azimuth about it ``U(0, 2 pi)``.
    A zero force stays zero (two draws are still taken, so the stream does not depend on it)."""
    f = np.asarray(force, dtype=float)
    cos_t = rng.uniform(math.cos(math.radians(half_angle_deg)), 1.0)
    phi = rng.uniform(0.0, 2.0 * math.pi)
    norm = float(np.linalg.norm(f))
    if norm == 0.0:
        return f.copy()
    axis = f / norm
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
    return norm * (cos_t * axis + sin_t * (math.cos(phi) * e1 + math.sin(phi) * e2))
