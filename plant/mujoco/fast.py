"""Compiled (numba) twins of :mod:`plant.mujoco.convert` and the MuJoCo physics step of the closed loop.

The physics step calls MuJoCo's C function ``mj_step`` from compiled code (:func:`mj_step`, through
its address in ``libmujoco``), so a control period of many physics steps is one compiled call, as on
the HROM (:func:`plant.gait_fast.advance`). Arrays are MuJoCo's own buffers (``mjData.qpos``,
``qvel``, ``ctrl``, ``sensordata``, which are NumPy views of its memory), so nothing is copied.

``mj`` (3,) int64: ``[address of mj_step, address of the mjModel, address of the mjData]``
(:meth:`plant.mujoco.plant.MujocoPlant.handles`). Kernels do not validate input.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .. import actuators_fast as act
from .. import gait_fast as gf
from ..layout import Layout
from ..params_fast import B_FORCE_MAX, B_LIMITS, B_Q_MAX, B_Q_MIN
from ..state import I_ANCHOR, I_OMEGA, I_POS, I_QD, I_ROT, I_SLID, I_VEL
from . import model as M
from .convert import Q_LEGS0, Q_POS, Q_QUAT, V_LEGS0, V_OMEGA, V_VEL

CONTACT_ROW = Layout([("force_N", 3), ("slip_mps", 3), ("point_m", 3), ("depth_m", 1), ("found", 1)])
"""The columns of one foot's row of the contact summary (4, N_CONTACT) that :func:`contact_into` writes: the force
of the floor on the foot (world) [N], the contact point's slip velocity (world) [m/s], the contact point (world)
[m], the penetration [m] and whether a contact was found (1.0 / 0.0)."""
C_FORCE, C_SLIP, C_POINT = CONTACT_ROW.offset("force_N"), CONTACT_ROW.offset("slip_mps"), CONTACT_ROW.offset("point_m")
C_DEPTH, C_FOUND = CONTACT_ROW.offset("depth_m"), CONTACT_ROW.offset("found")
N_CONTACT = CONTACT_ROW.size
"""Columns per foot of the contact summary."""

MJ_HANDLES = Layout([("mj_step", 1), ("model", 1), ("data", 1)], dtype=np.int64)
"""The ``mj`` array the kernels take: the addresses of the C function ``mj_step``, of the ``mjModel`` and of the
``mjData``."""
MJ_STEP, MJ_MODEL, MJ_DATA = MJ_HANDLES.offset("mj_step"), MJ_HANDLES.offset("model"), MJ_HANDLES.offset("data")


@intrinsic
def _call_step(typingctx, fn, model, data):
    """Call the C function at address ``fn`` as ``void fn(const mjModel*, mjData*)``."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        callee = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(callee, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def mj_step(mj):
    """One ``mj_step(model, data)``; ``mj`` = [address of mj_step, model, data] (:data:`MJ_HANDLES`)."""
    _call_step(mj[MJ_STEP], mj[MJ_MODEL], mj[MJ_DATA])


@njit(cache=True)
def hrom_state_into(qpos, qvel, x):
    """Rigid part (first 42 entries) of the HROM state ``x`` from ``qpos``, ``qvel`` (ref. ``convert.hrom_state``).

    The contact part of ``x`` (anchors, odometers) is left as it is.
    """
    for leg in range(4):
        for j in range(3):
            x[4 * j + leg] = qpos[Q_LEGS0 + 3 * leg + j]
            x[I_QD + 4 * j + leg] = qvel[V_LEGS0 + 3 * leg + j]
    w, a, b, c = qpos[Q_QUAT], qpos[Q_QUAT + 1], qpos[Q_QUAT + 2], qpos[Q_QUAT + 3]
    norm = math.sqrt(w * w + a * a + b * b + c * c)
    w, a, b, c = w / norm, a / norm, b / norm, c / norm
    x[I_ROT] = 1.0 - 2.0 * (b * b + c * c)
    x[I_ROT + 1] = 2.0 * (a * b - w * c)
    x[I_ROT + 2] = 2.0 * (a * c + w * b)
    x[I_ROT + 3] = 2.0 * (a * b + w * c)
    x[I_ROT + 4] = 1.0 - 2.0 * (a * a + c * c)
    x[I_ROT + 5] = 2.0 * (b * c - w * a)
    x[I_ROT + 6] = 2.0 * (a * c - w * b)
    x[I_ROT + 7] = 2.0 * (b * c + w * a)
    x[I_ROT + 8] = 1.0 - 2.0 * (a * a + b * b)
    for k in range(3):
        x[I_POS + k] = qpos[Q_POS + k]
        x[I_VEL + k] = qvel[V_VEL + k]
        x[I_OMEGA + k] = qvel[V_OMEGA + k]


