"""The MuJoCo plant behind the plant seam (:mod:`bench.loop.seam`), ``[plant] backend = "mujoco"`` (docs/mujoco.md).

:class:`plant.mujoco.MujocoPlant`, stepped by :func:`step_mujoco` and observed by :func:`observe_mujoco`, which
have the seam's signatures and run the same controller (``plant.gait_fast.controller``), fall test, phase switch
and observation code as the HROM (:mod:`bench.loop.kernels_fast`, :mod:`bench.loop.falls`; the stance hips of the
force-bound rows included); only the physics step differs. ``x`` is the state in the HROM layout; the kernels keep
it mapped from MuJoCo's ``qpos``/``qvel`` after every physics step. Importing this module registers the backend
(:func:`bench.loop.seam.register_plant`).

A path that steers (``[target] path``, docs/gait.md "Paths and heading") needs nothing here: its reference is
computed by ``observe_feet``, its heading reference stored by ``start_phase_if_due`` and the placement law and yaw
term are the shared controller's, all reading the run context (tests/bench/loop/test_mujoco_turning.py).

Contact columns of the log on MuJoCo (the same schema, defined from MuJoCo's contacts): the GRF of row
``n`` is the force MuJoCo's solver applied over the first physics step of control step ``n`` (computed
at the state of row ``n``, as the HROM's force is); a stance foot ``slides`` when it is loaded and its
contact point moves over the floor faster than ``MujocoParams.sliding_speed_mps``, and its sliding speed
is that contact-point speed; the odometers ``slid_<leg>_m`` add the contact point's tangential speed
times the step while the foot is loaded.

With ``[actuators]`` the loop's step is :func:`step_mujoco_limited` (docs/mujoco.md section 8): the model has the
joint ranges and the leg servos' force range, the rate and acceleration limits clip the servos' input, and the limit
bits are logged in ``limits_<leg>`` as on the HROM; without it :func:`step_mujoco`, unchanged.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from numba import njit

from bench.loop import buffers
from bench.loop.falls import IN_BOUNDS, fall_check
from bench.loop.kernels_fast import log_contacts, observe_feet, phase_of, stance_legs, start_phase_if_due
from bench.loop.seam import PlantLoop, initial_state, register_plant
from bench.scenario import Scenario
from plant import kinematics_fast, params_fast
from plant.hrom import HROM
from plant.mujoco import MujocoPlant
from plant.mujoco import fast as mf


def make_mujoco_loop(sc: Scenario) -> PlantLoop:
    """The MuJoCo plant of scenario ``sc`` at the run's initial state (the HROM's,
    :func:`bench.loop.seam.initial_state`)."""
    x0 = initial_state(HROM(sc.husky, sc.ground, backend="fast"), sc)  # standing, displaced by initial.com_offset_m
    plant = MujocoPlant(sc.husky, sc.ground, sc.gait, sc.physics_dt_s, params=sc.mujoco, actuators=sc.actuators)
    plant.reset(x0)
    first = np.zeros((4, mf.N_CONTACT))
    if plant.limited:  # [actuators]: docs/mujoco.md section 8
        bound = (plant.handles(), plant.qpos, plant.qvel, plant.ctrl, plant.sensordata, plant.contact_array, first,
                 float(sc.mujoco.sliding_speed_mps), plant.servo_inertias, *plant.force_buffers())
        return PlantLoop("mujoco", plant.live_state, partial(step_mujoco_limited, *bound), observe_mujoco, plant,
                         kernel="mujoco_limited", kernel_args=bound)
    bound = (plant.handles(), plant.qpos, plant.qvel, plant.ctrl, plant.sensordata, plant.contact_array, first,
             float(sc.mujoco.sliding_speed_mps))
    return PlantLoop("mujoco", plant.live_state, partial(step_mujoco, *bound), observe_mujoco, plant,
                     kernel="mujoco", kernel_args=bound)


@njit(cache=True)
def observe_mujoco(x, cs, row, ctx, logf, obs):
    """The seam's ``observe`` on MuJoCo: feet from the kinematics of the mapped state, then the shared log row and
    observation (:func:`bench.loop.kernels_fast.observe_feet`); the contact columns of the row are written by
    :func:`step_mujoco` once MuJoCo has solved them."""
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    kinematics_fast.foot_kinematics(x, ctx[buffers.X_BODY:buffers.X_BODY_END], pos, vel)
    observe_feet(x, cs, row, ctx, pos, vel, logf, obs)


@njit(cache=True)
def _log_mujoco_contacts(contact, row, ctx, logf, sliding_speed_mps):
    """Row ``row``'s contact columns from MuJoCo's contacts ``contact`` (4, N_CONTACT) of its first physics step."""
    grf = np.empty((4, 3))
    sliding = np.zeros(4)
    for i in range(4):
        for k in range(3):
            grf[i, k] = contact[i, mf.C_FORCE + k]
        speed = math.hypot(contact[i, mf.C_SLIP], contact[i, mf.C_SLIP + 1])
        if contact[i, mf.C_FOUND] > 0.0 and grf[i, 2] > 0.0 and speed > sliding_speed_mps:
            sliding[i] = 1.0
    phase = phase_of(row, ctx)
    log_contacts(phase, grf, sliding, logf, row)
    if phase >= 0:  # sliding speed: the contact point's (the HROM logs the foot's, which is its contact point)
        f1, f2 = stance_legs(phase)
        logf[row, buffers.L_SLSPEED] = sliding[f1] * math.hypot(contact[f1, mf.C_SLIP], contact[f1, mf.C_SLIP + 1])
        logf[row, buffers.L_SLSPEED + 1] = sliding[f2] * math.hypot(contact[f2, mf.C_SLIP], contact[f2, mf.C_SLIP + 1])


@njit(cache=True)
def step_mujoco(mj, qpos, qvel, ctrl, sens, contact, first, sliding_speed_mps, x, cs, a, row, ctx, logf, obs_next):
    """The seam's ``step`` on MuJoCo (the first eight arguments bound by :func:`make_mujoco_loop`): controller,
    servos and ``mj_step`` with ``a`` held, the first physics step's contact columns, fall test, phase switch,
    observation of row ``row + 1``. Returns ``(physics steps taken, fell)``."""
    body = ctx[buffers.X_BODY:buffers.X_BODY_END]
    gait = ctx[buffers.X_PRM:buffers.X_PRM_END]
    u_leg = ctx[buffers.X_ULEG:buffers.X_ULEG_END]
    t_s = row * ctx[buffers.X_DTC]
    n = mf.advance(mj, qpos, qvel, ctrl, sens, x, cs, a, t_s, ctx[buffers.X_DT], int(ctx[buffers.X_NSUB]), body, gait,
                   u_leg, contact, first)
    if n > 0:
        _log_mujoco_contacts(first, row, ctx, logf, sliding_speed_mps)
    if fall_check(x, ctx)[0] != IN_BOUNDS:
        return n, True
    start_phase_if_due(x, cs, row + 1, ctx)
    if row + 1 < int(ctx[buffers.X_NROWS]):
        observe_mujoco(x, cs, row + 1, ctx, logf, obs_next)
    return n, False


@njit(cache=True)
def step_mujoco_limited(mj, qpos, qvel, ctrl, sens, contact, first, sliding_speed_mps, servo, frc_constraint,
                        frc_passive, frc_bias, x, cs, a, row, ctx, logf, obs_next):
    """:func:`step_mujoco` with the actuator limits (:func:`plant.mujoco.fast.advance_limited`; the first twelve
    arguments bound by :func:`make_mujoco_loop`): the limits met are logged in row ``row`` (``limits``, then
    cleared), as :func:`bench.loop.hrom.step_hrom_limited` does."""
    body = ctx[buffers.X_BODY:buffers.X_BODY_END]
    gait = ctx[buffers.X_PRM:buffers.X_PRM_END]
    u_leg = ctx[buffers.X_ULEG:buffers.X_ULEG_END]
    t_s = row * ctx[buffers.X_DTC]
    n = mf.advance_limited(mj, qpos, qvel, ctrl, sens, x, cs, a, t_s, ctx[buffers.X_DT], int(ctx[buffers.X_NSUB]),
                           body, gait, u_leg, contact, first, servo, frc_constraint, frc_passive, frc_bias)
    for i in range(4):
        logf[row, buffers.L_LIMITS + i] = body[params_fast.B_LIMITS + i]
        body[params_fast.B_LIMITS + i] = 0.0
    if n > 0:
        _log_mujoco_contacts(first, row, ctx, logf, sliding_speed_mps)
    if fall_check(x, ctx)[0] != IN_BOUNDS:
        return n, True
    start_phase_if_due(x, cs, row + 1, ctx)
    if row + 1 < int(ctx[buffers.X_NROWS]):
        observe_mujoco(x, cs, row + 1, ctx, logf, obs_next)
    return n, False


register_plant("mujoco", make_mujoco_loop)
