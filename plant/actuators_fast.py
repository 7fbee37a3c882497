"""Compiled (numba) twin of :mod:`plant.actuators`: the physics step with the actuator limits.

The kernels read the limits from the packed ``body`` (:data:`plant.params_fast.ACTUATORS`, from ``B_ACT`` on) and
OR the limit bits of each leg into ``body[B_LIMITS + leg]`` (cleared by the caller: :class:`plant.hrom.HROM` before
every step, the closed loop once per control step). Only the limited step comes here: with the limits disabled
(``body[B_ACT_ON] == 0``) the callers run :mod:`plant.integrate_fast`'s step, today's arithmetic bit for bit. Each
kernel mirrors the NumPy reference named in its docstring; nothing here validates its input.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant.dynamics_fast import _body_rates
from plant.ground_fast import contact_forces_level_into, contact_forces_surface_into, update_contact_into
from plant.integrate_fast import W_K1, W_K2, W_K3, W_K4, W_STAGE_STATE, _rk4_combine
from plant.kinematics_fast import feet_body_into, feet_world_into
from plant.params_fast import (
    B_ACCEL_MAX,
    B_FORCE_MAX,
    B_LIMITS,
    B_Q_MAX,
    B_Q_MIN,
    B_RATE_MAX,
    G_D_T,
    G_K_DZ,
    G_MODEL,
    MODEL_STICK_SLIP,
    uniform_level,
)
from plant.state import CONTACT_STATE_SIZE, I_ANCHOR, I_GAMMA, I_LENGTH, I_PHI, I_QD, I_ROT, I_SLID, RIGID_STATE_SIZE

LIMIT_YIELD, LIMIT_STOP, LIMIT_RATE, LIMIT_ACCEL = 1, 2, 4, 8
"""The limit bits (:data:`plant.actuators.LIMIT_YIELD` ...)."""
SECANT_ITERATIONS = 6
"""Most secant updates of the yield rate (:data:`plant.actuators.SECANT_ITERATIONS`)."""


@njit(cache=True)
def _mark(body: np.ndarray, leg: int, bit: int) -> None:
    """OR ``bit`` into leg ``leg``'s limit bits in ``body``."""
    body[B_LIMITS + leg] = float(int(body[B_LIMITS + leg]) | bit)


@njit(cache=True)
def forces_into(pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray, ground: np.ndarray, forces: np.ndarray,
                sliding: np.ndarray) -> None:
    """The ground forces of the feet at ``pos``, ``vel`` (level or surface kernel, as the ground is)."""
    if uniform_level(ground):
        contact_forces_level_into(pos, vel, anchors, ground, forces, sliding)
    else:
        contact_forces_surface_into(pos, vel, anchors, ground, forces, sliding)


@njit(cache=True)
def clip_input_into(x: np.ndarray, u_L: np.ndarray, body: np.ndarray, dt: float, u: np.ndarray) -> None:
    """``u`` (12,) = ``u_L`` clipped to ``+-accel max``, then so that ``qd + u dt`` stays within ``+-rate max``;
    marks :data:`LIMIT_ACCEL` / :data:`LIMIT_RATE` (ref. :func:`plant.actuators.clip_input`)."""
    for j in range(12):
        kind = j // 4
        a_max = body[B_ACCEL_MAX + kind]
        r_max = body[B_RATE_MAX + kind]
        v = u_L[j]
        c = min(max(v, -a_max), a_max)
        if c != v:
            _mark(body, j % 4, LIMIT_ACCEL)
        qd = x[I_QD + j]
        d = min(max(c, (-r_max - qd) / dt), (r_max - qd) / dt)
        if d != c:
            _mark(body, j % 4, LIMIT_RATE)
        u[j] = d


@njit(cache=True)
def leg_axes_into(x: np.ndarray, axes: np.ndarray) -> None:
    """Unit vector along each leg from hip to foot, world, into ``axes`` (4, 3) (ref.
    :func:`plant.actuators.leg_axes`)."""
    for leg in range(4):
        sp, cp = math.sin(x[I_PHI + leg]), math.cos(x[I_PHI + leg])
        sg, cg = math.sin(x[I_GAMMA + leg]), math.cos(x[I_GAMMA + leg])
        e0, e1, e2 = -1.0 * sg, 1.0 * sp * cg, -1.0 * cp * cg
        for k in range(3):
            axes[leg, k] = x[I_ROT + 3 * k] * e0 + x[I_ROT + 3 * k + 1] * e1 + x[I_ROT + 3 * k + 2] * e2


@njit(cache=True)
def axial(forces: np.ndarray, axes: np.ndarray, leg: int) -> float:
    """Axial compressive force of leg ``leg`` [N] (ref. :func:`plant.actuators.axial_forces`)."""
    return -(forces[leg, 0] * axes[leg, 0] + forces[leg, 1] * axes[leg, 1] + forces[leg, 2] * axes[leg, 2])