@njit(cache=True)
def servo_setpoints_into(x, u_leg, kp, kd, ctrl):
    """Servo set-points ``c = q + (kd qd + u) / kp`` into ``ctrl`` (12,) (ref. ``convert.servo_setpoints``)."""
    for leg in range(4):
        for j in range(3):
            k = 4 * j + leg
            ctrl[3 * leg + j] = x[k] + (kd * x[I_QD + k] + u_leg[k]) / kp


@njit(cache=True)
def contact_into(sens, out):
    """Each foot's contact, world frame, into ``out`` (4, N_CONTACT) (ref. ``convert.contact_data``)."""
    for i in range(4):
        b = M.SENSOR_SIZE * i
        for k in range(N_CONTACT):
            out[i, k] = 0.0
        if not sens[b + M.S_FOUND] > 0.0:
            continue
        n0, n1, n2 = sens[b + M.S_NORMAL], sens[b + M.S_NORMAL + 1], sens[b + M.S_NORMAL + 2]
        t0, t1, t2 = sens[b + M.S_TANGENT], sens[b + M.S_TANGENT + 1], sens[b + M.S_TANGENT + 2]
        s0, s1, s2 = n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0
        fn, ft, fs = sens[b + M.S_FORCE], sens[b + M.S_FORCE + 1], sens[b + M.S_FORCE + 2]
        vn, vt, vs = sens[b + M.S_LINVEL], sens[b + M.S_LINVEL + 1], sens[b + M.S_LINVEL + 2]
        out[i, C_FORCE] = fn * n0 + ft * t0 + fs * s0
        out[i, C_FORCE + 1] = fn * n1 + ft * t1 + fs * s1
        out[i, C_FORCE + 2] = fn * n2 + ft * t2 + fs * s2
        out[i, C_SLIP] = vn * n0 + vt * t0 + vs * s0
        out[i, C_SLIP + 1] = vn * n1 + vt * t1 + vs * s1
        out[i, C_SLIP + 2] = vn * n2 + vt * t2 + vs * s2
        for k in range(3):
            out[i, C_POINT + k] = sens[b + M.S_POS + k]
        depth = -sens[b + M.S_DIST]
        out[i, C_DEPTH] = depth if depth > 0.0 else 0.0
        out[i, C_FOUND] = 1.0


@njit(cache=True)
def update_contact_state(x, contact, dt):
    """The contact part of ``x`` after a step whose contacts are ``contact`` (4, N_CONTACT).

    Odometer of each foot: plus the contact point's tangential speed x ``dt`` while the floor
    pushes on the foot (normal force > 0). Anchor: the contact point's (x, y) while in contact
    (informational; the MuJoCo plant has no anchors).
    """
    for i in range(4):
        if contact[i, C_FOUND] > 0.0:
            x[I_ANCHOR + 2 * i] = contact[i, C_POINT]
            x[I_ANCHOR + 2 * i + 1] = contact[i, C_POINT + 1]
            if contact[i, C_FORCE + 2] > 0.0:
                v0, v1 = contact[i, C_SLIP], contact[i, C_SLIP + 1]
                x[I_SLID + i] += math.sqrt(v0 * v0 + v1 * v1) * dt


