"""Per-run summary of a closed-loop log (docs/harness.md, docs/design.md section 6).

:func:`summarize` computes every metric over the **walking phase only** (rows with
``stance_pair >= 0``; the standing phase before the first step is left out, the enforcer is not
called there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.analysis.columns import LogTable, column, columns, n_rows, take_rows
from bench.analysis.path_metrics import path_metrics
from plant.state import LEG_NAMES

MODEL_VIOLATION_TOL_N = 1e-4
"""A model constraint counts as violated when ``h_w_min < -MODEL_VIOLATION_TOL_N`` [N]."""

ACTUAL_VIOLATION_TOL_N = 1e-4
"""An actual stance GRF counts as violating when ``violation_i_N > ACTUAL_VIOLATION_TOL_N`` [N]."""

@dataclass(frozen=True)
class Metric:
    """One per-run summary metric: name, pandas dtype, unit and meaning.

    ``tabulated``: a column of the results table (``summary.csv``, :data:`bench.store.summary.METRIC_COLUMNS`
    is built from these); the others are in :attr:`bench.loop.result.Result.summary` only.
    """

    name: str
    dtype: str
    unit: str
    description: str
    tabulated: bool = True


METRICS: tuple[Metric, ...] = (
    Metric("fell", "boolean", "-", "body height or tilt left its bounds"),
    Metric("fell_time_s", "float64", "s", "time the body left its bounds (NaN if it did not)", tabulated=False),
    Metric("fell_reason", "string", "-", "which bound it left ('' if it did not)", tabulated=False),
    Metric("distance_m", "float64", "m", "forward distance travelled"),
    Metric("mean_speed_mps", "float64", "m/s", "mean forward speed"),
    Metric("speed_rmse_mps", "float64", "m/s", "RMS forward speed error vs the target"),
    Metric("model_violation_steps", "Int64", "-", "control steps with h_w < 0 (TIP model constraint at the command)"),
    Metric("model_violation_max_N", "float64", "N", "largest model constraint violation, max(0, -h_w)"),
    Metric("model_unknown_steps", "Int64", "-",
           "control steps whose h_w is NaN (unknown: neither satisfied nor violated)"),
    Metric("actual_violation_steps", "Int64", "-",
           "control steps where an actual stance GRF leaves the friction pyramid"),
    Metric("actual_violation_max_N", "float64", "N", "largest actual violation"),
    Metric("slip_distance_m", "float64", "m",
           "stance-foot motion: horizontal speed integrated (pads' elastic motion and scuffs included)"),
    Metric("sliding_distance_m", "float64", "m",
           "distance the anchors of loaded stance feet (u_z >= u_min) were dragged: real sliding"),
    Metric("scuff_distance_m", "float64", "m",
           "anchor drag of every other foot on the ground (touchdown below u_min, lift-off)"),
    Metric("friction_limit_steps", "Int64", "-",
           "control steps with a loaded stance foot at its friction limit (sliding)"),
    Metric("friction_ratio_max", "float64", "-", "largest actual max(|u_x|, |u_y|)/u_z of a loaded stance foot"),
    Metric("compute_median_us", "float64", "us", "in-loop enforcer call time, median"),
    Metric("compute_p95_us", "float64", "us", "in-loop enforcer call time, 95th percentile"),
    Metric("compute_p99_us", "float64", "us", "in-loop enforcer call time, 99th percentile"),
    Metric("compute_max_us", "float64", "us", "in-loop enforcer call time, maximum"),
    Metric("solver_internal_median_us", "float64", "us", "solver-reported time, median (NaN where not reported)"),
    Metric("fallbacks", "Int64", "-", "control steps that used a fallback command"),
    Metric("loop_steps_per_s", "float64", "1/s", "whole closed-loop steps per wall-clock second"),
    Metric("realtime_factor", "float64", "-", "simulated time / wall-clock time"),
    # the actuator limits ([actuators], docs/plant.md 2d)
    Metric("actuator_saturated_steps", "Int64", "-",
           "control steps with a leg at its force, rate or acceleration limit ([actuators])"),
    Metric("actuator_saturated_fraction", "float64", "-",
           "actuator_saturated_steps over the walking control steps (NaN without a walking step)"),
    Metric("joint_stop_steps", "Int64", "-", "control steps with a joint put back on its stop ([actuators])"),
    Metric("leg_force_peak_N", "float64", "N", "largest axial compressive leg force"),
    # the row classes of [model] constraints (bench.analysis.schema h_class_min; 0 / NaN when the class is off)
    *(metric for cls in ("friction", "unilateral", "force_bound", "workspace") for metric in (
        Metric(f"model_violation_steps_{cls}", "Int64", "-", f"control steps with a {cls} row of h_w < 0 (0 if off)"),
        Metric(f"model_violation_max_{cls}_N", "float64", "N",
               f"largest violation of a {cls} row, max(0, -h_w) (NaN if the class is off)"))),
    # following a path ([target] path, bench.analysis.path_metrics; issue 21)
    Metric("cross_track_rms_m", "float64", "m", "RMS distance from the reference along its normal (cross-track)"),
    Metric("cross_track_max_m", "float64", "m", "largest cross-track error"),
    Metric("heading_error_rms_deg", "float64", "deg", "RMS of the yaw minus the heading reference"),
    Metric("path_progress_m", "float64", "m", "body velocity along the reference's tangent, integrated"),
    Metric("path_speed_mps", "float64", "m/s", "path_progress_m over the walking time"),
    # which loop ran (issue 23: bench.loop.episode)
    Metric("loop", "string", "-", "the closed loop that ran: 'compiled' (compute time: the compiled step, timed "
           "from compiled code) or 'python' (compute time: the enforcer.command call)"),
)
"""Every key of :func:`summarize`'s result, in order: the one declaration of the summary metrics."""

