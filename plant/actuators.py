"""Actuator limits of the legs (NumPy reference; docs/plant.md section 2d): input saturation, leg yield, joint stops.

With :class:`plant.params.ActuatorParams` enabled, one physics step (:func:`rk4_step`) is:

1. the joint accelerations ``u_L`` clipped (:func:`clip_input`): to ``+-accel max``, then so that ``qd + u dt``
   stays within ``+-rate max`` (exact: ``u_L`` is held over the step);
2. the contact update and RK4 as in :func:`plant.integrate.rk4_step`, every stage's rates from :func:`derivative`:
   a leg whose axial compressive force would exceed ``leg_force_max_N`` at its own rate yields, its length rate
   being the one that holds the force at the limit (:func:`yield_forces`);
3. the leg rates of the yielding legs stored as the state's (the state stays consistent with the force law);
4. the joint stops (:func:`apply_stops`): a joint outside its range is put back on the bound, its outward rate
   zeroed.

Each step reports which limits acted per leg as a bitmask (:data:`LIMIT_YIELD`, :data:`LIMIT_STOP`,
:data:`LIMIT_RATE`, :data:`LIMIT_ACCEL`). The compiled twin is :mod:`plant.actuators_fast`.
"""

from __future__ import annotations

import numpy as np

from . import dynamics, integrate
from . import ground as ground_model
from . import kinematics as kin
from . import state as S
from .params import ActuatorParams, GroundParams, HuskyParams

LIMIT_YIELD, LIMIT_STOP, LIMIT_RATE, LIMIT_ACCEL = 1, 2, 4, 8
"""Bits of a leg's limit mask: the leg force limit (yield), a joint stop, a joint rate limit, an acceleration limit."""

SECANT_ITERATIONS = 6
"""Most secant updates of the yield rate (the ground force is affine in the foot velocity for a non-sliding foot:
the first update is then exact to rounding and the others stop at once)."""


