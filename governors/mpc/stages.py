"""Where the MPC's stages stand and their TIP rows: the readable references and their compiled twins.

Stage ``k`` covers ``[t + k dt, t + (k+1) dt)``; its stance feet are those the gait schedule
(``obs.schedule_times_s``, ``schedule_feet``) gives at ``t + k dt``, and its rows are linearised at
the constant-velocity prediction ``p + k dt v`` of the CoM (stage 0 at the plant: exact). The rows
and the predicted forces come from :mod:`governors.tip` (reference) and :mod:`governors.tip_fast`
(compiled), like every other enforcer's.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .. import tip
from ..tip_fast import (
    acceleration_rows_bound_into,
    acceleration_rows_into,
    grf_from_acceleration,
    workspace_foot_rows_into,
)

__all__ = ["stage_rows_reference", "stage_rows_fast", "stage_rows_bound_fast", "stage_hips_reference",
           "stage_workspace_rows_reference", "stage_workspace_rows_fast",
           "stage_geometry_reference", "stage_geometry_fast", "grf_fast", "all_finite"]

_jit = nb.njit(cache=True, nogil=True)


def stage_rows_reference(p_com: np.ndarray, feet: np.ndarray, mass: float, mu_s: float, u_min: float,
                         faces: np.ndarray = tip.DEFAULT_FACES, normal: np.ndarray | None = None,
                         hips: np.ndarray | None = None, force_max_N: float = math.inf
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Readable reference: ``(J (N, R, 3), d (N, R))`` by :func:`governors.tip.acceleration_rows` per stage
    (R = ``governors.tip.n_rows(faces, n_bound)``, 10 by default; ``normal``: the ground plane's, the pyramids
    aligned with it; default level). With a finite ``force_max_N`` [N] each foot's force-bound row too, the hips of
    stage ``k`` moving with its CoM, ``hips + p_com[k] - p_com[0]`` (``hips`` (2, 3): those of stage 0, the
    observation's; the attitude held; :func:`stage_hips_reference`)."""
    n = p_com.shape[0]
    n_bound = tip.bound_count(force_max_N)
    rows = tip.n_rows(faces, n_bound)
    J = np.empty((n, rows, 3))
    d = np.empty((n, rows))
    stage_hips = stage_hips_reference(p_com, hips) if n_bound else [None] * n
    for k in range(n):
        J[k], d[k] = tip.acceleration_rows(p_com[k], feet[k], mass, mu_s, u_min, faces, normal, stage_hips[k],
                                           force_max_N)
    return J, d


def stage_hips_reference(p_com: np.ndarray, hips: np.ndarray) -> np.ndarray:
    """The stance hips of every stage (N, 2, 3) [m]: the observation's ``hips`` (2, 3) moved with the predicted CoM,
    ``hips + (p_com[k] - p_com[0])`` (the attitude held over the horizon)."""
    return np.asarray(hips, dtype=float)[None] + (p_com - p_com[0])[:, None, :]


@_jit
def stage_rows_bound_fast(p_com, feet, hips, mass, mu_s, u_min, f_max, faces, J, d, F,
                          stage_hips):  # pragma: no cover - compiled
    """Compiled :func:`stage_rows_reference` with the force bound ``f_max`` [N] (``hips`` (2, 3): stage 0's;
    ``stage_hips`` (2, 3): scratch for stage ``k``'s, moved with the CoM); returns False at the first singular
    support."""
    M = np.empty((6, 3))
    for k in range(p_com.shape[0]):
        for f in range(2):
            for i in range(3):
                stage_hips[f, i] = hips[f, i] + (p_com[k, i] - p_com[0, i])
        if not acceleration_rows_bound_into(p_com[k], feet[k], stage_hips, mass, mu_s, mu_s, u_min, f_max, faces, M,
                                            J[k], d[k], F):
            return False
    return True


