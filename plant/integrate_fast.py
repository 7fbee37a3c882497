"""Compiled (numba) twin of :mod:`plant.integrate`: the contact update, one RK4 step and re-orthonormalisation.

Every step first updates the contact state for the state it starts from
(:func:`plant.ground_fast.update_contact_into`, ref. :func:`plant.ground.update_contact_state`), then
integrates the other 42 entries with RK4 while the anchors are held (the stages:
:mod:`plant.dynamics_fast`). The kernels take the state ``x`` (:mod:`plant.state`), the packed ``body`` and
``ground`` (:func:`plant.params_fast.pack_params`) and the caller's scratch ``work`` (:data:`WORK_ROWS`,
STATE_SIZE), whose rows are :data:`RK4_WORK`. Nothing here validates its input except
:func:`checked_rk4_step_into`, which reports non-finite input by a status code (the check then costs no
extra pass in Python; :class:`plant.hrom.HROM`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant.dynamics_fast import derivative_level_into, derivative_surface_into, rates_level_into, rates_surface_into
from plant.ground_fast import CONTACT_SLID, update_contact_level_into, update_contact_surface_into
from plant.kinematics_fast import feet_body_into, feet_world_into
from plant.layout import Layout
from plant.params_fast import uniform_level
from plant.state import CONTACT_STATE_SIZE, I_ANCHOR, I_ROT, RIGID_STATE_SIZE

RK4_WORK = Layout([("k1", 1), ("k2", 1), ("k3", 1), ("k4", 1), ("stage_state", 1), ("feet", 2)])
"""Rows of the RK4 scratch ``work`` (each STATE_SIZE wide): the four stage rates, the stage state, and two rows
holding the stages' per-foot scratch (levers, their rates, feet, velocities, forces, sliding flags, the step's
contact state: :func:`_feet_scratch`), so that a step allocates nothing (seven small arrays a step cost about
0.2 us of a 3 us step, AMD EPYC)."""
WORK_ROWS = RK4_WORK.size
"""Rows of the RK4 scratch ``work`` (WORK_ROWS, STATE_SIZE) that the step kernels take."""
W_K1, W_K2, W_K3, W_K4 = (RK4_WORK.offset(name) for name in ("k1", "k2", "k3", "k4"))
W_STAGE_STATE = RK4_WORK.offset("stage_state")
W_FEET = RK4_WORK.offset("feet")

STATUS_OK, STATUS_BAD_STATE, STATUS_BAD_INPUT = 0, 1, 2
"""Return codes of :func:`checked_rk4_step_into`: stepped, a non-finite ``x``, a non-finite ``u_L``."""


@njit(cache=True)
def orthonormalise_rows(out: np.ndarray) -> None:
    """In place on ``out[I_ROT:I_ROT + 9]`` (R_B row-major): ``R <- R (3 I - R^T R) / 2`` (ref.
    :func:`plant.integrate.orthonormalise`)."""
    R = np.empty((3, 3))
    for k in range(3):
        for j in range(3):
            R[k, j] = out[I_ROT + 3 * k + j]
    C = np.empty((3, 3))
    for j in range(3):
        for m in range(3):
            s = 0.0
            for k in range(3):
                s += R[k, j] * R[k, m]
            C[j, m] = (1.5 if j == m else 0.0) - 0.5 * s
    for k in range(3):
        for m in range(3):
            out[I_ROT + 3 * k + m] = R[k, 0] * C[0, m] + R[k, 1] * C[1, m] + R[k, 2] * C[2, m]


@njit(cache=True, inline="always")
def _feet_scratch(work: np.ndarray):
    """Views of ``work``'s ``feet`` rows: ``lever``, ``lever_rate``, ``pos``, ``vel``, ``forces`` (4, 3) each,
    ``sliding`` (4,) and ``contact`` (CONTACT_STATE_SIZE,), the stages' scratch (no allocation)."""
    flat = work[W_FEET:W_FEET + 2].reshape(-1)
    return (flat[0:12].reshape((4, 3)), flat[12:24].reshape((4, 3)), flat[24:36].reshape((4, 3)),
            flat[36:48].reshape((4, 3)), flat[48:60].reshape((4, 3)), flat[60:64],
            flat[64:64 + CONTACT_STATE_SIZE])


@njit(cache=True)
def rk4_step_into(x: np.ndarray, u_L: np.ndarray, dt: float, body: np.ndarray, ground: np.ndarray,
                  work: np.ndarray, out: np.ndarray) -> None:
    """Contact update, one RK4 step and re-orthonormalisation into ``out`` (STATE_SIZE,), which may be ``x``.

    The contact state is updated once for ``x`` (:func:`plant.ground_fast.update_contact_into`, sharing the first
    stage's foot kinematics) and held over the step. ``work`` is caller-provided scratch of shape
    (WORK_ROWS, STATE_SIZE) (ref. :func:`plant.integrate.rk4_step`).

    Dispatches on the ground's kind: level ground without patches (:func:`plant.params_fast.uniform_level`) runs
    :func:`rk4_step_level_into`, whose kernels are the level-only plant's, else
    :func:`rk4_step_surface_into`. Hot loops pick the kernel once and call it directly
    (:class:`plant.hrom.HROM`, :func:`plant.gait_fast.advance`): the two are the same RK4 with different
    contact kernels, written out twice, because a branch inside the stages' contact kernel made the level
    step 2-5 % slower and the extra call level of this dispatcher 1.5-3 % (measured, interleaved).
    """
    if uniform_level(ground):
        rk4_step_level_into(x, u_L, dt, body, ground, work, out)
    else:
        rk4_step_surface_into(x, u_L, dt, body, ground, work, out)


