"""The run's log DataFrame, built after the loop from the log buffers, with the rows computed from them.

For every enforcer alike (vectorised): the TIP model's constraint values ``h_w = J_a(p, feet) a + d_a`` at the
commanded acceleration and ``h_r`` at ``a_r = K (x_r - x_p)``, from the one compiled TIP kernel
(:func:`governors.tip_fast.constraint_values_rows`: the pyramid's faces in the surface's frame, each row with the
face coefficient the enforcer was given); the actual friction ratio and violation of each stance foot from the
logged GRF, against the true friction under it. Standing rows have NaN there. Every schema group
(:mod:`bench.analysis.schema`) is filled once, from the float rows or from the enforcer's outputs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from bench.analysis.schema import (
    COLUMN_NAMES,
    DTYPES,
    GROUPS,
    ROW_CLASS_NAMES,
    LogSchemaError,
    check_log,
    group_columns,
)
from bench.loop.buffers import L_MU, L_MU_MODEL, LOG_ROW
from bench.loop.observation import joint_ranges
from bench.loop.plan import RunPlan
from bench.scenario import events as ev
from governors import tip
from governors.tip_fast import constraint_values_rows, constraint_values_rows_bound, workspace_values_batch
from plant.state import TROT_PAIRS

_PAIRS = np.array(TROT_PAIRS, dtype=np.int64)


def build_log(plan: RunPlan, n_rows: int) -> pd.DataFrame:
    """The log DataFrame of the first ``n_rows`` control rows of the run ``plan`` (all of them, or up to the fall):
    :func:`log_columns` in a frame, checked against the schema.

    Raises
    ------
    LogSchemaError
        If the columns are not exactly the schema's, in its order and with its dtypes.
    """
    cols = log_columns(plan, n_rows)
    cols["solver_status"] = pd.array(cols["solver_status"], dtype="string")
    df = pd.DataFrame(cols, columns=list(COLUMN_NAMES))
    check_log(df)
    return df


def log_columns(plan: RunPlan, n_rows: int) -> dict[str, Any]:
    """The log of the first ``n_rows`` control rows of the run ``plan`` as ``column name -> array`` (the schema's
    names and dtypes; ``solver_status`` a list of str), before any DataFrame is built: what
    :func:`bench.analysis.metrics.summarize` reads (a frame costs a copy of every column, about a quarter of a short
    run's time).

    ``h_r``, ``h_w`` are the TIP rows of the run's pyramid (``plan.faces``); the log's per-row ``h`` columns are the
    paper pyramid's 10, so another pyramid's rows fill only ``h_r_min``, ``h_w_min`` (the per-row columns are NaN).
    The actual violation is measured against the true friction under the feet (it differs from the model's with
    ``[model] pyramid = "inner"``).
    """
    buffers, sc = plan.buffers, plan.scenario
    f = buffers.rows[:n_rows]
    a = buffers.a[:n_rows]
    pairs = buffers.stance_pair[:n_rows]
    walking = pairs >= 0
    n_bound = tip.bound_count(sc.model.force_max_N)
    workspace = sc.model.workspace
    rows_h = tip.n_rows(plan.faces, n_bound, workspace)  # the model's rows: 10 for the paper's pyramid
    h_r, h_w = np.full((n_rows, rows_h), np.nan), np.full((n_rows, rows_h), np.nan)
    ratio, viol = np.full((n_rows, 2), np.nan), np.full((n_rows, 2), np.nan)
    if walking.any():
        idx = np.flatnonzero(walking)
        h_r[idx], h_w[idx] = _model_constraints(plan, f, a, idx)
        ratio[idx], viol[idx] = _actual_friction(plan, f, pairs, idx)
    with np.errstate(all="ignore"):
        h_r_min = np.where(walking, np.min(h_r, axis=1), np.nan)
        h_w_min = np.where(walking, np.min(h_w, axis=1), np.nan)
    class_min = _class_minima(h_w, h_r, walking, plan.faces, n_bound, workspace)
    if n_bound or workspace:  # the per-row columns keep the paper's rows (faces and u_n - u_min of each foot)
        classes = tip.row_class_slices(plan.faces, n_bound, workspace)
        paper = np.sort(np.concatenate((classes["friction"], classes["unilateral"])))
        h_r, h_w = h_r[:, paper], h_w[:, paper]
    if h_r.shape[1] != tip.N_ROWS:  # the log keeps the paper pyramid's 10 per-row columns: another pyramid logs minima
        h_r = np.full((n_rows, tip.N_ROWS), np.nan)
        h_w = np.full((n_rows, tip.N_ROWS), np.nan)
    # every schema group (bench/analysis/schema.py) once: those of the float row, then the others
    groups: dict[str, Any] = {g: f[:, LOG_ROW.slice(g)] for g in LOG_ROW.names if g in GROUPS}
    groups.update({
        "stance_pair": pairs, "xw": buffers.x_w[:n_rows], "a": a, "grf_pred": buffers.grf_pred[:n_rows],
        "h_r": h_r, "h_w": h_w, "h_r_min": h_r_min, "h_w_min": h_w_min, "h_class_min": class_min,
        "friction_ratio": ratio, "violation": viol,
        "compute_ns": buffers.compute_ns[:n_rows],
        "solver_status": buffers.solver_status[:n_rows],
        "solver_iterations": buffers.solver_iterations[:n_rows], "solver_time_us": buffers.solver_time_us[:n_rows],
        "fallback": buffers.fallback[:n_rows],
        "event": ev.event_column(sc.events, buffers.n_rows, float(sc.control_dt_s))[:n_rows],
        "leg_force": leg_forces_N(f, sc.husky.hip_offsets),
        "limits": np.nan_to_num(f[:, LOG_ROW.slice("limits")], nan=0.0),  # a plant without limits leaves NaN
    })
    return _columns(groups)


def leg_forces_N(f: np.ndarray, hip_offsets_m: np.ndarray) -> np.ndarray:
    """Axial compressive force of each leg (n, 4) [N] of the float rows ``f``: the logged GRF of each foot along the
    unit vector from the foot to its hip (the hip at ``p + R l_h``, ``R`` from the logged ZYX attitude; 0 where the
    foot carries no force). The same for every plant (docs/plant.md 2d)."""
    roll, pitch, yaw = (f[:, LOG_ROW.offset("attitude") + k] for k in range(3))
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    R = ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
         (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
         (-sp, cp * sr, cp * cr))  # R[i][j], each (n,)
    p, foot, grf = (LOG_ROW.offset(g) for g in ("p", "foot", "grf"))
    out = np.empty((len(f), 4))
    with np.errstate(invalid="ignore", divide="ignore"):
        for leg in range(4):
            l_h = hip_offsets_m[leg]
            axis = [f[:, p + i] + (R[i][0] * l_h[0] + R[i][1] * l_h[1] + R[i][2] * l_h[2]) - f[:, foot + 3 * leg + i]
                    for i in range(3)]  # foot to hip
            along = sum(f[:, grf + 3 * leg + i] * axis[i] for i in range(3))
            out[:, leg] = along / np.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    return out


def _class_minima(h_w: np.ndarray, h_r: np.ndarray, walking: np.ndarray, faces: np.ndarray,
                  n_bound: int, workspace: bool = False) -> np.ndarray:
    """The ``h_class_min`` group (n, 2 x classes): the minimum of ``h_w`` then of ``h_r`` over the rows of each class
    of :data:`bench.analysis.schema.ROW_CLASS_NAMES` (NaN for a class that is off and in standing rows)."""
    classes = tip.row_class_slices(faces, n_bound, workspace)
    out = np.full((len(walking), 2 * len(ROW_CLASS_NAMES)), np.nan)
    with np.errstate(all="ignore"):
        for j, h in enumerate((h_w, h_r)):
            for k, name in enumerate(ROW_CLASS_NAMES):
                rows = classes[name]
                if len(rows):
                    out[:, len(ROW_CLASS_NAMES) * j + k] = np.where(walking, np.min(h[:, rows], axis=1), np.nan)
    return out


def _model_constraints(plan: RunPlan, f: np.ndarray, a: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(h_r, h_w)`` (len(idx), rows) of the walking rows ``idx`` of the float rows ``f`` and the commands ``a``
    (n, 3): the TIP model's constraint values (the same for every enforcer) at ``a_r = K (x_r - x_p)`` and at ``a``,
    from what the enforcer observed (the model's view), each row with the coefficient it was given, in the
    surface's frame."""
    sc = plan.scenario
    frame = np.ascontiguousarray(sc.ground.surface_frame)
    feet = f[idx, LOG_ROW.slice("stance_feet")].reshape(-1, 2, 3)
    x_p = f[idx, LOG_ROW.slice("obs")]
    p = np.ascontiguousarray(x_p[:, :3])
    a_r = (f[idx, LOG_ROW.slice("xr")] - x_p) @ plan.K.T
    mu_model = np.ascontiguousarray(f[idx, L_MU_MODEL])
    mass, u_min, f_max = sc.model.mass_kg, sc.u_min_N, sc.model.force_max_N
    n_force = tip.n_rows(plan.faces, tip.bound_count(f_max))
    h_r = np.empty((len(idx), tip.n_rows(plan.faces, tip.bound_count(f_max), sc.model.workspace)))
    h_w = np.empty_like(h_r)
    hips = np.ascontiguousarray(f[idx, LOG_ROW.slice("stance_hips")].reshape(-1, 2, 3))
    for h, acc in ((h_r, np.ascontiguousarray(a_r)), (h_w, np.ascontiguousarray(a[idx]))):
        force = np.empty((len(idx), n_force)) if sc.model.workspace else h
        if tip.bound_count(f_max):  # the force-bound rows too, each leg's axis from its foot to its logged hip
            constraint_values_rows_bound(p, feet, hips, acc, mass, mu_model, u_min, f_max, plan.faces, frame, force)
        else:
            constraint_values_rows(p, feet, acc, mass, mu_model, u_min, plan.faces, frame, force)
        if sc.model.workspace:  # the workspace block after the force rows (docs/tip.md)
            h[:, :n_force] = force
            _workspace_values(plan, f, idx, acc, hips, h, n_force)
    return h_r, h_w


def _workspace_values(plan: RunPlan, f: np.ndarray, idx: np.ndarray, acc: np.ndarray, hips: np.ndarray,
                      h: np.ndarray, col: int) -> None:
    """The workspace rows of the walking rows ``idx`` at the accelerations ``acc`` (len(idx), 3) into ``h[:, col:col +
    12]`` [N]: from the observed CoM velocity, the logged stance feet, hips and ``R_B``, the plant's joint ranges
    (the model believes them) and ``[model] workspace_preview_s``; NaN where the support is singular."""
    sc = plan.scenario
    v = np.ascontiguousarray(f[idx, LOG_ROW.slice("obs")][:, 3:6])
    feet = np.ascontiguousarray(f[idx, LOG_ROW.slice("stance_feet")].reshape(-1, 2, 3))
    rot = np.ascontiguousarray(f[idx, LOG_ROW.slice("body_rotation")].reshape(-1, 3, 3))
    ranges = np.ascontiguousarray(joint_ranges(sc))
    workspace_values_batch(v, feet, hips, rot, acc, sc.model.mass_kg, ranges, sc.model.workspace_preview_s,
                           np.empty((12, 3)), np.empty(12), h, col)
    h[np.isnan(h[:, 0]), col:] = np.nan  # the force rows' singular support: no row there


def _actual_friction(plan: RunPlan, f: np.ndarray, pairs: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(friction ratio, violation [N])`` (len(idx), 2) of the stance feet of the walking rows ``idx`` of the float
    rows ``f`` (stance pairs ``pairs``), front foot first: the actual GRF in the surface's frame against the true
    friction under the foot, ``max(|u_x|, |u_y|) / u_z`` (NaN unloaded) and ``max(0, max(|u_x|, |u_y|) - mu u_z,
    u_min - u_z)``."""
    sc = plan.scenario
    grf = f[idx, LOG_ROW.slice("grf")].reshape(-1, 4, 3)
    if not sc.ground.level:
        grf = grf @ np.ascontiguousarray(sc.ground.surface_frame).T
    walking_pairs = pairs[idx]
    rows = np.arange(len(idx))
    ratio, viol = np.empty((len(idx), 2)), np.empty((len(idx), 2))
    for j, leg in enumerate((_PAIRS[walking_pairs, 0], _PAIRS[walking_pairs, 1])):
        u = grf[rows, leg]
        tangential = np.maximum(np.abs(u[:, 0]), np.abs(u[:, 1]))
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio[:, j] = np.where(u[:, 2] > 0.0, tangential / u[:, 2], np.nan)
        viol[:, j] = np.maximum(0.0, np.maximum(tangential - f[idx, L_MU + j] * u[:, 2], sc.u_min_N - u[:, 2]))
    return ratio, viol


def _columns(groups: dict[str, Any]) -> dict[str, Any]:
    """Every column of the schema's groups (``group -> values``, (n,) or (n, columns)), in the schema's order, each
    cast to its schema dtype (``solver_status`` kept as given).

    Raises
    ------
    LogSchemaError
        If the groups are not exactly the schema's.
    """
    if set(groups) != set(GROUPS):
        raise LogSchemaError(f"log groups filled {sorted(groups)} differ from the schema's {sorted(GROUPS)}")
    cols: dict[str, Any] = {}
    for group, values in groups.items():
        names = group_columns(group)
        for k, name in enumerate(names):
            column = values if len(names) == 1 and np.ndim(values) == 1 else values[:, k]
            dtype = DTYPES[name]
            if dtype == "bool" and column.dtype.kind == "f":  # flags of the float row: 1.0 / 0.0
                column = column > 0.0
            elif dtype != "string" and column.dtype != dtype:
                column = column.astype(dtype)
            cols[name] = column
    return {name: cols[name] for name in COLUMN_NAMES}
