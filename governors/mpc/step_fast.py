"""The whole ``mpc:gi_numba`` control step as compiled code: one call from a compiled loop.

:class:`governors.mpc.MpcEnforcer` with ``solver="gi_numba"`` makes five compiled calls per step from
Python (stage geometry, stage rows, the linear term, the dual active set, the predicted GRF). This
module composes the same compiled functions (inlined; the stage rows on a split the caller keeps, so the
step allocates nothing but the dual active set's scratch), in the same order, into :func:`gi_mpc_step`, so that a
compiled loop (the kernel timing of bench/timing/kernel_layers.py) can run an
MPC step without a Python call. It is the twin of ``MpcEnforcer.command`` for ``resolve_every = 1``
on a valid observation whose plan is found (the tests hold the two equal bit for bit); it has no
fallback chain (a code says what went wrong) and no warm start (the dual method has none).

The condensed matrices it reads are :func:`governors.mpc.problem.condensed_problem`, the arrays the
``gi_numba`` backend builds once per ``K``.

Split for the timing: :func:`gi_mpc_assemble` (input check, stage geometry and rows, the condensed
linear term) and :func:`gi_mpc_solve` (the dual active set, the plan's first input, its TIP forces).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..active_set import GI_MAX_ITER_REACHED, GI_OK, dual_active_set_core
from ..step_codes import (
    STEP_INFEASIBLE,
    STEP_INVALID_INPUT,
    STEP_MAX_ITER,
    STEP_NON_FINITE_INPUT,
    STEP_NON_FINITE_SOLUTION,
    STEP_OK,
    STEP_SINGULAR_SUPPORT,
)
from ..tip_fast import acceleration_rows_into, faces_ok, grf_from_acceleration_into
from ..validate import INVALID as _VALID_INVALID
from ..validate import OK as _VALID_OK
from ..validate import obs_code
from .backends.gi_numba import GI_MAX_ITER, GI_TOL_N, gi_gradient
from .stages import all_finite, stage_geometry_fast

_jit = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")
"""Every function here is inlined into its compiled caller (no numba call boundary: each array argument
of a numba-level call costs a reference-count increment and decrement, which an embedded build has not)."""

_geometry = _jit(stage_geometry_fast.py_func)
_gradient = _jit(gi_gradient.py_func)
_all_finite = _jit(all_finite.py_func)


_LEVEL_FRAME = np.eye(3)
"""The contact frame these steps assume: level ground (the kernel timing replays level scenarios; on a slope the
enforcer's :func:`governors.mpc.stages.stage_rows_fast` takes the surface frame)."""


@_jit
def _stage_rows(p_pred, feet_pred, mass, mu_s, u_min, faces, M, J, d):  # pragma: no cover - compiled
    """:func:`governors.mpc.stages.stage_rows_fast` on a split ``M`` (6, 3) the caller keeps (no allocation)."""
    for k in range(p_pred.shape[0]):
        if not acceleration_rows_into(p_pred[k], feet_pred[k], mass, mu_s, mu_s, u_min, faces, M, J[k], d[k],
                                      _LEVEL_FRAME):
            return False
    return True


@_jit
def gi_mpc_assemble(x_p, x_r, x_r_rate, time_s, stance_feet, schedule_times_s, schedule_feet, K, faces, mass, mu_s,
                    u_min, dt, stage_dt_s, F0, F1, F2, p_pred, feet_pred, M, J, d, f):  # pragma: no cover - compiled
    """The problem of one re-plan, into ``p_pred`` (N, 3), ``feet_pred`` (N, 2, 3), ``J`` (N, R, 3),
    ``d`` (N, R) and ``f`` (3N,) (``M`` (6, 3) scratch; R = 2 (F + 1) rows of the pyramid ``faces``, which
    ``J`` and ``d`` must have exactly); returns :data:`STEP_OK` or the code of a bad input / singular stage."""
    valid = obs_code(x_p, x_r, stance_feet, K, mass, mu_s, u_min, dt)
    if valid == _VALID_OK and not (faces_ok(faces) and J.shape[1] == 2 * (faces.shape[0] + 1)):
        valid = _VALID_INVALID
    if valid != _VALID_OK:
        return STEP_INVALID_INPUT if valid == _VALID_INVALID else STEP_NON_FINITE_INPUT
    if not (math.isfinite(time_s) and _all_finite(x_r_rate, schedule_times_s)
            and _all_finite(schedule_feet.reshape(-1), schedule_times_s)):
        return STEP_NON_FINITE_INPUT
    _geometry(x_p, time_s, stage_dt_s, schedule_times_s, schedule_feet, stance_feet, p_pred, feet_pred)
    if not _stage_rows(p_pred, feet_pred, mass, mu_s, u_min, faces, M, J, d):
        return STEP_SINGULAR_SUPPORT
    _gradient(F0, F1, F2, x_p, x_r, x_r_rate, f)
    if not _all_finite(f, d.reshape(-1)):
        return STEP_NON_FINITE_INPUT
    return STEP_OK


@_jit
def gi_mpc_solve(Hi, f, J, d, w, iters, x_p, stance_feet, mass, a, grf):  # pragma: no cover - compiled
    """Solve the assembled problem into the plan ``w`` (3N,) [m/s^2] (``iters[0]``: the dual active set's
    steps); the first input into ``a`` (3,) and its TIP forces into ``grf`` (2, 3) [N]. Returns a code."""
    code, steps = dual_active_set_core(Hi, f, J, d, w, GI_TOL_N, GI_MAX_ITER)
    iters[0] = steps
    if code != GI_OK:
        return STEP_MAX_ITER if code == GI_MAX_ITER_REACHED else STEP_INFEASIBLE
    if not _all_finite(w, w[0:1]):
        return STEP_NON_FINITE_SOLUTION
    for i in range(3):
        a[i] = w[i]
    if not grf_from_acceleration_into(x_p, stance_feet, a, mass, grf):
        for i in range(2):
            for j in range(3):
                grf[i, j] = np.nan
    return STEP_OK


@_jit
def gi_mpc_step(x_p, x_r, x_r_rate, time_s, stance_feet, schedule_times_s, schedule_feet, K, faces, mass, mu_s,
                u_min, dt, stage_dt_s, Hi, F0, F1, F2, p_pred, feet_pred, M, J, d, f, w, iters, a,
                grf):  # pragma: no cover - compiled
    """One ``mpc:gi_numba`` step (:func:`gi_mpc_assemble`, then :func:`gi_mpc_solve`); returns a code of
    :data:`governors.step_codes.STEP_NAMES`."""
    code = gi_mpc_assemble(x_p, x_r, x_r_rate, time_s, stance_feet, schedule_times_s, schedule_feet, K, faces, mass,
                           mu_s, u_min, dt, stage_dt_s, F0, F1, F2, p_pred, feet_pred, M, J, d, f)
    if code != STEP_OK:
        return code
    return gi_mpc_solve(Hi, f, J, d, w, iters, x_p, stance_feet, mass, a, grf)