@njit(cache=True)
def physics_step(mj, qpos, qvel, ctrl, sens, x, u_leg, kp, kd, dt, contact):
    """One MuJoCo step with the joint servos driven by the joint accelerations ``u_leg`` (12,).

    Servo set-points from ``u_leg`` at the state ``x`` (HROM layout, mapped from ``qpos``,
    ``qvel``), ``mj_step``, the step's contacts into ``contact`` (4, N_CONTACT) (evaluated by
    MuJoCo at the state the step started from), the contact part of ``x`` updated, and the rigid
    part of ``x`` mapped from the new ``qpos``, ``qvel``.
    """
    servo_setpoints_into(x, u_leg, kp, kd, ctrl)
    mj_step(mj)
    contact_into(sens, contact)
    update_contact_state(x, contact, dt)
    hrom_state_into(qpos, qvel, x)


@njit(cache=True)
def advance(mj, qpos, qvel, ctrl, sens, x, cs, a, t, dt, n_sub, body, prm, u_leg, contact, first_contact):
    """``n_sub`` physics steps (controller, servos, ``mj_step``) with ``a`` held (ref. :func:`plant.gait_fast.advance`).

    ``x`` (HROM layout) follows MuJoCo's state; ``contact`` (4, N_CONTACT) is scratch,
    ``first_contact`` (4, N_CONTACT) receives the contacts of the first step (those at the state
    the period started from, as the HROM's logged forces are). Returns the number of steps taken
    (fewer than ``n_sub`` if the state became non-finite).
    """
    kp, kd = prm[gf.P_JOINT_KP], prm[gf.P_JOINT_KD]
    for k in range(n_sub):
        gf.controller(x, cs, a, t + k * dt, dt, body, prm, u_leg)
        physics_step(mj, qpos, qvel, ctrl, sens, x, u_leg, kp, kd, dt, contact)
        if k == 0:
            for i in range(4):
                for j in range(N_CONTACT):
                    first_contact[i, j] = contact[i, j]
        if not (math.isfinite(x[I_POS + 2]) and math.isfinite(x[I_VEL]) and math.isfinite(x[I_ROT])):
            return k + 1
    return n_sub


def handles_array(step_address: int, model_address: int, data_address: int) -> np.ndarray:
    """The ``mj`` array the kernels take (:data:`MJ_HANDLES`)."""
    return MJ_HANDLES.pack({"mj_step": step_address, "model": model_address, "data": data_address})


@njit(cache=True)
def mark_stops(x, body):
    """Marks :data:`plant.actuators_fast.LIMIT_STOP` for every leg with a joint of ``x`` outside its range in
    ``body`` (MuJoCo's soft limit constraint acts on it; ref. the stop test of
    :func:`plant.actuators_fast.apply_stops_into`, which MuJoCo's ``range`` replaces: nothing is moved here)."""
    for j in range(12):
        kind = j // 4
        q = x[j]
        if q < body[B_Q_MIN + kind] or q > body[B_Q_MAX + kind]:
            body[B_LIMITS + j % 4] = float(int(body[B_LIMITS + j % 4]) | act.LIMIT_STOP)


