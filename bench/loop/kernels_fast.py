"""The compiled building blocks every plant's control step calls (the plant seam's kernels, docs/harness.md).

A plant behind the seam (:mod:`bench.loop.seam`) computes its own physics and its feet; everything the loop
logs and observes from them is written here, the same for every plant:

* :func:`observe_feet`: log row ``row`` and the observation buffer from the state and the feet's positions
  and velocities (time, body state, attitude, target reference, feet, stance feet, slip, friction under the
  feet, the schedule of the next phases);
* :func:`log_contacts`: the row's contact columns from the plant's contact forces and sliding flags;
* :func:`start_phase_if_due`: the gait's phase switch at a phase boundary;
* :func:`phase_of`, :func:`noise_of`, :func:`stance_legs`: what the run context says about a row.

The fall test is :func:`bench.loop.falls.fall_check`. Every function reads the run's constants from the run
context ``ctx`` (:data:`bench.loop.buffers.CONTEXT`), so that each takes few arguments. There is no Python twin:
the readable references are those of what these call (:mod:`plant.gait`, :mod:`plant.kinematics`), and the
tests check the log against them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bench.loop.buffers import (
    L_FEET,
    L_FOOT,
    L_GRF,
    L_HIPS,
    L_MASS,
    L_MU,
    L_MU_MODEL,
    L_OBS,
    L_P,
    L_PATCH,
    L_PUSH,
    L_ROT,
    L_RPY,
    L_SLID,
    L_SLIDING,
    L_SLIP,
    L_SLSPEED,
    L_T,
    L_V,
    L_W,
    L_XR,
    N_SCHEDULE,
    NOISE_SIZE,
    O_FEET,
    O_HIPS,
    O_MU,
    O_RATE,
    O_ROT,
    O_SFEET,
    O_TIMES,
    O_XP,
    O_XR,
    X_BODY,
    X_BODY_END,
    X_DTC,
    X_GROUND,
    X_GROUND_END,
    X_MODEL_MU,
    X_NOISE,
    X_NOISY,
    X_NROWS,
    X_P0,
    X_PATH,
    X_PATH_END,
    X_PATH_POINT,
    X_PRM,
    X_PRM_END,
    X_PROFILE,
    X_PROFILE_END,
    X_PYRAMID,
    X_SCHEDULE,
    X_SENSED,
    X_SENSED_END,
    X_SPP,
    X_STAND,
    X_STEP,
    X_TWALK,
    X_UNDER_FEET,
    X_ZREF,
)
from plant import gait_fast as gf
from plant import params_fast
from plant import path_fast as pf
from plant.path import T_KIND
from plant.state import I_OMEGA, I_POS, I_ROT, I_SLID, I_VEL


# ---------------------------------------------------------------- what the run context says about a row
@njit(cache=True)
def phase_of(row, ctx):
    """Phase index of control row ``row`` (-1 standing; walking phases 0, 1, 2, ...)."""
    stand = int(ctx[X_STAND])
    if row < stand:
        return -1
    return (row - stand) // int(ctx[X_SPP])


@njit(cache=True)
def stance_legs(phase):
    """The stance legs ``(front, hind)`` of walking phase ``phase``: (FR, HL) = (0, 3) in even phases, (FL, HR) =
    (1, 2) in odd ones (:data:`plant.state.TROT_PAIRS`)."""
    if phase % 2 == 0:
        return 0, 3
    return 1, 2


@njit(cache=True)
def noise_of(row, ctx):
    """The sensor noise (NOISE_SIZE,) of control row ``row`` (a view; without ``[sensing]`` a scratch stand-in the
    kernels do not read)."""
    if ctx[X_NOISY] > 0.0:
        return ctx[X_NOISE + NOISE_SIZE * row:X_NOISE + NOISE_SIZE * (row + 1)]
    return ctx[X_SENSED:X_SENSED + NOISE_SIZE]


# ---------------------------------------------------------------- the observation and the log row
@njit(cache=True)
def observe_feet(x, cs, row, ctx, pos, vel, logf, obs):
    """Log row ``row`` of ``logf`` but its contact columns (:func:`log_contacts`) and the observation buffer
    ``obs``, for the state ``x`` (HROM layout), the gait's state ``cs`` and the feet's world positions and
    velocities ``pos``, ``vel`` (4, 3) [m, m/s], whichever plant computed them.

    The observed ``x_p`` carries the row's sensor noise with ``[sensing]`` on. The friction coefficient observed:
    the TIP rows' face coefficient (``[model] mu_s``), or with ``[model] friction = "under_feet"`` the smaller true
    one under the stance feet divided by the pyramid's divisor. The target reference follows the speed profile and
    the surface (:func:`plant.gait_fast.target_reference`). The schedule (six touchdown targets, about 1 us) is
    filled while the context's ``observe_schedule`` flag is on (always, but in the compiled episode of an enforcer
    that does not read it, :mod:`bench.loop.episode`).
    """
    t = row * ctx[X_DTC]
    phase = phase_of(row, ctx)
    _log_body(x, t, ctx[X_BODY:X_BODY_END], logf, row)
    _observe_body(x, ctx[X_NOISY] > 0.0, noise_of(row, ctx), logf, row, obs)
    _observe_reference(t, phase >= 0, ctx, logf, row, obs)
    for i in range(4):
        for k in range(3):
            logf[row, L_FOOT + 3 * i + k] = pos[i, k]
    if phase >= 0:
        _observe_stance(phase, ctx, pos, vel, logf, row, obs)
        _observe_hips(x, phase, ctx, logf, row, obs)
        if ctx[X_SCHEDULE] > 0.0:  # off only in the compiled episode of an enforcer that does not read it
            _observe_schedule(x, cs, t, phase, ctx, pos, obs)
    else:
        _clear_stance(ctx, logf, row, obs)


@njit(cache=True)
def _log_body(x, t, body, logf, row):
    """Time, body state, attitude, sliding odometers, the push and the plant's mass of row ``row``."""
    logf[row, L_T] = t
    for i in range(4):
        logf[row, L_SLID + i] = x[I_SLID + i]
    for k in range(3):
        logf[row, L_P + k] = x[I_POS + k]
        logf[row, L_V + k] = x[I_VEL + k]
        logf[row, L_W + k] = x[I_OMEGA + k]
        logf[row, L_PUSH + k] = body[params_fast.B_FORCE + k]
    logf[row, L_MASS] = body[params_fast.B_MASS]
    roll, pitch, yaw = gf.euler_zyx(x)
    logf[row, L_RPY] = roll
    logf[row, L_RPY + 1] = pitch
    logf[row, L_RPY + 2] = yaw