SUMMARY_KEYS: tuple[str, ...] = tuple(m.name for m in METRICS)


def summarize(log: LogTable, scenario: Any, fell: bool, *, wall_time_s: float = float("nan"),
              physics_steps: int | None = None, fell_time_s: float = float("nan"),
              fell_reason: str = "", loop: str = "python") -> dict:
    """Summary metrics of one run, over the walking phase (``stance_pair >= 0``).

    Parameters
    ----------
    log : DataFrame
        The run's log (:mod:`bench.analysis.schema` columns).
    scenario : Scenario
        Supplies the control period ``control_dt_s`` [s] and the physics step.
    fell : bool
        The run stopped because the body left its bounds.
    wall_time_s : float
        Wall-clock time of the loop [s] (for ``loop_steps_per_s`` and ``realtime_factor``).
    physics_steps : int, optional
        Physics steps taken (default: log rows x ``control_period_steps``).
    loop : str
        The closed loop that ran (``"compiled"`` or ``"python"``, :mod:`bench.loop.run`).

    Returns
    -------
    dict
        ``fell``, ``fell_time_s`` (NaN if not fallen), ``fell_reason``;
        ``distance_m``: forward (x) distance of the CoM from the first walking row to the last row [m];
        ``mean_speed_mps``: that distance over that time [m/s];
        ``speed_rmse_mps``: RMS of ``v_x - xr_vx`` [m/s];
        ``model_violation_steps`` / ``_max_N``: rows with ``h_w_min < -1e-4 N`` and the largest ``-h_w_min``
        (0 if none);
        ``model_unknown_steps``: rows whose model constraint value is unknown (a NaN ``h_w``, e.g. a singular
        support or a non-finite command): counted neither as satisfied nor as violated;
        ``actual_violation_steps`` / ``_max_N``: rows where a stance foot's ``violation_i_N > 1e-4 N``, largest value;
        ``slip_distance_m``: sum of both stance feet's horizontal speed x control period [m] (any foot
        motion: sliding, the stick spring's elastic motion, touchdown scuffs; under the regularised
        law also creep);
        ``sliding_distance_m``: distance the anchors of loaded stance feet (``u_z >= u_min``) were
        dragged: real sliding [m] (:func:`anchor_drag_m`);
        ``scuff_distance_m``: the same for every other foot on the ground (stance feet below ``u_min``,
        i.e. touchdown, and swing feet still touching at lift-off) [m];
        ``friction_limit_steps``: rows where a loaded stance foot is at its friction limit (slides):
        the plant-level friction violation;
        ``friction_ratio_max``: largest actual ``max(|u_x|, |u_y|) / u_z`` of a loaded stance foot [-];
        ``compute_*_us``: median/p95/p99/max of ``compute_ns`` [us];
        ``solver_internal_median_us``: median of the solver-reported time (NaN if none reported);
        ``fallbacks``: rows with a fallback command;
        ``cross_track_rms_m``, ``cross_track_max_m``, ``heading_error_rms_deg``, ``path_progress_m``,
        ``path_speed_mps``: following the path (:mod:`bench.analysis.path_metrics`);
        ``loop_steps_per_s``: physics steps per wall-clock second of the whole loop (plant, controller,
        enforcer, logging); ``realtime_factor``: simulated time / wall-clock time.
    """
    walk = walking_rows(log)
    if physics_steps is None:
        physics_steps = n_rows(log) * int(scenario.control_period_steps)
    out: dict[str, Any] = {"fell": bool(fell), "fell_time_s": float(fell_time_s) if fell else float("nan"),
                           "fell_reason": str(fell_reason) if fell else ""}
    out.update(_progress(walk))
    if n_rows(walk):
        out.update(_tracking_and_violations(walk))
        out.update(_feet(walk, float(scenario.control_dt_s), float(scenario.u_min_N)))
        out.update(_compute_times(walk))
    else:
        out.update(_WITHOUT_WALKING)
    wall = float(wall_time_s)
    ok = math.isfinite(wall) and wall > 0
    out["loop_steps_per_s"] = float(physics_steps / wall) if ok else float("nan")
    out["realtime_factor"] = float(physics_steps * float(scenario.physics_dt_s) / wall) if ok else float("nan")
    out["loop"] = str(loop)
    out.update(actuator_metrics(walk))
    out.update(path_metrics(walk, scenario))
    return {key: out[key] for key in SUMMARY_KEYS}


