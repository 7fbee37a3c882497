"""Compiled (numba) twin of :mod:`plant.gait`: the supervisory trot controller and the closed loop.

:mod:`plant.gait` is the readable NumPy reference; ``tests/test_gait.py`` holds the two equal.
The plant itself is :mod:`plant.fast` (the plant engineer's kernels: ``rk4_step_into``,
``ground_forces``, ...), called from here so the whole physics step stays compiled.

Everything works on plain float64 arrays:

* ``x`` (42,): the HROM state (layout in :mod:`plant.state`);
* ``body`` (16,), ``ground`` (7,): :func:`plant.fast.pack_params`;
* ``prm`` (N_PRM,): the gait parameters, :meth:`plant.gait.GaitParams.pack` (indices ``P_*``);
* ``cs`` (N_CS,): the controller's memory (indices ``C_*``), :func:`plant.gait.new_controller_memory`.

One physics step (:func:`physics_step`): controller -> joint accelerations ``u_L`` (held over the
step) -> RK4 of the plant. :func:`advance` does ``n_sub`` of them with one commanded body
acceleration ``a`` (one control period). :func:`switch_phase` starts a new stance phase.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import fast as pf

# ---------------------------------------------------------------- packed gait parameters
P_JOINT_KP = 0
P_JOINT_KD = 1
P_STEP_TIME = 2
P_SWING_APEX = 3
P_SWING_OFFSET_X = 4
P_TD_DEPTH = 5
P_CAPTURE_GAIN = 6
P_NEUTRAL_POINT = 7  # 1.0: add v T / 2 (Raibert neutral point), 0.0: no
P_PLACE_VEL_FB = 8  # 1.0: placement uses the measured velocity, 0.0: the reference velocity
P_ATT_ON = 9
P_ATT_KP = 10
P_ATT_KD = 11
P_HEIGHT_DAMP = 12
P_TD_VEL_FIX = 13  # 1.0: stance reference starts at v_F - v_B; 0.0: at zero (authors' code)
N_PRM = 14

# ---------------------------------------------------------------- controller memory indices
C_D = 0  # 12: desired foot position relative to the CoM, world frame, per leg [m]
C_DD = 12  # 12: its rate [m/s]
C_SW0 = 24  # 12: swing start (lift-off) point, world [m]
C_TH = 36  # 3: attitude reference rotation vector (world) [rad]
C_THD = 39  # 3: its rate [rad/s]
C_STANCE = 42  # 4: 1.0 if the leg is in stance
C_T0 = 46  # start time of the current phase [s]
C_T1 = 47  # end time of the current phase [s]
C_VREF = 48  # 3: reference velocity (for placement) [m/s]
C_SWT = 51  # 12: current swing touchdown target, world [m] (for the schedule)
N_CS = 63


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
    """Swing curve at phase ``s`` (clipped to [0, 1]): position (3,) and d/ds (3,) (ref. :func:`plant.gait.swing_curve`)."""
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
def touchdown_target(x, cs, body, prm, leg, t, t_end):
    """Planned touchdown point (3,) of ``leg`` for a phase ending at ``t_end``, world [m] (ref. ``plant.gait``)."""
    hx = body[pf.B_HIPS + 3 * leg]
    hy = body[pf.B_HIPS + 3 * leg + 1]
    yaw = math.atan2(x[27], x[24])  # R[1, 0], R[0, 0]
    cy, sy = math.cos(yaw), math.sin(yaw)
    remaining = max(0.0, t_end - t)
    fb = prm[P_PLACE_VEL_FB]
    T = prm[P_STEP_TIME]
    target = np.empty(3)
    for k in range(2):
        v = x[36 + k]
        vr = cs[C_VREF + k]
        vp = fb * v + (1.0 - fb) * vr
        target[k] = x[33 + k] + vp * remaining + prm[P_NEUTRAL_POINT] * 0.5 * T * vp + prm[P_CAPTURE_GAIN] * (v - vr)
    target[0] += cy * (hx + prm[P_SWING_OFFSET_X]) - sy * hy
    target[1] += sy * (hx + prm[P_SWING_OFFSET_X]) + cy * hy
    target[2] = -prm[P_TD_DEPTH]
    return target


@njit(cache=True)
def leg_tracking(x, body, prm, leg, rel_b, rel_b_dot, u_leg):
    """Stiff joint PD towards the IK of a body-frame foot target; writes ``leg``'s entries of ``u_leg``."""
    l_f = np.empty(3)
    for k in range(3):
        l_f[k] = rel_b[k] - body[pf.B_HIPS + 3 * leg + k]
    q = np.empty(6)
    pf.leg_ik_rates(l_f, rel_b_dot, q)
    kp, kd = prm[P_JOINT_KP], prm[P_JOINT_KD]
    for j in range(3):
        u_leg[4 * j + leg] = kp * (q[j] - x[4 * j + leg]) + kd * (q[3 + j] - x[12 + 4 * j + leg])