@njit(cache=True)
def _observe_body(x, noisy, noise, logf, row, obs):
    """The observed ``x_p = [p, v]`` (with the row's ``noise`` (NOISE_SIZE,) when ``noisy``), also into the log."""
    for k in range(3):
        if noisy:
            obs[O_XP + k] = x[I_POS + k] + noise[k]
            obs[O_XP + 3 + k] = x[I_VEL + k] + noise[3 + k]
        else:
            obs[O_XP + k] = x[I_POS + k]
            obs[O_XP + 3 + k] = x[I_VEL + k]
    for k in range(6):
        logf[row, L_OBS + k] = obs[O_XP + k]


@njit(cache=True)
def _observe_reference(t, walking, ctx, logf, row, obs):
    """The target reference ``x_r`` (logged and observed) and its rate (observed) at time ``t`` [s]."""
    xr = np.empty(6)
    rate = np.empty(6)
    reference_into(t, walking, ctx, xr, rate)
    for k in range(6):
        logf[row, L_XR + k] = xr[k]
        obs[O_XR + k] = xr[k]
        obs[O_RATE + k] = rate[k]


@njit(cache=True)
def reference_into(t, walking, ctx, xr, rate):
    """The target reference ``x_r`` and its rate at time ``t`` [s] into ``xr``, ``rate`` (6,); returns the heading
    reference [rad] and its rate [rad/s]. Today's straight reference (:func:`plant.gait_fast.target_reference`,
    heading 0) unless the run's path steers (:func:`plant.path_fast.path_reference`)."""
    table = ctx[X_PATH:X_PATH_END]
    if table[T_KIND] > 0.0:
        return pf.path_reference(t, walking, ctx[X_P0:X_P0 + 3], ctx[X_ZREF], ctx[X_PROFILE:X_PROFILE_END], table,
                                 xr, rate, ctx[X_PATH_POINT:X_PATH_POINT + 6])
    ground = ctx[X_GROUND:X_GROUND_END]
    gf.target_reference(t, walking, ctx[X_P0:X_P0 + 3], ctx[X_ZREF], ctx[X_PROFILE:X_PROFILE_END],
                        ground[params_fast.G_SIN], ground[params_fast.G_COS], xr, rate)
    return 0.0, 0.0