def stage_workspace_rows_reference(p_com: np.ndarray, feet: np.ndarray, hips: np.ndarray, v_com: np.ndarray,
                                   rotation: np.ndarray, mass: float, joint_ranges: np.ndarray,
                                   preview_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Readable reference of each stage's workspace rows: ``(J (N, 12, 3), d (N, 12))`` [N] on the stage's input
    ``a_k`` (:func:`governors.tip.workspace_rows`): at stage ``k`` the CoM is the constant-velocity prediction
    ``p_com[k]`` with velocity ``v_com`` (the observation's), the stance feet ``feet[k]``, the hips those of stage 0
    moved with the CoM (:func:`stage_hips_reference`: the attitude ``rotation`` held), each stage linearised there
    about its predicted state (docs/qp_mpc.md). As for the force bound, a later phase's stages keep stage 0's legs'
    hips (the observation carries no other leg's)."""
    stage_hips = stage_hips_reference(p_com, hips)
    n = p_com.shape[0]
    J = np.empty((n, tip.WORKSPACE_ROWS, 3))
    d = np.empty((n, tip.WORKSPACE_ROWS))
    for k in range(n):
        J[k], d[k] = tip.workspace_rows(v_com, feet[k], stage_hips[k], rotation, mass, joint_ranges, preview_s)
    return J, d


@_jit
def stage_workspace_rows_fast(p_com, feet, hips, v_com, R, mass, ranges, preview_s, r0, J, d,
                              stage_hips):  # pragma: no cover - compiled
    """Compiled :func:`stage_workspace_rows_reference`, writing stage ``k``'s twelve rows into ``J[k, r0:r0 + 12]``,
    ``d[k, r0:r0 + 12]`` (after its force rows; ``stage_hips`` (2, 3) scratch)."""
    for k in range(p_com.shape[0]):
        for f in range(2):
            for i in range(3):
                stage_hips[f, i] = hips[f, i] + (p_com[k, i] - p_com[0, i])
        for i in range(2):
            workspace_foot_rows_into(v_com, feet[k], stage_hips, R, i, mass, ranges, preview_s, J[k], d[k],
                                     r0 + 6 * i)


@_jit
def stage_rows_fast(p_com, feet, mass, mu_s, u_min, faces, J, d, F):  # pragma: no cover - compiled
    """Compiled :func:`stage_rows_reference`, writing into ``J`` (N, R, 3), ``d`` (N, R), the pyramid ``faces``
    in the surface frame ``F`` (3, 3) (:func:`governors.tip.surface_frame`; the identity on level ground);
    returns False (stopping there) at the first singular support."""
    M = np.empty((6, 3))
    for k in range(p_com.shape[0]):
        if not acceleration_rows_into(p_com[k], feet[k], mass, mu_s, mu_s, u_min, faces, M, J[k], d[k], F):
            return False
    return True


grf_fast = grf_from_acceleration
"""TIP stance forces ``out`` (2, 3) [N] for the body acceleration ``a``; False if singular
(:func:`governors.tip_fast.grf_from_acceleration`, the compiled :func:`governors.tip.grf_from_acceleration`)."""


def stage_geometry_reference(x_p: np.ndarray, time_s: float, stage_dt_s: float, horizon: int,
                             schedule_times_s: np.ndarray, schedule_feet: np.ndarray, stance_feet: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
    """Readable reference of the stage geometry: ``(p_com (N, 3), feet (N, 2, 3))`` [m].

    Stage ``k`` starts at ``t + k dt``: CoM at ``p + k dt v``; feet of the schedule phase whose end
    time is the first one after ``t + k dt`` (the last phase if the schedule ends earlier); stage 0
    uses ``stance_feet``.
    """
    tau = stage_dt_s * np.arange(horizon)
    p_com = x_p[0:3] + np.multiply.outer(tau, x_p[3:6])
    if len(schedule_times_s) == 0:  # no schedule: the current stance feet throughout
        return p_com, np.repeat(np.asarray(stance_feet, dtype=float)[None], horizon, axis=0)
    idx = np.minimum(np.searchsorted(schedule_times_s, time_s + tau, side="right"), len(schedule_times_s) - 1)
    feet = np.array(schedule_feet[idx], dtype=float)
    feet[0] = stance_feet
    return p_com, feet


@_jit
def stage_geometry_fast(x_p, time_s, stage_dt_s, schedule_times_s, schedule_feet, stance_feet, p_com, feet
                           ):  # pragma: no cover - compiled
    """Compiled :func:`stage_geometry_reference`, writing into ``p_com``, ``feet``."""
    n_phase = schedule_times_s.shape[0]
    j = 0
    for k in range(p_com.shape[0]):
        tau = k * stage_dt_s
        for i in range(3):
            p_com[k, i] = x_p[i] + tau * x_p[3 + i]
        t_k = time_s + tau
        while j < n_phase - 1 and schedule_times_s[j] <= t_k:  # first end time after t_k (times increase)
            j += 1
        for f in range(2):
            for i in range(3):
                feet[k, f, i] = stance_feet[f, i] if k == 0 or n_phase == 0 else schedule_feet[j, f, i]


@_jit
def all_finite(a, b):  # pragma: no cover - compiled
    """True if every entry of the 1-D arrays ``a`` and ``b`` is finite."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    for i in range(b.shape[0]):
        if not math.isfinite(b[i]):
            return False
    return True