@njit(cache=True)
def _slope_guess(ground: np.ndarray) -> float:
    """First guess of ``dF_a / ds`` (ref. :func:`plant.actuators._slope_guess`)."""
    guess = ground[G_K_DZ] + (ground[G_D_T] if ground[G_MODEL] == MODEL_STICK_SLIP else 0.0)
    return guess if guess > 0.0 else 1.0


@njit(cache=True)
def _excess(s: float, rd: float, leg: int, pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray,
            ground: np.ndarray, axes: np.ndarray, f_max: float, trial: np.ndarray, tforces: np.ndarray,
            tsliding: np.ndarray) -> float:
    """``F_a(s) - f_max`` of leg ``leg`` at the leg rate ``s`` (``trial``: ``vel`` with that leg's row moved)."""
    for k in range(3):
        trial[leg, k] = vel[leg, k] + (s - rd) * axes[leg, k]
    forces_into(pos, trial, anchors, ground, tforces, tsliding)
    return axial(tforces, axes, leg) - f_max


@njit(cache=True)
def _yield_rate(leg: int, rd: float, pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray, ground: np.ndarray,
                axes: np.ndarray, f_max: float) -> float:
    """The leg rate with ``F_a = f_max`` by secant steps from ``rd`` (ref. :func:`plant.actuators._yield_rate`)."""
    trial = vel.copy()
    tforces = np.empty((4, 3))
    tsliding = np.empty(4)
    s_prev = rd
    f_prev = _excess(rd, rd, leg, pos, vel, anchors, ground, axes, f_max, trial, tforces, tsliding)
    s = rd - f_prev / _slope_guess(ground)
    for k in range(SECANT_ITERATIONS):
        f = _excess(s, rd, leg, pos, vel, anchors, ground, axes, f_max, trial, tforces, tsliding)
        if f == 0.0 or f == f_prev:
            return rd if k == 0 and f != 0.0 else s  # the force does not depend on the rate: no yield through it
        s, s_prev, f_prev = s - f * (s - s_prev) / (f - f_prev), s, f
    return s


@njit(cache=True)
def yield_forces_into(x: np.ndarray, body: np.ndarray, ground: np.ndarray, anchors: np.ndarray, pos: np.ndarray,
                      vel: np.ndarray, forces: np.ndarray, sliding: np.ndarray, rates: np.ndarray) -> int:
    """The ground forces ``forces`` (4, 3) and leg length rates ``rates`` (4,) with the yield rule, for the feet at
    ``pos``, ``vel`` (``vel`` is moved to the yield rates); returns the yielding legs as bits ``1 << leg`` (ref.
    :func:`plant.actuators.yield_forces`)."""
    forces_into(pos, vel, anchors, ground, forces, sliding)
    axes = np.empty((4, 3))
    leg_axes_into(x, axes)
    f_max = body[B_FORCE_MAX]
    mask = 0
    for leg in range(4):
        rates[leg] = x[I_QD + I_LENGTH + leg]
        if axial(forces, axes, leg) > f_max:
            mask |= 1 << leg
    if mask == 0:
        return 0
    for leg in range(4):
        if mask & (1 << leg):
            rd = rates[leg]
            rates[leg] = _yield_rate(leg, rd, pos, vel, anchors, ground, axes, f_max)
            for k in range(3):
                vel[leg, k] = vel[leg, k] + (rates[leg] - rd) * axes[leg, k]
    forces_into(pos, vel, anchors, ground, forces, sliding)
    return mask


@njit(cache=True)
def _stage(xt: np.ndarray, u: np.ndarray, body: np.ndarray, ground: np.ndarray, anchors: np.ndarray,
           out: np.ndarray, lever: np.ndarray, lever_rate: np.ndarray, pos: np.ndarray, vel: np.ndarray,
           forces: np.ndarray, sliding: np.ndarray, rates: np.ndarray) -> None:
    """One RK4 stage's rates with the yield rule into ``out[0:42]`` (ref. :func:`plant.actuators.derivative`)."""
    feet_body_into(xt, body, lever, lever_rate)
    feet_world_into(xt, lever, lever_rate, pos, vel)
    mask = yield_forces_into(xt, body, ground, anchors, pos, vel, forces, sliding, rates)
    _body_rates(xt, u, body, forces, lever, out)
    for leg in range(4):
        out[I_LENGTH + leg] = rates[leg]
        if mask & (1 << leg):
            _mark(body, leg, LIMIT_YIELD)


@njit(cache=True)
def apply_stops_into(out: np.ndarray, body: np.ndarray) -> None:
    """Joints outside their range put on the bound, outward rates zeroed; marks :data:`LIMIT_STOP` (ref.
    :func:`plant.actuators.apply_stops`)."""
    for j in range(12):
        kind = j // 4
        q = out[I_PHI + j]
        qd = out[I_QD + j]
        lo, hi = body[B_Q_MIN + kind], body[B_Q_MAX + kind]
        if q < lo:
            out[I_PHI + j] = lo
            if qd < 0.0:
                out[I_QD + j] = 0.0
            _mark(body, j % 4, LIMIT_STOP)
        elif q > hi:
            out[I_PHI + j] = hi
            if qd > 0.0:
                out[I_QD + j] = 0.0
            _mark(body, j % 4, LIMIT_STOP)