@njit(cache=True)
def _observe_stance(phase, ctx, pos, vel, logf, row, obs):
    """Walking: the stance feet (logged and observed), their horizontal speed, the true friction and the patch
    under them, and the friction coefficient the enforcer is given (logged as ``mu_model``)."""
    ground = ctx[X_GROUND:X_GROUND_END]
    f1, f2 = stance_legs(phase)
    for k in range(3):
        logf[row, L_FEET + k] = pos[f1, k]
        logf[row, L_FEET + 3 + k] = pos[f2, k]
        obs[O_FEET + k] = pos[f1, k]
        obs[O_FEET + 3 + k] = pos[f2, k]
    logf[row, L_SLIP] = math.sqrt(vel[f1, 0] ** 2 + vel[f1, 1] ** 2)
    logf[row, L_SLIP + 1] = math.sqrt(vel[f2, 0] ** 2 + vel[f2, 1] ** 2)
    mu1 = params_fast.friction_at(pos[f1, 0], ground)[0]
    mu2 = params_fast.friction_at(pos[f2, 0], ground)[0]
    logf[row, L_MU] = mu1
    logf[row, L_MU + 1] = mu2
    logf[row, L_PATCH] = params_fast.patch_at(pos[f1, 0], ground)
    logf[row, L_PATCH + 1] = params_fast.patch_at(pos[f2, 0], ground)
    mu = (mu1 if mu1 < mu2 else mu2) / ctx[X_PYRAMID] if ctx[X_UNDER_FEET] > 0.0 else ctx[X_MODEL_MU]
    obs[O_MU] = mu
    logf[row, L_MU_MODEL] = mu


@njit(cache=True)
def _observe_hips(x, phase, ctx, logf, row, obs):
    """Walking: the stance legs' hips, world, ``p_B + R_B l_h`` (logged and observed; the force-bound rows' leg axes
    run from each stance foot to its hip), and ``R_B`` (row-major, logged and observed: the workspace rows' leg
    vectors are body-frame). From the plant's state (the feet are the plant's too)."""
    body = ctx[X_BODY:X_BODY_END]
    for k in range(9):
        logf[row, L_ROT + k] = x[I_ROT + k]
        obs[O_ROT + k] = x[I_ROT + k]
    f1, f2 = stance_legs(phase)
    for j in range(2):
        leg = f1 if j == 0 else f2
        b = params_fast.B_HIPS + 3 * leg
        for k in range(3):
            v = x[I_POS + k]
            for c in range(3):
                v += x[I_ROT + 3 * k + c] * body[b + c]
            logf[row, L_HIPS + 3 * j + k] = v
            obs[O_HIPS + 3 * j + k] = v


@njit(cache=True)
def _observe_schedule(x, cs, t, phase, ctx, pos, obs):
    """Walking: the schedule, the end times of this phase and the next ones and their stance feet: the actual ones,
    then the planned touchdown points (the controller's placement rule evaluated now for the touchdown time of
    phase + j; for j = 1 exactly the swing feet's current targets)."""
    body = ctx[X_BODY:X_BODY_END]
    prm = ctx[X_PRM:X_PRM_END]
    step_time = ctx[X_STEP]
    t_end = ctx[X_TWALK] + (phase + 1) * step_time
    for j in range(N_SCHEDULE):
        obs[O_TIMES + j] = t_end + j * step_time
    f1, f2 = stance_legs(phase)
    for k in range(3):
        obs[O_SFEET + k] = pos[f1, k]
        obs[O_SFEET + 3 + k] = pos[f2, k]
    for j in range(1, N_SCHEDULE):
        g1, g2 = stance_legs(phase + j)
        t_td = t_end + (j - 1) * step_time
        a1 = gf.touchdown_target(x, cs, body, prm, g1, t, t_td)
        a2 = gf.touchdown_target(x, cs, body, prm, g2, t, t_td)
        for k in range(3):
            obs[O_SFEET + 6 * j + k] = a1[k]
            obs[O_SFEET + 6 * j + 3 + k] = a2[k]