def walking_rows(log: LogTable) -> LogTable:
    """The walking rows of ``log`` (``stance_pair >= 0``): a slice of it when they are all the rows from the first
    walking one on (a run stands, then walks: no copy of the log), else the rows picked."""
    return take_rows(log, column(log, "stance_pair") >= 0)


SATURATION_BITS = 1 | 4 | 8
"""The ``limits_<leg>`` bits ``actuator_saturated_steps`` counts: the leg force yield, the rate and the acceleration
limits (bit 2, a joint stop, is ``joint_stop_steps``; docs/plant.md 2d)."""


def actuator_metrics(walk: LogTable) -> dict[str, Any]:
    """``actuator_saturated_steps`` (and its ``actuator_saturated_fraction`` of the walk), ``joint_stop_steps``
    (walking rows with a leg's limit bits) and
    ``leg_force_peak_N`` (NaN without a walking row) of the walking rows ``walk``."""
    bits = columns(walk, [f"limits_{leg}" for leg in LEG_NAMES]).astype(np.int64)
    force = columns(walk, [f"leg_force_{leg}_N" for leg in LEG_NAMES])
    saturated = int(np.count_nonzero((bits & SATURATION_BITS).any(axis=1)))
    return {"actuator_saturated_steps": saturated,
            "actuator_saturated_fraction": saturated / n_rows(walk) if n_rows(walk) else float("nan"),
            "joint_stop_steps": int(np.count_nonzero((bits & 2).any(axis=1))),
            "leg_force_peak_N": float(np.nanmax(force)) if np.isfinite(force).any() else float("nan")}


