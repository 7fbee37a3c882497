"""The MuJoCo plant behind the closed loop's plant-stepping seam (docs/mujoco.md).

:func:`bench.loop.run.make_plant_loop` gives :func:`bench.loop.run.run` the plant of the scenario's
``[plant] backend`` from :data:`bench.loop.run.PLANT_LOOPS`: ``"hrom"`` (the harness's own ``_step`` /
``_observe_row``), and ``"mujoco"``, which this module registers there when it is imported (``bench``'s
``__init__`` imports it): :class:`plant.mujoco.MujocoPlant`, stepped by :func:`_mujoco_step` /
:func:`_mujoco_observe_row`. (This module builds on the harness's kernels, so the harness does not import it.)

Both steps have the signature ``step(x, cs, a, row, ctx, logf, obs_next) -> (physics steps, fell)`` and run
the same controller (``plant.gait_fast.controller``), fall check, phase switch and observation code; only
the physics step differs. ``x`` is the state in the HROM layout; on MuJoCo the kernels keep it mapped
from MuJoCo's ``qpos``/``qvel`` after every physics step.

Contact columns of the log on MuJoCo (the same schema, defined from MuJoCo's contacts): the GRF of row
``n`` is the force MuJoCo's solver applied over the first physics step of control step ``n`` (computed
at the state of row ``n``, as the HROM's force is); a stance foot ``slides`` when it is loaded and its
contact point moves over the floor faster than ``MujocoParams.sliding_speed_mps``, and its sliding speed
is that contact-point speed; the odometers ``slid_<leg>_m`` add the contact point's tangential speed
times the step while the foot is loaded.
"""

from __future__ import annotations

import math
from functools import partial

import numpy as np
from numba import njit

from bench.loop import run as H
from bench.loop.run import PlantLoop, initial_state
from plant import kinematics_fast
from plant.hrom import HROM
from plant.mujoco import MujocoPlant
from plant.mujoco import fast as mf


def make_mujoco_loop(sc) -> PlantLoop:
    """The MuJoCo plant of scenario ``sc`` at the scenario's initial state (the HROM's standing state)."""
    x0 = initial_state(HROM(sc.husky, sc.ground, backend="fast"), sc)  # standing, displaced by initial.com_offset_m
    plant = MujocoPlant(sc.husky, sc.ground, sc.gait, sc.physics_dt_s, params=sc.mujoco)
    plant.reset(x0)
    first = np.zeros((4, mf.N_CONTACT))
    step = partial(_mujoco_step, plant.handles(), plant.qpos, plant.qvel, plant.ctrl, plant.sensordata,
                   plant.contact_array, first, sc.mujoco.sliding_speed_mps)
    return PlantLoop("mujoco", plant.live_state, step, _mujoco_observe_row, plant)


# ---------------------------------------------------------------- the MuJoCo step (compiled)
@njit(cache=True)
def _mujoco_observe_row(x, cs, row, ctx, logf, obs):
    """:func:`bench.loop.run._observe_row` on MuJoCo: feet from the kinematics of the mapped state; the
    contact columns of the row are written by :func:`_mujoco_step` once MuJoCo has solved them."""
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    kinematics_fast.foot_kinematics(x, ctx[H.X_BODY:H.X_BODY_END], pos, vel)
    H._observe_feet_row(x, cs, row, ctx, pos, vel, logf, obs)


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
    phase = H._phase_of(row, ctx)
    H._log_contacts(phase, grf, sliding, logf, row)
    if phase >= 0:  # sliding speed: the contact point's (the HROM logs the foot's, which is its contact point)
        f1 = 0 if phase % 2 == 0 else 1
        f2 = 3 if phase % 2 == 0 else 2
        logf[row, H.L_SLSPEED] = sliding[f1] * math.hypot(contact[f1, mf.C_SLIP], contact[f1, mf.C_SLIP + 1])
        logf[row, H.L_SLSPEED + 1] = sliding[f2] * math.hypot(contact[f2, mf.C_SLIP], contact[f2, mf.C_SLIP + 1])


@njit(cache=True)
def _mujoco_step(mj, qpos, qvel, ctrl, sens, contact, first, sliding_speed_mps, x, cs, a, row, ctx, logf, obs_next):
    """:func:`bench.loop.run._step` on MuJoCo (the first eight arguments bound by :func:`make_plant_loop`)."""
    n = mf.advance(mj, qpos, qvel, ctrl, sens, x, cs, a, row * ctx[H.X_DTC], ctx[H.X_DT], int(ctx[H.X_NSUB]),
                   ctx[H.X_BODY:H.X_BODY_END], ctx[H.X_PRM:H.X_PRM_END], ctx[H.X_ULEG:H.X_ULEG_END], contact, first)
    if n > 0:
        _log_mujoco_contacts(first, row, ctx, logf, sliding_speed_mps)
    if H._fell_or_switch(x, cs, row, ctx):
        return n, True
    if row + 1 < int(ctx[H.X_NROWS]):
        _mujoco_observe_row(x, cs, row + 1, ctx, logf, obs_next)
    return n, False


H.PLANT_LOOPS["mujoco"] = make_mujoco_loop