@njit(cache=True)
def rk4_step_limited_into(x: np.ndarray, u_L: np.ndarray, dt: float, body: np.ndarray, ground: np.ndarray,
                          work: np.ndarray, out: np.ndarray) -> None:
    """One physics step with the actuator limits into ``out`` (may be ``x``; ``u_L`` is not changed): input
    clipping, contact update, RK4 with the yield rule, the yield rates stored, the joint stops; the limit bits
    OR-ed into ``body[B_LIMITS:B_LIMITS + 4]`` (ref. :func:`plant.actuators.rk4_step`)."""
    u = np.empty(12)
    clip_input_into(x, u_L, body, dt, u)
    lever, lever_rate = np.empty((4, 3)), np.empty((4, 3))
    pos, vel, forces = np.empty((4, 3)), np.empty((4, 3)), np.empty((4, 3))
    sliding, rates = np.empty(4), np.empty(4)
    contact = np.empty(CONTACT_STATE_SIZE)
    k1, k2, k3, k4, xt = work[W_K1], work[W_K2], work[W_K3], work[W_K4], work[W_STAGE_STATE]
    feet_body_into(x, body, lever, lever_rate)
    feet_world_into(x, lever, lever_rate, pos, vel)
    update_contact_into(x, pos, vel, ground, dt, contact)
    anchors = contact[0:8]
    half = 0.5 * dt
    _stage(x, u, body, ground, anchors, k1, lever, lever_rate, pos, vel, forces, sliding, rates)
    for j in range(RIGID_STATE_SIZE):
        xt[j] = x[j] + half * k1[j]
    _stage(xt, u, body, ground, anchors, k2, lever, lever_rate, pos, vel, forces, sliding, rates)
    for j in range(RIGID_STATE_SIZE):
        xt[j] = x[j] + half * k2[j]
    _stage(xt, u, body, ground, anchors, k3, lever, lever_rate, pos, vel, forces, sliding, rates)
    for j in range(RIGID_STATE_SIZE):
        xt[j] = x[j] + dt * k3[j]
    _stage(xt, u, body, ground, anchors, k4, lever, lever_rate, pos, vel, forces, sliding, rates)
    _rk4_combine(x, dt, k1, k2, k3, k4, contact, out)
    feet_body_into(out, body, lever, lever_rate)
    feet_world_into(out, lever, lever_rate, pos, vel)
    mask = yield_forces_into(out, body, ground, out[I_ANCHOR:I_SLID], pos, vel, forces, sliding, rates)
    for leg in range(4):
        out[I_QD + I_LENGTH + leg] = rates[leg]
        if mask & (1 << leg):
            _mark(body, leg, LIMIT_YIELD)
    apply_stops_into(out, body)


@njit(cache=True)
def derivative_limited_into(x: np.ndarray, u_L: np.ndarray, body: np.ndarray, ground: np.ndarray,
                            out: np.ndarray) -> None:
    """``xdot`` with the yield rule into ``out`` (STATE_SIZE,), zero over the contact state; ``u_L`` as given (not
    clipped) and no limit bits marked (ref. :func:`plant.actuators.derivative`)."""
    lever, lever_rate = np.empty((4, 3)), np.empty((4, 3))
    pos, vel, forces = np.empty((4, 3)), np.empty((4, 3)), np.empty((4, 3))
    rates = np.empty(4)
    feet_body_into(x, body, lever, lever_rate)
    feet_world_into(x, lever, lever_rate, pos, vel)
    yield_forces_into(x, body, ground, x[I_ANCHOR:I_SLID], pos, vel, forces, np.empty(4), rates)
    _body_rates(x, u_L, body, forces, lever, out)
    for leg in range(4):
        out[I_LENGTH + leg] = rates[leg]
    for j in range(RIGID_STATE_SIZE, out.shape[0]):
        out[j] = 0.0


@njit(cache=True)
def ground_forces_limited(x: np.ndarray, body: np.ndarray, ground: np.ndarray, forces: np.ndarray) -> None:
    """The ground forces at ``x`` with the yield rule into ``forces`` (4, 3) (ref.
    :func:`plant.actuators.yield_forces`)."""
    lever, lever_rate = np.empty((4, 3)), np.empty((4, 3))
    pos, vel = np.empty((4, 3)), np.empty((4, 3))
    feet_body_into(x, body, lever, lever_rate)
    feet_world_into(x, lever, lever_rate, pos, vel)
    yield_forces_into(x, body, ground, x[I_ANCHOR:I_SLID], pos, vel, forces, np.empty(4), np.empty(4))


@njit(cache=True)
def leg_forces_into(x: np.ndarray, forces: np.ndarray, out: np.ndarray) -> None:
    """Axial compressive force of each leg (4,) [N] for the ground forces ``forces`` (4, 3) at ``x``."""
    axes = np.empty((4, 3))
    leg_axes_into(x, axes)
    for leg in range(4):
        out[leg] = axial(forces, axes, leg)