_WITHOUT_WALKING: dict[str, Any] = {
    **dict.fromkeys(("speed_rmse_mps", "model_violation_max_N", "actual_violation_max_N", "compute_median_us",
                     "compute_p95_us", "compute_p99_us", "compute_max_us", "solver_internal_median_us"), float("nan")),
    "model_violation_steps": 0, "model_unknown_steps": 0, "actual_violation_steps": 0, "slip_distance_m": 0.0,
    "sliding_distance_m": 0.0, "scuff_distance_m": 0.0, "friction_limit_steps": 0, "friction_ratio_max": float("nan"),
    "fallbacks": 0,
    **{key: 0 if "steps" in key else float("nan") for key in
       (f"model_violation_{what}" for cls in ("friction", "unilateral", "force_bound", "workspace")
        for what in (f"steps_{cls}", f"max_{cls}_N"))},
}
"""The metrics of a run without a walking row (it fell while standing): no value, or nothing counted."""


def _progress(walk: LogTable) -> dict[str, float]:
    """``distance_m`` and ``mean_speed_mps`` over the walking rows (0 and NaN with fewer than two)."""
    if n_rows(walk) < 2:
        return {"distance_m": 0.0, "mean_speed_mps": float("nan")}
    t = column(walk, "time_s")
    px = column(walk, "p_x")
    duration = t[-1] - t[0]
    return {"distance_m": float(px[-1] - px[0]),
            "mean_speed_mps": float((px[-1] - px[0]) / duration) if duration > 0 else float("nan")}


def _tracking_and_violations(walk: LogTable) -> dict[str, Any]:
    """``speed_rmse_mps``, the model constraint's ``model_*`` and the plant's ``actual_violation_*`` metrics."""
    out: dict[str, Any] = {}
    err = column(walk, "v_x") - column(walk, "xr_vx")
    out["speed_rmse_mps"] = float(np.sqrt(np.mean(err * err)))
    h_w = column(walk, "h_w_min")
    bad = h_w < -MODEL_VIOLATION_TOL_N
    out["model_violation_steps"] = int(np.count_nonzero(bad))
    h_w_all = columns(walk, [f"h_w_{k}" for k in range(10)]) if "h_w_0" in walk else h_w[:, None]
    out["model_unknown_steps"] = int(np.count_nonzero(np.isnan(h_w_all).any(axis=1)))
    out["model_violation_max_N"] = float(max(0.0, -np.nanmin(h_w))) if np.isfinite(h_w).any() else float("nan")
    viol = np.fmax(column(walk, "violation_1_N"), column(walk, "violation_2_N"))
    out["actual_violation_steps"] = int(np.count_nonzero(viol > ACTUAL_VIOLATION_TOL_N))
    out["actual_violation_max_N"] = float(np.nanmax(viol)) if np.isfinite(viol).any() else float("nan")
    out.update(class_violations(walk))
    return out


def class_violations(walk: LogTable) -> dict[str, Any]:
    """``model_violation_steps_<class>`` and ``model_violation_max_<class>_N`` of each row class, from the
    ``h_w_min_<class>`` columns: rows below ``-MODEL_VIOLATION_TOL_N`` and the largest ``-h_w`` (0 if none); a class
    that is off (its column all NaN) gives 0 and NaN."""
    out: dict[str, Any] = {}
    for cls in ("friction", "unilateral", "force_bound", "workspace"):
        h = column(walk, f"h_w_min_{cls}") if f"h_w_min_{cls}" in walk else np.full(n_rows(walk), np.nan)
        out[f"model_violation_steps_{cls}"] = int(np.count_nonzero(h < -MODEL_VIOLATION_TOL_N))
        out[f"model_violation_max_{cls}_N"] = (float(max(0.0, -np.nanmin(h))) if np.isfinite(h).any()
                                               else float("nan"))
    return out