@njit(cache=True)
def _clear_stance(ctx, logf, row, obs):
    """Standing: no stance feet, slip, friction or patch in the row; the enforcer would be given the model's
    coefficient (it is not called)."""
    for k in range(6):
        logf[row, L_FEET + k] = np.nan
        logf[row, L_HIPS + k] = np.nan
    for k in range(9):
        logf[row, L_ROT + k] = np.nan
    for k in range(2):
        logf[row, L_SLIP + k] = np.nan
        logf[row, L_SLIDING + k] = 0.0
        logf[row, L_SLSPEED + k] = np.nan
        logf[row, L_MU + k] = np.nan
        logf[row, L_PATCH + k] = -1.0
    logf[row, L_MU_MODEL] = np.nan
    obs[O_MU] = ctx[X_MODEL_MU]


@njit(cache=True)
def log_contacts(phase, grf, sliding, logf, row):
    """Log row ``row``'s actual GRF of all feet ``grf`` (4, 3) [N] and, walking (``phase >= 0``), the stance feet's
    sliding flags (``sliding`` (4,), 1.0 / 0.0) and sliding speeds (their horizontal speed, logged by
    :func:`observe_feet`, while they slide)."""
    for i in range(4):
        for k in range(3):
            logf[row, L_GRF + 3 * i + k] = grf[i, k]
    if phase >= 0:
        f1, f2 = stance_legs(phase)
        logf[row, L_SLIDING] = sliding[f1]
        logf[row, L_SLIDING + 1] = sliding[f2]
        logf[row, L_SLSPEED] = logf[row, L_SLIP] * sliding[f1]
        logf[row, L_SLSPEED + 1] = logf[row, L_SLIP + 1] * sliding[f2]


# ---------------------------------------------------------------- the gait's phase switch
@njit(cache=True)
def start_phase_if_due(x, cs, row, ctx):
    """If control row ``row`` (within the run) starts a walking phase, switch the gait to it
    (:func:`plant.gait_fast.switch_phase`, the phase's stance legs from the actual feet) with the placement's
    reference velocity at the switch the target's; with ``[sensing]`` on the attitude reference restarts where
    the noisy attitude sensor says; the heading reference and its rate at the switch go to the gait's memory (the
    gait holds the heading reference ``heading + yaw_rate (t - t_0)`` through the phase). Call it after the fall
    check of the step before ``row``."""
    stand = int(ctx[X_STAND])
    if row >= int(ctx[X_NROWS]) or row < stand or (row - stand) % int(ctx[X_SPP]) != 0:
        return
    f1, f2 = stance_legs(phase_of(row, ctx))
    mask = np.zeros(4)
    mask[f1] = 1.0
    mask[f2] = 1.0
    t = row * ctx[X_DTC]
    xr = np.empty(6)
    rate = np.empty(6)
    heading, yaw_rate = reference_into(t, True, ctx, xr, rate)
    cs[gf.C_HEADING] = heading
    cs[gf.C_YAW_RATE] = yaw_rate
    cs[gf.C_VREF] = xr[3]
    cs[gf.C_VREF + 1] = xr[4]
    cs[gf.C_VREF + 2] = xr[5]
    gf.switch_phase(x, cs, mask, t, t + ctx[X_STEP], ctx[X_BODY:X_BODY_END], ctx[X_PRM:X_PRM_END])
    if ctx[X_NOISY] > 0.0:
        sensed = ctx[X_SENSED:X_SENSED_END]
        gf.sense_into(x, noise_of(row, ctx), sensed)
        gf.reset_attitude_reference(sensed, cs)