@njit(cache=True)
def rk4_step_level_into(x: np.ndarray, u_L: np.ndarray, dt: float, body: np.ndarray, ground: np.ndarray,
                        work: np.ndarray, out: np.ndarray) -> None:
    """:func:`rk4_step_into` on level ground without patches (the level-only plant's arithmetic)."""
    lever, lever_rate, pos, vel, forces, sliding, contact = _feet_scratch(work)
    k1, k2, k3, k4, xt = work[W_K1], work[W_K2], work[W_K3], work[W_K4], work[W_STAGE_STATE]
    n = RIGID_STATE_SIZE
    half = 0.5 * dt
    feet_body_into(x, body, lever, lever_rate)
    feet_world_into(x, lever, lever_rate, pos, vel)
    update_contact_level_into(x, pos, vel, ground, dt, contact)
    anchors = contact[0:CONTACT_SLID]
    rates_level_into(x, u_L, body, ground, anchors, k1, lever, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + half * k1[j]
    derivative_level_into(xt, u_L, body, ground, anchors, k2, lever, lever_rate, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + half * k2[j]
    derivative_level_into(xt, u_L, body, ground, anchors, k3, lever, lever_rate, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + dt * k3[j]
    derivative_level_into(xt, u_L, body, ground, anchors, k4, lever, lever_rate, pos, vel, forces, sliding)
    _rk4_combine(x, dt, k1, k2, k3, k4, contact, out)


@njit(cache=True)
def rk4_step_surface_into(x: np.ndarray, u_L: np.ndarray, dt: float, body: np.ndarray, ground: np.ndarray,
                          work: np.ndarray, out: np.ndarray) -> None:
    """:func:`rk4_step_into` on a slope and/or with friction patches (the surface-frame kernels; correct on
    any ground, level included, to rounding)."""
    lever, lever_rate, pos, vel, forces, sliding, contact = _feet_scratch(work)
    k1, k2, k3, k4, xt = work[W_K1], work[W_K2], work[W_K3], work[W_K4], work[W_STAGE_STATE]
    n = RIGID_STATE_SIZE
    half = 0.5 * dt
    feet_body_into(x, body, lever, lever_rate)
    feet_world_into(x, lever, lever_rate, pos, vel)
    update_contact_surface_into(x, pos, vel, ground, dt, contact)
    anchors = contact[0:CONTACT_SLID]
    rates_surface_into(x, u_L, body, ground, anchors, k1, lever, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + half * k1[j]
    derivative_surface_into(xt, u_L, body, ground, anchors, k2, lever, lever_rate, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + half * k2[j]
    derivative_surface_into(xt, u_L, body, ground, anchors, k3, lever, lever_rate, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + dt * k3[j]
    derivative_surface_into(xt, u_L, body, ground, anchors, k4, lever, lever_rate, pos, vel, forces, sliding)
    _rk4_combine(x, dt, k1, k2, k3, k4, contact, out)


@njit(cache=True)
def _rk4_combine(x: np.ndarray, dt: float, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray,
                 contact: np.ndarray, out: np.ndarray) -> None:
    """The RK4 update of the rigid state from the stages, the held contact state and the re-orthonormalisation."""
    sixth = dt / 6.0
    for j in range(RIGID_STATE_SIZE):
        out[j] = x[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    for j in range(CONTACT_STATE_SIZE):
        out[I_ANCHOR + j] = contact[j]
    orthonormalise_rows(out)


@njit(cache=True)
def checked_rk4_step_into(x: np.ndarray, u_L: np.ndarray, dt: float, body: np.ndarray, ground: np.ndarray,
                          work: np.ndarray, out: np.ndarray) -> int:
    """:func:`rk4_step_into` after a finiteness check; returns :data:`STATUS_OK`, ``_BAD_STATE`` or ``_BAD_INPUT``."""
    for j in range(x.shape[0]):
        if not math.isfinite(x[j]):
            return STATUS_BAD_STATE
    for j in range(u_L.shape[0]):
        if not math.isfinite(u_L[j]):
            return STATUS_BAD_INPUT
    if uniform_level(ground):
        rk4_step_level_into(x, u_L, dt, body, ground, work, out)
    else:
        rk4_step_surface_into(x, u_L, dt, body, ground, work, out)
    return STATUS_OK