def joint_limits(act: ActuatorParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per joint of ``u_L``'s order ``[phi(4), gamma(4), r(4)]``: ``(q_min, q_max, rate_max, accel_max)`` (12,) each."""
    q_min = np.repeat([act.hip_frontal_rad[0], act.hip_sagittal_rad[0], act.leg_length_m[0]], 4)
    q_max = np.repeat([act.hip_frontal_rad[1], act.hip_sagittal_rad[1], act.leg_length_m[1]], 4)
    rate = np.repeat([act.hip_rate_max_radps, act.hip_rate_max_radps, act.leg_rate_max_mps], 4)
    accel = np.repeat([act.hip_accel_max_radps2, act.hip_accel_max_radps2, act.leg_accel_max_mps2], 4)
    return q_min, q_max, rate, accel


def _per_leg(joint_flags: np.ndarray) -> np.ndarray:
    """(12,) bool per joint -> (4,) bool per leg (any of its three joints)."""
    return joint_flags.reshape(3, S.N_LEGS).any(axis=0)


def clip_input(x: np.ndarray, u_L: np.ndarray, act: ActuatorParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The joint accelerations of a step of ``dt`` [s] after the acceleration and rate limits, and the limit bits
    per leg (4,) int (:data:`LIMIT_ACCEL` where ``|u| > accel max`` was clipped, :data:`LIMIT_RATE` where
    ``qd + u dt`` would have left ``+-rate max``)."""
    _, _, rate, accel = joint_limits(act)
    qd = x[S.QD_LEGS]
    u = np.minimum(np.maximum(u_L, -accel), accel)
    clipped = np.minimum(np.maximum(u, (-rate - qd) / dt), (rate - qd) / dt)
    bits = LIMIT_ACCEL * _per_leg(u != u_L) | LIMIT_RATE * _per_leg(clipped != u)
    return clipped, bits.astype(np.int64)


def leg_axes(x: np.ndarray) -> np.ndarray:
    """Unit vector along each leg from the hip to the foot, world (4, 3): ``d p_F / d r``."""
    return kin.leg_vector(x[S.PHI], x[S.GAMMA], np.ones(S.N_LEGS)) @ kin.rotation(x).T


def axial_forces(forces: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Axial compressive force of each leg (4,) [N]: the ground force along the foot-to-hip direction."""
    return -np.sum(forces * axes, axis=1)


def yield_forces(x: np.ndarray, husky: HuskyParams, ground: GroundParams,
                 act: ActuatorParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ground forces (4, 3) [N], the leg length rates (4,) [m/s] and the yielding legs (4,) bool at ``x``.

    A leg whose axial force at its own rate ``rd`` exceeds ``F_max`` yields: its rate ``s`` solves
    ``F_a(s) = F_max`` with the foot velocity ``v(s) = v(rd) + (s - rd) e`` (``e``: :func:`leg_axes`), by secant
    steps on the ground model (:data:`SECANT_ITERATIONS`). The others keep ``rd`` and their forces.
    """
    pos, vel = kin.foot_positions(x, husky), kin.foot_velocities(x, husky)
    anchors = dynamics.anchors(x)
    forces = ground_model.contact_forces(pos, vel, ground, anchors)
    axes = leg_axes(x)
    rates = np.array(x[S.LENGTH_RATE], dtype=float)
    f_max = act.leg_force_max_N
    yielding = axial_forces(forces, axes) > f_max
    for leg in np.flatnonzero(yielding):
        rates[leg] = _yield_rate(pos, vel, anchors, ground, axes, leg, rates[leg], f_max, _slope_guess(ground))
        vel[leg] = vel[leg] + (rates[leg] - x[S.LENGTH_RATE][leg]) * axes[leg]
    if yielding.any():
        forces = ground_model.contact_forces(pos, vel, ground, anchors)
    return forces, rates, yielding


def _slope_guess(ground: GroundParams) -> float:
    """A first guess of ``dF_a / ds`` [N s/m] for the secant's second point: the ground's dampers (1 if none)."""
    guess = ground.k_dz + (ground.d_t if ground.stick_slip else 0.0)
    return guess if guess > 0.0 else 1.0


def _yield_rate(pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray, ground: GroundParams, axes: np.ndarray,
                leg: int, rd: float, f_max: float, slope: float) -> float:
    """The leg rate ``s`` [m/s] with ``F_a(s) = f_max`` for leg ``leg`` (secant from ``rd``; ``vel`` not changed)."""
    trial = np.array(vel, dtype=float)

    def excess(s: float) -> float:
        trial[leg] = vel[leg] + (s - rd) * axes[leg]
        u = ground_model.contact_forces(pos, trial, ground, anchors)[leg]
        return float(-(u[0] * axes[leg, 0] + u[1] * axes[leg, 1] + u[2] * axes[leg, 2])) - f_max

    s_prev, f_prev = rd, excess(rd)
    s = rd - f_prev / slope
    for k in range(SECANT_ITERATIONS):
        f = excess(s)
        if f == 0.0 or f == f_prev:
            return rd if k == 0 and f != 0.0 else s  # the force does not depend on the rate: no yield through it
        s, s_prev, f_prev = s - f * (s - s_prev) / (f - f_prev), s, f
    return s


def derivative(x: np.ndarray, u_L: np.ndarray, husky: HuskyParams, ground: GroundParams, act: ActuatorParams,
               external_force_N: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``xdot`` (STATE_SIZE,) with the yield rule (:func:`yield_forces`: the yielding legs' length rates and the
    ground forces at them) and the yielding legs (4,) bool."""
    forces, rates, yielding = yield_forces(x, husky, ground, act)
    xdot = dynamics.derivative_with_forces(x, u_L, forces, husky, external_force_N)
    xdot[S.LENGTH] = rates
    return xdot, yielding


def apply_stops(x: np.ndarray, act: ActuatorParams) -> np.ndarray:
    """In place on ``x``: every joint outside its range put on the bound and its outward rate zeroed; returns the
    legs stopped (4,) bool."""
    q_min, q_max, _, _ = joint_limits(act)
    q = x[S.Q_LEGS]
    low, high = q < q_min, q > q_max
    qd = x[S.QD_LEGS]
    x[S.Q_LEGS] = np.where(low, q_min, np.where(high, q_max, q))
    x[S.QD_LEGS] = np.where((low & (qd < 0.0)) | (high & (qd > 0.0)), 0.0, qd)
    return _per_leg(low | high)


def rk4_step(x: np.ndarray, u_L: np.ndarray, dt: float, husky: HuskyParams, ground: GroundParams,
             act: ActuatorParams, external_force_N: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One physics step with the actuator limits (the module's steps 1-4); returns the next state (STATE_SIZE,)
    and the limit bits per leg (4,) int."""
    u, bits = clip_input(x, u_L, act, dt)
    x = dynamics.update_contact_state(x, husky, ground, dt)
    seen = np.zeros(S.N_LEGS, dtype=bool)

    def rates(z: np.ndarray) -> np.ndarray:
        xdot, yielding = derivative(z, u, husky, ground, act, external_force_N)
        seen[:] |= yielding
        return xdot

    x_next = integrate.rk4(rates, x, dt)
    x_next[S.ROTATION] = integrate.orthonormalise(x_next[S.ROTATION].reshape(3, 3)).ravel()
    _, leg_rates, yielding = yield_forces(x_next, husky, ground, act)
    x_next[S.LENGTH_RATE] = leg_rates
    seen |= yielding
    stopped = apply_stops(x_next, act)
    return x_next, bits | LIMIT_YIELD * seen | LIMIT_STOP * stopped


def leg_forces(x: np.ndarray, husky: HuskyParams, ground: GroundParams, act: ActuatorParams | None) -> np.ndarray:
    """Axial compressive force of each leg at ``x`` (4,) [N] (with the yield rule where ``act`` is enabled)."""
    if act is not None and act.enabled:
        forces = yield_forces(x, husky, ground, act)[0]
    else:
        forces = dynamics.ground_forces(x, husky, ground)
    return axial_forces(forces, leg_axes(x))
