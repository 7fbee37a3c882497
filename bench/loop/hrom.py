"""The stick-slip HROM behind the plant seam (:mod:`bench.loop.seam`), the default ``[plant] backend = "hrom"``.

One control step is one compiled call: ``control_period_steps`` physics steps of the shared controller and RK4
(:func:`plant.gait_fast.advance`), then the seam's fall test, phase switch and observation of the next row. The
feet, their velocities and the contact forces of a row come from one pass of :func:`plant.dynamics_fast.foot_states`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from bench.loop.buffers import (
    L_LIMITS,
    X_BODY,
    X_BODY_END,
    X_DT,
    X_DTC,
    X_GROUND,
    X_GROUND_END,
    X_NROWS,
    X_NSUB,
    X_PRM,
    X_PRM_END,
    X_ULEG,
    X_ULEG_END,
    X_WORK,
    X_WORK_END,
)
from bench.loop.falls import IN_BOUNDS, fall_check
from bench.loop.kernels_fast import log_contacts, observe_feet, phase_of, start_phase_if_due
from bench.loop.seam import PlantLoop, initial_state, register_plant
from bench.scenario import Scenario
from plant import dynamics_fast, integrate_fast, params_fast
from plant import gait_fast as gf
from plant.hrom import HROM
from plant.state import STATE_SIZE


@njit(cache=True)
def observe_hrom(x, cs, row, ctx, logf, obs):
    """The seam's ``observe`` on the HROM: feet and contact forces of the state ``x`` in one pass, then the shared
    log row and observation (:func:`bench.loop.kernels_fast.observe_feet`, ``log_contacts``)."""
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    grf = np.empty((4, 3))
    sliding = np.empty(4)
    dynamics_fast.foot_states(x, ctx[X_BODY:X_BODY_END], ctx[X_GROUND:X_GROUND_END], pos, vel, grf, sliding)
    observe_feet(x, cs, row, ctx, pos, vel, logf, obs)
    log_contacts(phase_of(row, ctx), grf, sliding, logf, row)


@njit(cache=True)
def _after_step(x, cs, row, ctx, logf, obs_next):
    """Fall test, phase switch and observation of row ``row + 1`` after a control step's physics. Returns whether
    the body fell."""
    if fall_check(x, ctx)[0] != IN_BOUNDS:
        return True
    start_phase_if_due(x, cs, row + 1, ctx)
    if row + 1 < int(ctx[X_NROWS]):
        observe_hrom(x, cs, row + 1, ctx, logf, obs_next)
    return False


@njit(cache=True)
def step_hrom(x, cs, a, row, ctx, logf, obs_next):
    """The seam's ``step`` on the HROM without actuator limits: controller + RK4 with ``a`` held, fall test, phase
    switch, observation of row ``row + 1``. Returns ``(physics steps taken, fell)``."""
    work = ctx[X_WORK:X_WORK_END].reshape(integrate_fast.WORK_ROWS, STATE_SIZE)
    n = gf.advance(x, cs, a, row * ctx[X_DTC], ctx[X_DT], int(ctx[X_NSUB]), ctx[X_BODY:X_BODY_END],
                   ctx[X_GROUND:X_GROUND_END], ctx[X_PRM:X_PRM_END], work, ctx[X_ULEG:X_ULEG_END])
    return n, _after_step(x, cs, row, ctx, logf, obs_next)


@njit(cache=True)
def step_hrom_limited(x, cs, a, row, ctx, logf, obs_next):
    """:func:`step_hrom` with the actuator limits (:func:`plant.gait_fast.advance_limited`): the limits met are
    logged in row ``row`` (``limits``, then cleared)."""
    work = ctx[X_WORK:X_WORK_END].reshape(integrate_fast.WORK_ROWS, STATE_SIZE)
    body = ctx[X_BODY:X_BODY_END]
    n = gf.advance_limited(x, cs, a, row * ctx[X_DTC], ctx[X_DT], int(ctx[X_NSUB]), body,
                           ctx[X_GROUND:X_GROUND_END], ctx[X_PRM:X_PRM_END], work, ctx[X_ULEG:X_ULEG_END])
    for i in range(4):
        logf[row, L_LIMITS + i] = body[params_fast.B_LIMITS + i]
        body[params_fast.B_LIMITS + i] = 0.0
    return n, _after_step(x, cs, row, ctx, logf, obs_next)


def make_hrom_loop(sc: Scenario) -> PlantLoop:
    """The stick-slip HROM of scenario ``sc`` at the run's initial state (:func:`bench.loop.seam.initial_state`)."""
    hrom = HROM(sc.husky, sc.ground, backend="fast", actuators=sc.actuators)
    limited = sc.actuators is not None and sc.actuators.enabled
    return PlantLoop("hrom", initial_state(hrom, sc), step_hrom_limited if limited else step_hrom, observe_hrom, hrom,
                     kernel="hrom_limited" if limited else "hrom")


register_plant("hrom", make_hrom_loop)