@njit(cache=True)
def controller(x, cs, a, t, dt, body, prm, u_leg):
    """Update ``cs`` by ``dt`` and write the joint accelerations ``u_leg`` (12,) (ref. :func:`plant.gait.controller_step`)."""
    R = x[24:33].reshape(3, 3)
    w = x[39:42]
    v = x[36:39]
    a_s = np.empty(3)
    a_s[0] = a[0]
    a_s[1] = a[1]
    a_s[2] = a[2] - prm[P_HEIGHT_DAMP] * v[2]
    if prm[P_ATT_ON] > 0.0:
        for k in range(3):
            acc = -prm[P_ATT_KP] * cs[C_TH + k] - prm[P_ATT_KD] * cs[C_THD + k]
            cs[C_THD + k] += dt * acc
            cs[C_TH + k] += dt * cs[C_THD + k]
        Rd = rotvec_to_matrix(cs[C_TH : C_TH + 3])
        wd_b = Rd.T @ cs[C_THD : C_THD + 3]
    else:
        Rd = R.copy()
        wd_b = w.copy()
    for leg in range(4):
        b = 3 * leg
        if cs[C_STANCE + leg] > 0.0:
            for k in range(3):
                cs[C_DD + b + k] -= dt * a_s[k]
                cs[C_D + b + k] += dt * cs[C_DD + b + k]
            d = cs[C_D + b : C_D + b + 3]
            dd = cs[C_DD + b : C_DD + b + 3]
            rel_b = Rd.T @ d
            rel_bd = Rd.T @ dd - np.cross(wd_b, rel_b)
        else:
            t0, t1 = cs[C_T0], cs[C_T1]
            sph = (t - t0) / (t1 - t0)
            target = touchdown_target(x, cs, body, prm, leg, t, t1)
            for k in range(3):
                cs[C_SWT + b + k] = target[k]
            pos, der = swing_curve(cs[C_SW0 + b : C_SW0 + b + 3], target, prm[P_SWING_APEX], sph)
            if sph >= 1.0:
                der[:] = 0.0
            d = pos - x[33:36]
            rel_b = R.T @ d
            rel_bd = R.T @ (der / (t1 - t0) - v) - np.cross(w, rel_b)
        leg_tracking(x, body, prm, leg, rel_b, rel_bd, u_leg)


@njit(cache=True)
def advance(x, cs, a, t, dt, n_sub, body, ground, prm, work, u_leg):
    """``n_sub`` physics steps (controller + RK4) with ``a`` held, ``x`` and ``cs`` in place.

    ``work`` (5, 42) and ``u_leg`` (12,) are scratch. Returns the number of steps taken
    (fewer than ``n_sub`` if the state became non-finite).
    """
    for k in range(n_sub):
        controller(x, cs, a, t + k * dt, dt, body, prm, u_leg)
        pf.rk4_step_into(x, u_leg, dt, body, ground, work, x)
        if not (math.isfinite(x[35]) and math.isfinite(x[36]) and math.isfinite(x[24])):
            return k + 1
    return n_sub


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
    pf.foot_positions(x, body, pos)
    pf.foot_velocities(x, body, vel)
    fix = prm[P_TD_VEL_FIX]
    for leg in range(4):
        b = 3 * leg
        if stance_mask[leg] > 0.0:
            for k in range(3):
                cs[C_D + b + k] = pos[leg, k] - x[33 + k]
                cs[C_DD + b + k] = -fix * x[36 + k]
            cs[C_STANCE + leg] = 1.0
        else:
            for k in range(3):
                cs[C_SW0 + b + k] = pos[leg, k]
                cs[C_SWT + b + k] = pos[leg, k]
            cs[C_STANCE + leg] = 0.0
    R = x[24:33].reshape(3, 3)
    th = matrix_to_rotvec(R)
    w_world = R @ x[39:42]
    for k in range(3):
        cs[C_TH + k] = th[k]
        cs[C_THD + k] = w_world[k]
    cs[C_T0] = t0
    cs[C_T1] = t1


@njit(cache=True)
def euler_zyx(x):
    """(roll, pitch, yaw) of ``R_B`` (ZYX convention) [rad]."""
    roll = math.atan2(x[31], x[32])  # R[2, 1], R[2, 2]
    pitch = -math.asin(max(-1.0, min(1.0, x[30])))  # R[2, 0]
    yaw = math.atan2(x[27], x[24])  # R[1, 0], R[0, 0]
    return roll, pitch, yaw
