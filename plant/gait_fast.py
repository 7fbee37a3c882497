"""Compiled (numba) twin of :mod:`plant.gait`: the supervisory trot controller and the closed loop.

:mod:`plant.gait` is the readable NumPy reference; ``tests/plant/test_gait.py`` holds the two equal.
The plant itself is the plant engineer's kernels (:mod:`plant.integrate_fast` ``rk4_step_*_into``,
:mod:`plant.kinematics_fast`, ...), called from here so the whole physics step stays compiled.

Everything works on plain float64 arrays:

* ``x`` (STATE_SIZE,): the HROM state with its contact state (layout in :mod:`plant.state`);
* ``body`` (BODY_SIZE,), ``ground`` (GROUND_SIZE,): :func:`plant.params_fast.pack_params`;
* ``prm`` (N_PRM,): the gait parameters, :meth:`plant.gait.GaitParams.pack` (indices ``P_*``, bound from
  :data:`plant.gait.GAIT_PARAMS`);
* ``cs`` (N_CS,): the controller's memory (indices ``C_*``, bound from :data:`plant.gait.GAIT_MEMORY`),
  :func:`plant.gait.new_controller_memory`;
* ``profile`` (SPEED_PROFILE_SIZE,): the target speed over time (:data:`SPEED_PROFILE`, :func:`pack_speed_profile`).

One physics step (:func:`physics_step`): controller -> joint accelerations ``u_L`` (held over the
step) -> RK4 of the plant. :func:`advance` does ``n_sub`` of them with one commanded body
acceleration ``a`` (one control period). :func:`switch_phase` starts a new stance phase.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant import actuators_fast, integrate_fast, kinematics_fast, params_fast
from plant.exceptions import InputError
from plant.gait import GAIT_MEMORY, GAIT_PARAMS
from plant.layout import Layout
from plant.state import I_GAMMA, I_LENGTH, I_OMEGA, I_PHI, I_POS, I_QD, I_ROT, I_VEL

# ---------------------------------------------------------------- packed gait parameters (plant.gait.GAIT_PARAMS)
P_JOINT_KP, P_JOINT_KD = GAIT_PARAMS.offset("joint_kp_1ps2"), GAIT_PARAMS.offset("joint_kd_1ps")
P_STEP_TIME, P_SWING_APEX = GAIT_PARAMS.offset("step_time_s"), GAIT_PARAMS.offset("swing_apex_m")
P_SWING_OFFSET_X, P_TD_DEPTH = GAIT_PARAMS.offset("swing_offset_x_m"), GAIT_PARAMS.offset("touchdown_depth_m")
P_CAPTURE_GAIN, P_NEUTRAL_POINT = GAIT_PARAMS.offset("capture_gain_s"), GAIT_PARAMS.offset("neutral_point")
P_PLACE_VEL_FB = GAIT_PARAMS.offset("placement_velocity_feedback")
P_ATT_ON, P_ATT_KP = GAIT_PARAMS.offset("attitude_control"), GAIT_PARAMS.offset("attitude_kp_1ps2")
P_ATT_KD, P_HEIGHT_DAMP = GAIT_PARAMS.offset("attitude_kd_1ps"), GAIT_PARAMS.offset("height_damping_1ps")
P_TD_VEL_FIX = GAIT_PARAMS.offset("touchdown_velocity_fix")
P_SLOPE_TAN, P_SLOPE_SEC = GAIT_PARAMS.offset("slope_tan"), GAIT_PARAMS.offset("slope_sec")
P_HEAD_PLACE, P_HEAD_GAIN = GAIT_PARAMS.offset("heading_placement"), GAIT_PARAMS.offset("heading_gain")
P_ATT_HEAD, P_STEERING = GAIT_PARAMS.offset("attitude_heading"), GAIT_PARAMS.offset("steering")
N_PRM = GAIT_PARAMS.size

# ---------------------------------------------------------------- controller memory (plant.gait.GAIT_MEMORY)
C_D, C_DD = GAIT_MEMORY.offset("foot_offset_m"), GAIT_MEMORY.offset("foot_offset_rate_mps")
C_SW0, C_SWT = GAIT_MEMORY.offset("swing_start_m"), GAIT_MEMORY.offset("swing_target_m")
C_TH, C_THD = GAIT_MEMORY.offset("attitude_ref_rad"), GAIT_MEMORY.offset("attitude_ref_rate_radps")
C_STANCE, C_VREF = GAIT_MEMORY.offset("stance"), GAIT_MEMORY.offset("velocity_ref_mps")
C_T0, C_T1 = GAIT_MEMORY.offset("phase_start_s"), GAIT_MEMORY.offset("phase_end_s")
C_HEADING, C_YAW_RATE = GAIT_MEMORY.offset("heading_ref_rad"), GAIT_MEMORY.offset("yaw_rate_ref_radps")
N_CS = GAIT_MEMORY.size


# ---------------------------------------------------------------- controller pieces
@njit(cache=True)
def rotvec_to_matrix(th):
    """Rodrigues: rotation matrix (3, 3) of the rotation vector ``th`` (3,) [rad]."""
    angle = math.sqrt(th[0] * th[0] + th[1] * th[1] + th[2] * th[2])
    K = np.array([[0.0, -th[2], th[1]], [th[2], 0.0, -th[0]], [-th[1], th[0], 0.0]])
    if angle < 1e-12:
        return np.eye(3) + K
    a = math.sin(angle) / angle
    b = (1.0 - math.cos(angle)) / (angle * angle)
    return np.eye(3) + a * K + b * (K @ K)


@njit(cache=True)
def matrix_to_rotvec(R):
    """Inverse of :func:`rotvec_to_matrix` for rotations below pi [rad]."""
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    c = max(-1.0, min(1.0, c))
    angle = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-9:
        return 0.5 * v
    return v * (angle / (2.0 * math.sin(angle)))


@njit(cache=True)
def swing_curve(p0, p1, apex, s):
    """Swing curve at phase ``s`` (clipped to [0, 1]): position (3,) and d/ds (3,) (ref.
    :func:`plant.gait.swing_curve`)."""
    s = min(1.0, max(0.0, s))
    h = 3.0 * s * s - 2.0 * s * s * s
    dh = 6.0 * s - 6.0 * s * s
    pos = np.empty(3)
    der = np.empty(3)
    for k in range(2):
        pos[k] = p0[k] + (p1[k] - p0[k]) * h
        der[k] = (p1[k] - p0[k]) * dh
    z0, z1 = p0[2], p1[2]
    c = 0.5 * (z0 + z1) + apex * 8.0 / 3.0
    t = 1.0 - s
    pos[2] = z0 * (t**4 + 4.0 * s * t**3) + c * 6.0 * s * s * t * t + z1 * (4.0 * s**3 * t + s**4)
    der[2] = 12.0 * ((c - z0) * s * t * t + (z1 - c) * s * s * t)
    return pos, der


@njit(cache=True)
def wrap_angle(angle):
    """``angle`` wrapped into [-pi, pi) [rad] (ref. :func:`plant.gait.wrap_angle`)."""
    return angle - 2.0 * math.pi * math.floor((angle + math.pi) / (2.0 * math.pi))


@njit(cache=True)
def touchdown_yaw(x, cs, prm, t, t_end):
    """The turning law's yaw of the touchdown target's hip offset [rad] (ref. :func:`plant.gait.touchdown_yaw`)."""
    yaw = math.atan2(x[I_ROT + 3], x[I_ROT])
    if prm[P_HEAD_PLACE] == 0.0:
        return yaw
    omega_r = cs[C_YAW_RATE]
    if prm[P_PLACE_VEL_FB] > 0.0:  # world yaw rate: row 2 of R_B times the body angular velocity
        omega_p = x[I_ROT + 6] * x[I_OMEGA] + x[I_ROT + 7] * x[I_OMEGA + 1] + x[I_ROT + 8] * x[I_OMEGA + 2]
    else:
        omega_p = omega_r
    half = 0.5 * prm[P_STEP_TIME]
    predicted = yaw + omega_p * (max(0.0, t_end - t) + half)
    wanted = cs[C_HEADING] + omega_r * (t_end - cs[C_T0] + half)
    return predicted + prm[P_HEAD_GAIN] * wrap_angle(wanted - predicted)


@njit(cache=True)
def touchdown_target(x, cs, body, prm, leg, t, t_end):
    """Planned touchdown point (3,) of ``leg`` for a phase ending at ``t_end``, world [m] (ref. ``plant.gait``)."""
    hx = body[params_fast.B_HIPS + 3 * leg]
    hy = body[params_fast.B_HIPS + 3 * leg + 1]
    if prm[P_STEERING] > 0.0:
        yaw = touchdown_yaw(x, cs, prm, t, t_end)
    else:
        yaw = math.atan2(x[I_ROT + 3], x[I_ROT])  # R[1, 0], R[0, 0]
    cy, sy = math.cos(yaw), math.sin(yaw)
    remaining = max(0.0, t_end - t)
    fb = prm[P_PLACE_VEL_FB]
    T = prm[P_STEP_TIME]
    target = np.empty(3)
    for k in range(2):
        v = x[I_VEL + k]
        vr = cs[C_VREF + k]
        vp = fb * v + (1.0 - fb) * vr
        target[k] = x[I_POS + k] + vp * remaining + prm[P_NEUTRAL_POINT] * 0.5 * T * vp + prm[P_CAPTURE_GAIN] * (v - vr)
    target[0] += cy * (hx + prm[P_SWING_OFFSET_X]) - sy * hy
    target[1] += sy * (hx + prm[P_SWING_OFFSET_X]) + cy * hy
    if prm[P_SLOPE_TAN] == 0.0:
        target[2] = -prm[P_TD_DEPTH]
    else:  # on the surface, the depth along its normal
        target[2] = target[0] * prm[P_SLOPE_TAN] - prm[P_TD_DEPTH] * prm[P_SLOPE_SEC]
    return target


@njit(cache=True)
def _leg_pd(x, body, prm, leg, bx, by, bz, vx, vy, vz, u_leg):
    """Stiff joint PD towards the IK of the body-frame foot target ``b`` (rate ``v``); writes ``leg``'s ``u_leg``.

    IK: :func:`plant.kinematics_fast.leg_ik`; joint rates ``J^{-1} v`` with the closed-form inverse (the leg
    Jacobian has orthogonal columns of squared lengths ``(r cos gamma)^2, r^2, 1``).
    """
    lx = bx - body[params_fast.B_HIPS + 3 * leg]
    ly = by - body[params_fast.B_HIPS + 3 * leg + 1]
    lz = bz - body[params_fast.B_HIPS + 3 * leg + 2]
    phi, gamma, r = kinematics_fast.leg_ik(lx, ly, lz)
    sp, cp, sg, cg = math.sin(phi), math.cos(phi), math.sin(gamma), math.cos(gamma)
    phid = (cp * vy + sp * vz) / (r * cg)
    gammad = (-cg * vx - sp * sg * vy + cp * sg * vz) / r
    rd = -sg * vx + sp * cg * vy - cp * cg * vz
    kp, kd = prm[P_JOINT_KP], prm[P_JOINT_KD]
    u_leg[leg] = kp * (phi - x[I_PHI + leg]) + kd * (phid - x[I_QD + I_PHI + leg])
    u_leg[4 + leg] = kp * (gamma - x[I_GAMMA + leg]) + kd * (gammad - x[I_QD + I_GAMMA + leg])
    u_leg[8 + leg] = kp * (r - x[I_LENGTH + leg]) + kd * (rd - x[I_QD + I_LENGTH + leg])


@njit(cache=True)
def _rotvec_into(t0, t1, t2, out):
    """Rodrigues formula into ``out`` (3, 3) (same as :func:`rotvec_to_matrix`, no allocation)."""
    angle = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if angle < 1e-12:
        a, b = 1.0, 0.0
    else:
        a = math.sin(angle) / angle
        b = (1.0 - math.cos(angle)) / (angle * angle)
    # I + a K + b K^2, K = [t]x, K^2 = t t^T - |t|^2 I
    out[0, 0] = 1.0 + b * (t0 * t0 - angle * angle)
    out[1, 1] = 1.0 + b * (t1 * t1 - angle * angle)
    out[2, 2] = 1.0 + b * (t2 * t2 - angle * angle)
    out[0, 1] = -a * t2 + b * t0 * t1
    out[1, 0] = a * t2 + b * t0 * t1
    out[0, 2] = a * t1 + b * t0 * t2
    out[2, 0] = -a * t1 + b * t0 * t2
    out[1, 2] = -a * t0 + b * t1 * t2
    out[2, 1] = a * t0 + b * t1 * t2


@njit(cache=True)
def _attitude_reference_step(cs, prm, t, dt):
    """One explicit-Euler step of the attitude reference in ``cs`` (ref. :func:`plant.gait.attitude_reference_step`):
    towards level and zero yaw, or, on a run whose path steers with ``attitude_heading``, the yaw towards the
    heading reference ``psi_r0 + omega_r (t - t_0)`` with the feed-forward ``omega_r``."""
    kp, kd = prm[P_ATT_KP], prm[P_ATT_KD]
    if prm[P_STEERING] > 0.0 and prm[P_ATT_HEAD] > 0.0:
        omega_r = cs[C_YAW_RATE]
        for k in range(2):
            cs[C_THD + k] += dt * (-kp * cs[C_TH + k] - kd * cs[C_THD + k])
        error_z = wrap_angle(cs[C_TH + 2] - (cs[C_HEADING] + omega_r * (t - cs[C_T0])))
        cs[C_THD + 2] += dt * (-kp * error_z - kd * (cs[C_THD + 2] - omega_r))
        for k in range(3):
            cs[C_TH + k] += dt * cs[C_THD + k]
        return
    for k in range(3):
        cs[C_THD + k] += dt * (-kp * cs[C_TH + k] - kd * cs[C_THD + k])
        cs[C_TH + k] += dt * cs[C_THD + k]


@njit(cache=True)
def controller(x, cs, a, t, dt, body, prm, u_leg):
    """Update ``cs`` by ``dt`` and write the joint accelerations ``u_leg`` (12,) (ref.
    :func:`plant.gait.controller_step`).

    Allocation-free except one (3, 3) scratch matrix.
    """
    R = x[I_ROT:I_ROT + 9].reshape(3, 3)
    w0, w1, w2 = x[I_OMEGA], x[I_OMEGA + 1], x[I_OMEGA + 2]
    as0 = a[0]
    as1 = a[1]
    as2 = a[2] - prm[P_HEIGHT_DAMP] * x[I_VEL + 2]
    Rd = np.empty((3, 3))
    if prm[P_ATT_ON] > 0.0:
        _attitude_reference_step(cs, prm, t, dt)
        _rotvec_into(cs[C_TH], cs[C_TH + 1], cs[C_TH + 2], Rd)
        # body-frame rate of the reference: Rd^T thd
        t0, t1, t2 = cs[C_THD], cs[C_THD + 1], cs[C_THD + 2]
        wd0 = Rd[0, 0] * t0 + Rd[1, 0] * t1 + Rd[2, 0] * t2
        wd1 = Rd[0, 1] * t0 + Rd[1, 1] * t1 + Rd[2, 1] * t2
        wd2 = Rd[0, 2] * t0 + Rd[1, 2] * t1 + Rd[2, 2] * t2
    else:
        for i in range(3):
            for j in range(3):
                Rd[i, j] = R[i, j]
        wd0, wd1, wd2 = w0, w1, w2
    T0, T1 = cs[C_T0], cs[C_T1]
    dur = T1 - T0
    for leg in range(4):
        b = 3 * leg
        if cs[C_STANCE + leg] > 0.0:
            cs[C_DD + b] -= dt * as0
            cs[C_DD + b + 1] -= dt * as1
            cs[C_DD + b + 2] -= dt * as2
            for k in range(3):
                cs[C_D + b + k] += dt * cs[C_DD + b + k]
            d0, d1, d2 = cs[C_D + b], cs[C_D + b + 1], cs[C_D + b + 2]
            e0, e1, e2 = cs[C_DD + b], cs[C_DD + b + 1], cs[C_DD + b + 2]
            M = Rd
            o0, o1, o2 = wd0, wd1, wd2
        else:
            s = (t - T0) / dur
            target = touchdown_target(x, cs, body, prm, leg, t, T1)
            for k in range(3):
                cs[C_SWT + b + k] = target[k]
            pos, der = swing_curve(cs[C_SW0 + b:C_SW0 + b + 3], target, prm[P_SWING_APEX], s)
            rate = 0.0 if s >= 1.0 else 1.0 / dur
            d0, d1, d2 = pos[0] - x[I_POS], pos[1] - x[I_POS + 1], pos[2] - x[I_POS + 2]
            e0, e1, e2 = der[0] * rate - x[I_VEL], der[1] * rate - x[I_VEL + 1], der[2] * rate - x[I_VEL + 2]
            M = R
            o0, o1, o2 = w0, w1, w2
        # body-frame target M^T d and its rate M^T e - o x (M^T d)
        b0 = M[0, 0] * d0 + M[1, 0] * d1 + M[2, 0] * d2
        b1 = M[0, 1] * d0 + M[1, 1] * d1 + M[2, 1] * d2
        b2 = M[0, 2] * d0 + M[1, 2] * d1 + M[2, 2] * d2
        v0 = M[0, 0] * e0 + M[1, 0] * e1 + M[2, 0] * e2 - (o1 * b2 - o2 * b1)
        v1 = M[0, 1] * e0 + M[1, 1] * e1 + M[2, 1] * e2 - (o2 * b0 - o0 * b2)
        v2 = M[0, 2] * e0 + M[1, 2] * e1 + M[2, 2] * e2 - (o0 * b1 - o1 * b0)
        _leg_pd(x, body, prm, leg, b0, b1, b2, v0, v1, v2, u_leg)


@njit(cache=True)
def advance(x, cs, a, t, dt, n_sub, body, ground, prm, work, u_leg):
    """``n_sub`` physics steps (controller + RK4) with ``a`` held, ``x`` and ``cs`` in place.

    ``work`` (WORK_ROWS, STATE_SIZE) and ``u_leg`` (12,) are scratch. Returns the number of steps taken
    (fewer than ``n_sub`` if the state became non-finite). The plant without actuator limits; with them
    :func:`advance_limited` (a kernel of its own, so that a run without limits never compiles their step).
    """
    level = params_fast.uniform_level(ground)
    for k in range(n_sub):
        controller(x, cs, a, t + k * dt, dt, body, prm, u_leg)
        if level:  # the level-only kernel, else the surface-frame one (plant.integrate_fast.rk4_step_into)
            integrate_fast.rk4_step_level_into(x, u_leg, dt, body, ground, work, x)
        else:
            integrate_fast.rk4_step_surface_into(x, u_leg, dt, body, ground, work, x)
        if not (math.isfinite(x[I_POS + 2]) and math.isfinite(x[I_VEL]) and math.isfinite(x[I_ROT])):
            return k + 1
    return n_sub


@njit(cache=True)
def advance_limited(x, cs, a, t, dt, n_sub, body, ground, prm, work, u_leg):
    """:func:`advance` with the actuator limits packed in ``body`` (``B_ACT_ON``): each step is
    :func:`plant.actuators_fast.rk4_step_limited_into`, whose limit bits it ORs into ``body[B_LIMITS:B_LIMITS + 4]``
    (the caller clears them). Returns the number of steps taken."""
    for k in range(n_sub):
        controller(x, cs, a, t + k * dt, dt, body, prm, u_leg)
        actuators_fast.rk4_step_limited_into(x, u_leg, dt, body, ground, work, x)
        if not (math.isfinite(x[I_POS + 2]) and math.isfinite(x[I_VEL]) and math.isfinite(x[I_ROT])):
            return k + 1
    return n_sub


SENSOR_NOISE = Layout([("position_m", 3), ("velocity_mps", 3), ("attitude_rad", 3), ("angular_velocity_radps", 3)])
"""One control step's sensor noise (:func:`sense_into`): offsets of the body position and velocity (world), a world
rotation vector applied to the attitude, an offset of the angular velocity (body frame)."""
N_POS, N_VEL = SENSOR_NOISE.offset("position_m"), SENSOR_NOISE.offset("velocity_mps")
N_ATT, N_OMEGA = SENSOR_NOISE.offset("attitude_rad"), SENSOR_NOISE.offset("angular_velocity_radps")


@njit(cache=True)
def sense_into(x, noise, out):
    """``out`` = ``x`` as a noisy sensor reads it (``noise``: :data:`SENSOR_NOISE`): the body position, velocity
    and angular velocity offset by their noise, the attitude rotated by the noise's world rotation vector
    (``R_sensed = Rot(noise_att) R_B``); legs and contact state exact."""
    for j in range(x.shape[0]):
        out[j] = x[j]
    for k in range(3):
        out[I_POS + k] += noise[N_POS + k]
        out[I_VEL + k] += noise[N_VEL + k]
        out[I_OMEGA + k] += noise[N_OMEGA + k]
    rn = np.empty((3, 3))
    _rotvec_into(noise[N_ATT], noise[N_ATT + 1], noise[N_ATT + 2], rn)
    for i in range(3):
        for j in range(3):
            out[I_ROT + 3 * i + j] = (rn[i, 0] * x[I_ROT + j] + rn[i, 1] * x[I_ROT + 3 + j]
                                      + rn[i, 2] * x[I_ROT + 6 + j])


@njit(cache=True)
def reset_attitude_reference(x, cs):
    """Restart the attitude reference at the attitude and world angular velocity of ``x`` (what
    :func:`switch_phase` does with the state it is given; the harness calls it with the sensed state)."""
    R = x[I_ROT:I_ROT + 9].reshape(3, 3)
    th = matrix_to_rotvec(R)
    w_world = R @ x[I_OMEGA:I_OMEGA + 3]
    for k in range(3):
        cs[C_TH + k] = th[k]
        cs[C_THD + k] = w_world[k]


@njit(cache=True)
def switch_phase(x, cs, stance_mask, t0, t1, body, prm):
    """Start a phase from ``t0`` to ``t1``: legs with ``stance_mask[i] > 0`` stand, the others swing.

    Stance legs restart their reference at the actual foot position relative to the CoM, with the
    relative velocity ``-v_B`` (world: the foot is at rest; ``P_TD_VEL_FIX = 0``: zero, the authors' code). Swing
    legs start their curve at the actual foot position. The attitude reference restarts at the
    actual attitude and world angular velocity.
    """
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    kinematics_fast.foot_positions(x, body, pos)
    kinematics_fast.foot_velocities(x, body, vel)
    fix = prm[P_TD_VEL_FIX]
    for leg in range(4):
        b = 3 * leg
        if stance_mask[leg] > 0.0:
            for k in range(3):
                cs[C_D + b + k] = pos[leg, k] - x[I_POS + k]
                cs[C_DD + b + k] = -fix * x[I_VEL + k]
            cs[C_STANCE + leg] = 1.0
        else:
            for k in range(3):
                cs[C_SW0 + b + k] = pos[leg, k]
                cs[C_SWT + b + k] = pos[leg, k]
            cs[C_STANCE + leg] = 0.0
    reset_attitude_reference(x, cs)
    cs[C_T0] = t0
    cs[C_T1] = t1


@njit(cache=True)
def euler_zyx(x):
    """(roll, pitch, yaw) of ``R_B`` (ZYX convention) [rad]."""
    roll = math.atan2(x[I_ROT + 7], x[I_ROT + 8])  # R[2, 1], R[2, 2]
    pitch = -math.asin(max(-1.0, min(1.0, x[I_ROT + 6])))  # R[2, 0]
    yaw = math.atan2(x[I_ROT + 3], x[I_ROT])  # R[1, 0], R[0, 0]
    return roll, pitch, yaw


# ---------------------------------------------------------------- target reference
MAX_SPEED_BREAKPOINTS = 33
"""Breakpoints a packed speed profile holds: the initial speed and up to 16 changes (two breakpoints each)."""
SPEED_PROFILE = Layout([("n_breakpoints", 1), ("breakpoints", 2 * MAX_SPEED_BREAKPOINTS)])
"""A packed speed profile ``[n, t_0 [s], v_0 [m/s], ..., t_{n-1}, v_{n-1}]`` (the breakpoints row-major)."""
SP_COUNT, SP_BREAKPOINTS = SPEED_PROFILE.offset("n_breakpoints"), SPEED_PROFILE.offset("breakpoints")
SPEED_PROFILE_SIZE = SPEED_PROFILE.size


def pack_speed_profile(breakpoints: np.ndarray) -> np.ndarray:
    """Pack breakpoints (n, 2) (:func:`plant.gait.speed_breakpoints`) into ``(SPEED_PROFILE_SIZE,)``."""
    n = len(breakpoints)
    if not 1 <= n <= MAX_SPEED_BREAKPOINTS:
        raise InputError("speed profile", f"<{n} breakpoints>", f"1 to {MAX_SPEED_BREAKPOINTS} breakpoints")
    table = np.zeros((MAX_SPEED_BREAKPOINTS, 2))
    table[:n] = breakpoints
    return SPEED_PROFILE.pack({"n_breakpoints": n, "breakpoints": table})


@njit(cache=True)
def distance_along(profile, t):
    """``(distance, speed, acceleration)`` of a packed speed profile at ``t`` (ref.
    :func:`plant.gait.distance_along`)."""
    n = int(profile[SP_COUNT])
    t0, v0 = profile[SP_BREAKPOINTS], profile[SP_BREAKPOINTS + 1]
    if n == 1:
        return v0 * max(0.0, t - t0), v0, 0.0
    dist = 0.0
    for k in range(n - 1):
        a, b = SP_BREAKPOINTS + 2 * k, SP_BREAKPOINTS + 2 * k + 2
        ta, va = profile[a], profile[a + 1]
        tb, vb = profile[b], profile[b + 1]
        if t <= ta:
            return dist, va, 0.0
        if tb > ta:
            tau = min(t, tb) - ta
            slope = (vb - va) / (tb - ta)
            dist += va * tau + 0.5 * slope * tau * tau
            if t < tb:
                return dist, va + slope * tau, slope
    last = SP_BREAKPOINTS + 2 * (n - 1)
    t_last, v_last = profile[last], profile[last + 1]
    return dist + v_last * max(0.0, t - t_last), v_last, 0.0


@njit(cache=True)
def target_reference(t, walking, p0, z_ref, profile, sin_slope, cos_slope, xr, rate):
    """The target reference ``x_r`` and its rate into ``xr``, ``rate`` (6,) (ref. :func:`plant.gait.target_reference`).

    ``sin_slope == 0.0``: level ground, ``[p0_x + d(t), p0_y, z_ref, v, 0, 0]``.
    """
    xr[0] = p0[0]
    xr[1] = p0[1]
    xr[2] = z_ref
    for k in range(3, 6):
        xr[k] = 0.0
    for k in range(6):
        rate[k] = 0.0
    if not walking:
        return
    dist, speed, accel = distance_along(profile, t)
    if sin_slope == 0.0:
        xr[0] = p0[0] + dist
        xr[3] = speed
        rate[0] = speed
        rate[3] = accel
        return
    xr[0] = p0[0] + dist * cos_slope
    xr[2] = z_ref + xr[0] * (sin_slope / cos_slope)
    xr[3] = speed * cos_slope
    xr[5] = speed * sin_slope
    rate[0] = speed * cos_slope
    rate[2] = speed * sin_slope
    rate[3] = accel * cos_slope
    rate[5] = accel * sin_slope