def _feet(walk: LogTable, dt_c: float, u_min_N: float) -> dict[str, Any]:
    """``slip_distance_m``, ``sliding_distance_m``, ``scuff_distance_m``, ``friction_limit_steps`` and
    ``friction_ratio_max`` (control period ``dt_c`` [s], loaded feet carry ``u_z >= u_min_N`` [N])."""
    out: dict[str, Any] = {}
    slip = np.nan_to_num(column(walk, "slip_1_mps")) + np.nan_to_num(column(walk, "slip_2_mps"))
    out["slip_distance_m"] = float(np.sum(slip) * dt_c)
    loaded = loaded_stance_feet(walk, u_min_N)
    drag = anchor_drag_m(walk)
    out["sliding_distance_m"] = float(np.sum(drag[loaded]))
    out["scuff_distance_m"] = float(np.sum(drag[~loaded]))
    stance_loaded = _stance_columns(loaded, walk)  # (n, 2): stance feet 1 and 2 carry u_z >= u_min
    sliding = columns(walk, ["sliding_1", "sliding_2"])
    out["friction_limit_steps"] = int(np.count_nonzero((sliding & stance_loaded).any(axis=1)))
    ratio = columns(walk, ["friction_ratio_1", "friction_ratio_2"])
    out["friction_ratio_max"] = float(np.max(ratio[stance_loaded])) if stance_loaded.any() else float("nan")
    return out


def _compute_times(walk: LogTable) -> dict[str, Any]:
    """``compute_*_us`` (the in-loop enforcer call), ``solver_internal_median_us`` and ``fallbacks``."""
    out: dict[str, Any] = {}
    us = column(walk, "compute_ns") / 1e3
    out["compute_median_us"] = float(np.median(us))
    out["compute_p95_us"] = float(np.percentile(us, 95))
    out["compute_p99_us"] = float(np.percentile(us, 99))
    out["compute_max_us"] = float(np.max(us))
    st = column(walk, "solver_time_us")
    out["solver_internal_median_us"] = float(np.nanmedian(st)) if np.isfinite(st).any() else float("nan")
    out["fallbacks"] = int(np.count_nonzero(column(walk, "fallback")))
    return out


LEGS = LEG_NAMES


def stance_legs(log: LogTable) -> np.ndarray:
    """Leg indices of stance feet 1 and 2 per row (n, 2); -1 in standing rows (all four feet stand)."""
    pair = column(log, "stance_pair")
    first = np.where(pair == 0, 0, np.where(pair == 1, 1, -1))
    second = np.where(pair == 0, 3, np.where(pair == 1, 2, -1))
    return np.stack([first, second], axis=1)


def loaded_stance_feet(log: LogTable, u_min_N: float) -> np.ndarray:
    """(n, 4) bool: leg ``j`` is a stance foot of row ``n`` and carries ``u_z >= u_min_N``."""
    legs = stance_legs(log)
    u_z = columns(log, [f"grf_{leg}_z" for leg in LEGS])
    loaded = np.zeros(u_z.shape, dtype=bool)
    rows = np.arange(n_rows(log))
    for j in range(2):
        ok = legs[:, j] >= 0
        loaded[rows[ok], legs[ok, j]] = u_z[rows[ok], legs[ok, j]] >= u_min_N
    return loaded


def _stance_columns(per_leg: np.ndarray, log: LogTable) -> np.ndarray:
    """(n, 4) per-leg values picked for stance feet 1 and 2 -> (n, 2) (False in standing rows)."""
    legs = stance_legs(log)
    rows = np.arange(n_rows(log))
    out = np.zeros((n_rows(log), 2), dtype=per_leg.dtype)
    for j in range(2):
        ok = legs[:, j] >= 0
        out[rows[ok], j] = per_leg[rows[ok], legs[ok, j]]
    return out


def anchor_drag_m(log: LogTable) -> np.ndarray:
    """Distance each foot's anchor was dragged during each row's control step (n, 4) [m].

    The difference of the plant's odometers (``slid_<leg>_m``) between consecutive rows; the last
    row, whose end state is not logged, gets 0. The plant updates the odometers at the start of
    each physics step for the step just ended, so row ``n``'s value covers the physics steps
    from one step before row ``n`` to one step before row ``n + 1``.
    """
    slid = columns(log, [f"slid_{leg}_m" for leg in LEGS])
    drag = np.zeros_like(slid)
    if len(slid) > 1:
        drag[:-1] = np.diff(slid, axis=0)
    return drag