@njit(cache=True)
def clip_loaded_into(x, u_leg, body, dt, loads, servo, u_motion, u):
    """``u`` (12,): ``u_leg`` with the HROM's acceleration and rate limits applied to the motion the servo asks of
    each joint beyond holding its load (docs/mujoco.md section 8).

    On MuJoCo the servo force is ``S u`` (``servo`` (3,): ``S`` per joint kind), and it also carries the joint's
    load ``L`` (``loads`` (12,), HROM order: the generalised constraint + passive - bias force on the joint, of the
    last step): the joint accelerates at about ``(S u + L) / S``. So the limits of ``u_L`` (the HROM's massless-leg
    joint acceleration) act on ``m = u_leg + L / S``, by the HROM's own kernel
    (:func:`plant.actuators_fast.clip_input_into`, which marks the rate and acceleration bits in ``body``), and
    ``u = u_leg + (clip(m) - m)``: exactly ``u_leg`` where nothing is clipped. ``u_motion`` (12,) is scratch."""
    for k in range(12):
        u[k] = u_leg[k] + loads[k] / servo[k // 4]
    act.clip_input_into(x, u, body, dt, u_motion)
    for k in range(12):
        u[k] = u_leg[k] + (u_motion[k] - u[k])


@njit(cache=True)
def joint_loads_into(qfrc_constraint, qfrc_passive, qfrc_bias, loads):
    """The load on each leg joint (12,), HROM order, from MuJoCo's generalised forces: constraint + passive - bias
    (ref. :meth:`plant.mujoco.plant.MujocoPlant.joint_loads`)."""
    for leg in range(4):
        for j in range(3):
            d = V_LEGS0 + 3 * leg + j
            loads[4 * j + leg] = qfrc_constraint[d] + qfrc_passive[d] - qfrc_bias[d]


@njit(cache=True)
def physics_step_limited(mj, qpos, qvel, ctrl, sens, x, u_leg, kp, kd, dt, contact, body, servo, frc_constraint,
                         frc_passive, frc_bias, scratch):
    """:func:`physics_step` with the actuator limits of ``body`` (docs/mujoco.md section 8); the limit bits OR-ed
    into ``body[B_LIMITS:B_LIMITS + 4]`` as on the HROM.

    ``u_leg`` (not changed) is clipped to the acceleration and rate limits by :func:`clip_loaded_into` (the HROM's
    kernel on the motion beyond the joint's load; ``frc_*`` (18,): MuJoCo's ``qfrc_constraint``, ``qfrc_passive``,
    ``qfrc_bias`` of the last step, ``servo`` (3,): the servo inertias ``S``); the servos get the clipped ``u``. A
    leg-length servo whose force ``S u`` is beyond ``leg_force_max_N`` is held at the limit by MuJoCo (its
    ``forcerange``) and marked :data:`plant.actuators_fast.LIMIT_YIELD`; a joint past its range after the step is
    marked :data:`plant.actuators_fast.LIMIT_STOP` (MuJoCo's ``range`` holds it, softly). ``scratch`` (3, 12).
    """
    loads, u_motion, u = scratch[0], scratch[1], scratch[2]
    joint_loads_into(frc_constraint, frc_passive, frc_bias, loads)
    clip_loaded_into(x, u_leg, body, dt, loads, servo, u_motion, u)
    f_max = body[B_FORCE_MAX]
    for leg in range(4):
        force = servo[2] * u[8 + leg]
        if force > f_max or force < -f_max:
            body[B_LIMITS + leg] = float(int(body[B_LIMITS + leg]) | act.LIMIT_YIELD)
    physics_step(mj, qpos, qvel, ctrl, sens, x, u, kp, kd, dt, contact)
    mark_stops(x, body)


@njit(cache=True)
def advance_limited(mj, qpos, qvel, ctrl, sens, x, cs, a, t, dt, n_sub, body, prm, u_leg, contact, first_contact,
                    servo, frc_constraint, frc_passive, frc_bias):
    """:func:`advance` with the actuator limits (:func:`physics_step_limited`; ref.
    :func:`plant.gait_fast.advance_limited`). The limit bits of the ``n_sub`` steps are OR-ed into ``body``."""
    kp, kd = prm[gf.P_JOINT_KP], prm[gf.P_JOINT_KD]
    scratch = np.empty((3, 12))
    for k in range(n_sub):
        gf.controller(x, cs, a, t + k * dt, dt, body, prm, u_leg)
        physics_step_limited(mj, qpos, qvel, ctrl, sens, x, u_leg, kp, kd, dt, contact, body, servo, frc_constraint,
                             frc_passive, frc_bias, scratch)
        if k == 0:
            for i in range(4):
                for j in range(N_CONTACT):
                    first_contact[i, j] = contact[i, j]
        if not (math.isfinite(x[I_POS + 2]) and math.isfinite(x[I_VEL]) and math.isfinite(x[I_ROT])):
            return k + 1
    return n_sub
