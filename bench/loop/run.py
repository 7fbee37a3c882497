"""The closed loop: plant + shared trot controller + one enforcer; one log row per control step.

:func:`run` is the entry point (also ``bench.run``)::

    result = bench.run("grippy", "none")
    result = bench.run("paper", "erg", enforcer_options={...}, **{"ground.mu_s": 0.3})

Per control step (docs/design.md section 3):

1. at a phase boundary, the gait switches phase (:func:`plant.gait_fast.switch_phase`);
2. one compiled call (:func:`_observe_into`) writes the log row's plant part (state, attitude,
   x_r, actual GRF and position of all feet, stance feet, slip) and the observation arrays;
3. walking: ``enforcer.command(obs)``, timed with ``perf_counter_ns`` around that call only
   (``enforcer.reset(obs)`` at the first walking step); standing: ``a = K (x_stand - x_p)``,
   no enforcer call, ``compute_ns = 0``, ``stance_pair = -1``;
4. ``control_period_steps`` physics steps (controller + RK4, compiled) with ``a`` held;
5. fall check (non-finite state, body height or tilt out of the scenario's bounds): the run stops
   and is marked fell.

After the loop the model constraint values are computed for every enforcer alike from the TIP
(:mod:`governors.tip`): ``h_w = J_a(p, feet) a + d_a`` at the commanded acceleration and
``h_r`` at ``a_r = K (x_r - x_p)`` (vectorised here, checked against ``governors.tip`` in the tests).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import numpy as np
import pandas as pd
from numba import njit

from bench.analysis import metrics
from bench.analysis.schema import COLUMN_NAMES, DTYPES, GROUPS, LogSchemaError, check_log, group_columns, group_size
from bench.loop.enforcers import spec_for
from bench.scenario import Scenario, load_scenario
from bench.scenario import events as ev
from governors import tip, tip_fast
from governors.base import Enforcer, Observation
from governors.tip_fast import constraint_values_rows
from plant import dynamics_fast, integrate_fast, params_fast
from plant import gait_fast as gf
from plant.exceptions import InputError, UnknownNameError
from plant.gait import TrotSchedule, speed_breakpoints
from plant.hrom import HROM
from plant.layout import Layout
from plant.state import I_OMEGA, I_POS, I_SLID, I_VEL, INPUT_SIZE, POSITION, Q_LEGS, STATE_SIZE, TROT_PAIRS

N_SCHEDULE = 4
"""Phases in the observation's schedule: the current one and the next three."""

# ---------------------------------------------------------------- buffer layouts (declared once)
# The float part of a log row, written by _observe_into: schema groups (bench/analysis/schema.py, sized from it;
# "foot" holds all four feet) and the stance pair's foot positions (the TIP rows are computed from them
# after the loop; not a log group of their own, the log has them in "foot").
_ROW_GROUPS_BEFORE_FEET = ("time", "p", "v", "attitude", "w", "xr", "grf", "foot")
_ROW_GROUPS_AFTER_FEET = ("slip", "sliding", "sliding_speed", "slid", "push", "plant_mass", "mu_true", "patch",
                          "mu_model", "obs")
LOG_ROW = Layout([*((g, group_size(g)) for g in _ROW_GROUPS_BEFORE_FEET), ("stance_feet", 6),
                  *((g, group_size(g)) for g in _ROW_GROUPS_AFTER_FEET)])
"""One float log row (``logf[row]``); every field but ``stance_feet`` is the schema group of that name."""
L_T = LOG_ROW.offset("time")
L_P = LOG_ROW.offset("p")
L_V = LOG_ROW.offset("v")
L_RPY = LOG_ROW.offset("attitude")
L_W = LOG_ROW.offset("w")
L_XR = LOG_ROW.offset("xr")
L_GRF = LOG_ROW.offset("grf")
L_FOOT = LOG_ROW.offset("foot")  # positions of all four feet, world (4 x 3)
L_FEET = LOG_ROW.offset("stance_feet")
L_SLIP = LOG_ROW.offset("slip")
L_SLIDING = LOG_ROW.offset("sliding")  # stance feet's sliding flags (2) and speeds (2); odometers (4)
L_SLSPEED = LOG_ROW.offset("sliding_speed")
L_SLID = LOG_ROW.offset("slid")
L_PUSH = LOG_ROW.offset("push")
L_MASS = LOG_ROW.offset("plant_mass")
L_MU = LOG_ROW.offset("mu_true")
L_PATCH = LOG_ROW.offset("patch")
L_MU_MODEL = LOG_ROW.offset("mu_model")
L_OBS = LOG_ROW.offset("obs")
N_LOGF = LOG_ROW.size

OBSERVATION = Layout([("x_p", 6), ("x_r", 6), ("stance_feet", 6), ("schedule_times_s", N_SCHEDULE),
                      ("schedule_feet", 6 * N_SCHEDULE), ("x_r_rate", 6), ("mu_s", 1)])
"""The observation buffer ``obs`` _observe_into fills; the :class:`Observation` fields are views of it."""
O_XP = OBSERVATION.offset("x_p")
O_XR = OBSERVATION.offset("x_r")
O_FEET = OBSERVATION.offset("stance_feet")
O_TIMES = OBSERVATION.offset("schedule_times_s")
O_SFEET = OBSERVATION.offset("schedule_feet")
O_RATE = OBSERVATION.offset("x_r_rate")
O_MU = OBSERVATION.offset("mu_s")
N_OBS = OBSERVATION.size

# The run context: one float64 array holding every constant of the run and the kernels' scratch, so
# that the per-control-step compiled call takes few arguments (numba's dispatch cost grows with them).
# Integers (counts of steps and rows) are stored as floats, exactly (they are far below 2**53); a
# structured dtype would name them as integers but costs about 0.1 us per control step more.
CONTEXT = Layout([
    ("physics_dt_s", 1), ("control_dt_s", 1), ("stand_time_s", 1), ("step_time_s", 1),
    ("target_height_m", 1), ("p_ref0_m", 3), ("min_height_m", 1), ("max_height_m", 1), ("max_tilt_rad", 1),
    ("control_period_steps", 1), ("stand_rows", 1), ("rows_per_phase", 1), ("n_rows", 1),  # integers
    ("model_mu_s", 1), ("pyramid_divisor", 1),  # the TIP rows' face coefficient: [model] mu_s / divisor
    ("under_feet", 1), ("noisy", 1),  # flags 1.0 / 0.0: [model] friction = "under_feet", [sensing] on
    ("body", params_fast.BODY_SIZE), ("ground", params_fast.GROUND_SIZE), ("gait", gf.N_PRM),
    ("speed_profile", gf.SPEED_PROFILE_SIZE),  # the target speed over time (plant.gait_fast.pack_speed_profile)
    ("rk4_work", integrate_fast.WORK_ROWS * STATE_SIZE),  # (integrate_fast.WORK_ROWS, STATE_SIZE) RK4 scratch
    ("u_leg", INPUT_SIZE),  # joint accelerations, scratch
    ("sensed", STATE_SIZE),  # the state as the noisy sensors read it, scratch
])
"""The run context ``ctx`` (:func:`_make_context`). With ``[sensing]`` on, the sensor noise of every control
step follows it, ``n_rows x 12`` entries from :data:`X_NOISE` on (its length depends on the run)."""
X_DT = CONTEXT.offset("physics_dt_s")
X_DTC = CONTEXT.offset("control_dt_s")
X_TWALK = CONTEXT.offset("stand_time_s")
X_STEP = CONTEXT.offset("step_time_s")
X_ZREF = CONTEXT.offset("target_height_m")
X_P0 = CONTEXT.offset("p_ref0_m")
X_MINH = CONTEXT.offset("min_height_m")
X_MAXH = CONTEXT.offset("max_height_m")
X_TILT = CONTEXT.offset("max_tilt_rad")
X_NSUB = CONTEXT.offset("control_period_steps")
X_STAND = CONTEXT.offset("stand_rows")
X_SPP = CONTEXT.offset("rows_per_phase")
X_NROWS = CONTEXT.offset("n_rows")
X_MODEL_MU = CONTEXT.offset("model_mu_s")
X_PYRAMID = CONTEXT.offset("pyramid_divisor")
X_UNDER_FEET = CONTEXT.offset("under_feet")
X_NOISY = CONTEXT.offset("noisy")
X_BODY, X_BODY_END = CONTEXT.offset("body"), CONTEXT.end("body")
X_GROUND, X_GROUND_END = CONTEXT.offset("ground"), CONTEXT.end("ground")
X_PRM, X_PRM_END = CONTEXT.offset("gait"), CONTEXT.end("gait")
X_PROFILE, X_PROFILE_END = CONTEXT.offset("speed_profile"), CONTEXT.end("speed_profile")
X_WORK, X_WORK_END = CONTEXT.offset("rk4_work"), CONTEXT.end("rk4_work")
X_ULEG, X_ULEG_END = CONTEXT.offset("u_leg"), CONTEXT.end("u_leg")
X_SENSED, X_SENSED_END = CONTEXT.offset("sensed"), CONTEXT.end("sensed")
X_NOISE = CONTEXT.size
NOISE_SIZE = 12
"""Sensor noise entries per control step: position, velocity, attitude, angular velocity (bench.scenario.events)."""

_PAIRS = np.array(TROT_PAIRS, dtype=np.int64)
_PAIR_TUPLES = (tuple(TROT_PAIRS[0]), tuple(TROT_PAIRS[1]))


@dataclass(frozen=True)
class Result:
    """Outcome of one closed-loop run.

    Attributes
    ----------
    log : pandas.DataFrame
        One row per control step, columns and dtypes of :mod:`bench.analysis.schema`.
    summary : dict
        :func:`bench.analysis.metrics.summarize` of the log (walking phase).
    scenario : Scenario
        The scenario as run (after overrides).
    enforcer_name : str
    observations : list of Observation or None
        Every observation given to the enforcer (``record_observations=True``).
    wall_time_s : float
        Wall-clock time of the loop [s].
    """

    log: pd.DataFrame
    summary: dict
    scenario: Scenario
    enforcer_name: str
    observations: list | None
    wall_time_s: float


# ---------------------------------------------------------------- compiled per-step helpers
@njit(cache=True)
def _observe_into(x, cs, row, ctx, logf, obs):
    """Fill log row ``row`` of ``logf`` and the observation buffer ``obs`` for the state ``x`` (the HROM: feet
    and contact forces from :func:`plant.dynamics_fast.foot_states`)."""
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    grf = np.empty((4, 3))
    sliding = np.empty(4)
    dynamics_fast.foot_states(x, ctx[X_BODY:X_BODY_END], ctx[X_GROUND:X_GROUND_END], pos, vel, grf, sliding)
    _observe_feet_row(x, cs, row, ctx, pos, vel, logf, obs)
    _log_contacts(_phase_of(row, ctx), grf, sliding, logf, row)


@njit(cache=True)
def _log_contacts(phase, grf, sliding, logf, row):
    """Log row ``row``'s actual GRF of all feet (4, 3) [N] and, walking, the stance feet's sliding flags
    (``sliding`` (4,), 1.0 / 0.0) and sliding speeds (their horizontal speed ``L_SLIP`` while they slide)."""
    for i in range(4):
        for k in range(3):
            logf[row, L_GRF + 3 * i + k] = grf[i, k]
    if phase >= 0:
        pair = phase % 2
        f1 = 0 if pair == 0 else 1
        f2 = 3 if pair == 0 else 2
        logf[row, L_SLIDING] = sliding[f1]
        logf[row, L_SLIDING + 1] = sliding[f2]
        logf[row, L_SLSPEED] = logf[row, L_SLIP] * sliding[f1]
        logf[row, L_SLSPEED + 1] = logf[row, L_SLIP + 1] * sliding[f2]


@njit(cache=True)
def _observe_feet_row(x, cs, row, ctx, pos, vel, logf, obs):
    """:func:`_observe_feet_into` for control row ``row`` (its time, phase and the run's constants from the
    context); every plant's observation calls it."""
    _observe_feet_into(x, cs, row * ctx[X_DTC], _phase_of(row, ctx), ctx[X_TWALK], ctx[X_STEP], ctx[X_P0:X_P0 + 3],
                       ctx[X_PROFILE:X_PROFILE_END], ctx[X_ZREF], ctx[X_BODY:X_BODY_END], ctx[X_GROUND:X_GROUND_END],
                       ctx[X_PRM:X_PRM_END], ctx[X_MODEL_MU], ctx[X_PYRAMID], ctx[X_UNDER_FEET] > 0.0,
                       ctx[X_NOISY] > 0.0, _noise_of(row, ctx), pos, vel, logf, row, obs)


@njit(cache=True)
def _observe_feet_into(x, cs, t, phase, sched_t0, step_time, p_ref0, profile, z_ref, body, ground, prm, model_mu,
                       pyramid_divisor, under_feet, noisy, noise, pos, vel, logf, row, obs):
    """The observation and the log row but its contact columns (GRF, sliding flags and speeds:
    :func:`_log_contacts`) for foot positions and velocities ``pos``, ``vel`` (4, 3), whichever plant computed them.

    ``noise`` (12,): this control step's sensor noise, added to the observed ``x_p`` when ``noisy``. The friction
    coefficient observed: ``model_mu`` (the TIP rows' face coefficient), or with ``under_feet`` the smaller true
    one under the stance feet divided by ``pyramid_divisor``. The target reference follows the speed ``profile``
    and the surface (:func:`plant.gait_fast.target_reference`).
    """
    logf[row, L_T] = t
    for i in range(4):
        logf[row, L_SLID + i] = x[I_SLID + i]
    for k in range(3):
        logf[row, L_P + k] = x[I_POS + k]
        logf[row, L_V + k] = x[I_VEL + k]
        logf[row, L_W + k] = x[I_OMEGA + k]
        if noisy:
            obs[O_XP + k] = x[I_POS + k] + noise[k]
            obs[O_XP + 3 + k] = x[I_VEL + k] + noise[3 + k]
        else:
            obs[O_XP + k] = x[I_POS + k]
            obs[O_XP + 3 + k] = x[I_VEL + k]
        logf[row, L_PUSH + k] = body[params_fast.B_FORCE + k]
    for k in range(6):
        logf[row, L_OBS + k] = obs[O_XP + k]
    logf[row, L_MASS] = body[params_fast.B_MASS]
    roll, pitch, yaw = gf.euler_zyx(x)
    logf[row, L_RPY] = roll
    logf[row, L_RPY + 1] = pitch
    logf[row, L_RPY + 2] = yaw
    walking = phase >= 0
    xr = np.empty(6)
    rate = np.empty(6)
    gf.target_reference(t, walking, p_ref0, z_ref, profile, ground[params_fast.G_SIN], ground[params_fast.G_COS], xr,
                        rate)
    for k in range(6):
        logf[row, L_XR + k] = xr[k]
        obs[O_XR + k] = xr[k]
        obs[O_RATE + k] = rate[k]
    for i in range(4):
        for k in range(3):
            logf[row, L_FOOT + 3 * i + k] = pos[i, k]
    if walking:
        pair = phase % 2
        f1 = 0 if pair == 0 else 1
        f2 = 3 if pair == 0 else 2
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
        mu = (mu1 if mu1 < mu2 else mu2) / pyramid_divisor if under_feet else model_mu
        obs[O_MU] = mu
        logf[row, L_MU_MODEL] = mu
        # schedule: end times of this phase and the next ones, their stance feet
        t_end = sched_t0 + (phase + 1) * step_time
        for j in range(4):
            obs[O_TIMES + j] = t_end + j * step_time
        for k in range(3):
            obs[O_SFEET + k] = pos[f1, k]
            obs[O_SFEET + 3 + k] = pos[f2, k]
        for j in range(1, 4):
            # planned touchdown points: the controller's placement rule, evaluated now, for the
            # touchdown time of phase + j (for j = 1 exactly the swing feet's current targets)
            pj = (phase + j) % 2
            g1 = 0 if pj == 0 else 1
            g2 = 3 if pj == 0 else 2
            t_td = t_end + (j - 1) * step_time
            a1 = gf.touchdown_target(x, cs, body, prm, g1, t, t_td)
            a2 = gf.touchdown_target(x, cs, body, prm, g2, t, t_td)
            for k in range(3):
                obs[O_SFEET + 6 * j + k] = a1[k]
                obs[O_SFEET + 6 * j + 3 + k] = a2[k]
    else:
        for k in range(6):
            logf[row, L_FEET + k] = np.nan
        for k in range(2):
            logf[row, L_SLIP + k] = np.nan
            logf[row, L_SLIDING + k] = 0.0
            logf[row, L_SLSPEED + k] = np.nan
            logf[row, L_MU + k] = np.nan
            logf[row, L_PATCH + k] = -1.0
        logf[row, L_MU_MODEL] = np.nan
        obs[O_MU] = model_mu


def _make_context(sc: Scenario, body: np.ndarray, ground: np.ndarray, prm: np.ndarray, p_ref0: np.ndarray,
                  stand_rows: int, steps_per_phase: int, n_rows: int, profile: np.ndarray,
                  noise: np.ndarray | None) -> np.ndarray:
    """The run context :data:`CONTEXT` of scenario ``sc`` (scratch fields zero), followed by the sensor noise of
    every control step (``noise`` (n_rows, 12), when ``[sensing]`` is on)."""
    ctx = CONTEXT.pack({
        "physics_dt_s": sc.physics_dt_s, "control_dt_s": sc.control_dt_s,
        "stand_time_s": sc.gait.stand_time_s, "step_time_s": sc.gait.step_time_s,
        "target_height_m": sc.target_height_m, "p_ref0_m": p_ref0,
        "min_height_m": sc.min_height_m, "max_height_m": sc.max_height_m, "max_tilt_rad": math.radians(sc.max_tilt_deg),
        "control_period_steps": sc.control_period_steps, "stand_rows": stand_rows, "rows_per_phase": steps_per_phase,
        "n_rows": n_rows, "body": body, "ground": ground, "gait": prm, "speed_profile": profile,
        "model_mu_s": sc.model_mu, "pyramid_divisor": sc.pyramid_divisor,
        "under_feet": 1.0 if sc.model.under_feet else 0.0, "noisy": 0.0 if noise is None else 1.0,
    })
    return ctx if noise is None else np.concatenate([ctx, np.ravel(noise)])


@njit(cache=True)
def _phase_of(row, ctx):
    """Phase index of control row ``row`` (-1 standing)."""
    stand = int(ctx[X_STAND])
    if row < stand:
        return -1
    return (row - stand) // int(ctx[X_SPP])


@njit(cache=True)
def _noise_of(row, ctx):
    """The sensor noise (12,) of control row ``row`` (a view; without ``[sensing]`` a scratch stand-in the
    kernels do not read)."""
    if ctx[X_NOISY] > 0.0:
        return ctx[X_NOISE + NOISE_SIZE * row:X_NOISE + NOISE_SIZE * (row + 1)]
    return ctx[X_SENSED:X_SENSED + NOISE_SIZE]


@njit(cache=True)
def _observe_row(x, cs, row, ctx, logf, obs):
    """:func:`_observe_into` for control row ``row`` (time and phase from the run context)."""
    _observe_into(x, cs, row, ctx, logf, obs)


@njit(cache=True)
def _height_above_ground(x, ground):
    """Body CoM height above the surface below it [m] (world z on level ground)."""
    z = x[I_POS + 2]
    if ground[params_fast.G_SIN] == 0.0:
        return z
    return z - x[I_POS] * (ground[params_fast.G_SIN] / ground[params_fast.G_COS])


@njit(cache=True)
def _step(x, cs, a, row, ctx, logf, obs_next):
    """One control step after the command: advance, fall check, phase switch and observation of row + 1.

    Returns ``(physics steps taken, fell)``; when the run goes on, log row ``row + 1`` and the
    observation buffer ``obs_next`` are filled for the next control step. (The plant-stepping seam:
    ``bench.loop.mujoco`` gives the MuJoCo plant's step with the same signature.)
    """
    dt_c = ctx[X_DTC]
    body = ctx[X_BODY:X_BODY_END]
    prm = ctx[X_PRM:X_PRM_END]
    work = ctx[X_WORK:X_WORK_END].reshape(integrate_fast.WORK_ROWS, STATE_SIZE)
    n = gf.advance(x, cs, a, row * dt_c, ctx[X_DT], int(ctx[X_NSUB]), body, ctx[X_GROUND:X_GROUND_END], prm, work,
                   ctx[X_ULEG:X_ULEG_END])
    if _fell_or_switch(x, cs, row, ctx):
        return n, True
    if row + 1 < int(ctx[X_NROWS]):
        _observe_row(x, cs, row + 1, ctx, logf, obs_next)
    return n, False


@njit(cache=True)
def _fell_or_switch(x, cs, row, ctx):
    """After control step ``row``: True if the state left the bounds (non-finite, height, tilt); else, if row + 1
    starts a phase, the gait switches phase (:func:`plant.gait_fast.switch_phase`) and False."""
    for j in range(STATE_SIZE):
        if not math.isfinite(x[j]):
            return True
    ground = ctx[X_GROUND:X_GROUND_END]
    z = _height_above_ground(x, ground)
    if z < ctx[X_MINH] or z > ctx[X_MAXH]:
        return True
    roll, pitch, yaw = gf.euler_zyx(x)
    if abs(roll) > ctx[X_TILT] or abs(pitch) > ctx[X_TILT]:
        return True
    nxt = row + 1
    if nxt < int(ctx[X_NROWS]):
        stand = int(ctx[X_STAND])
        if nxt >= stand and (nxt - stand) % int(ctx[X_SPP]) == 0:
            phase = _phase_of(nxt, ctx)
            mask = np.zeros(4)
            if phase % 2 == 0:
                mask[0] = 1.0
                mask[3] = 1.0
            else:
                mask[1] = 1.0
                mask[2] = 1.0
            t = nxt * ctx[X_DTC]
            # the placement's reference velocity: the target's at the switch
            xr = np.empty(6)
            rate = np.empty(6)
            gf.target_reference(t, True, ctx[X_P0:X_P0 + 3], ctx[X_ZREF], ctx[X_PROFILE:X_PROFILE_END],
                                ground[params_fast.G_SIN], ground[params_fast.G_COS], xr, rate)
            cs[gf.C_VREF] = xr[3]
            cs[gf.C_VREF + 1] = xr[4]
            cs[gf.C_VREF + 2] = xr[5]
            gf.switch_phase(x, cs, mask, t, t + ctx[X_STEP], ctx[X_BODY:X_BODY_END], ctx[X_PRM:X_PRM_END])
            if ctx[X_NOISY] > 0.0:  # the attitude reference restarts where the noisy attitude sensor says
                sensed = ctx[X_SENSED:X_SENSED_END]
                gf.sense_into(x, _noise_of(nxt, ctx), sensed)
                gf.reset_attitude_reference(sensed, cs)
    return False


# ---------------------------------------------------------------- the plant-stepping seam
@dataclass
class PlantLoop:
    """One run's plant as the closed loop sees it.

    Attributes
    ----------
    backend : str
        ``"hrom"`` or ``"mujoco"``.
    x : ndarray (STATE_SIZE,)
        The state in the HROM layout, updated in place by ``step``.
    step : callable
        ``step(x, cs, a, row, ctx, logf, obs_next) -> (physics steps taken, fell)`` (:func:`_step`).
    observe : callable
        ``observe(x, cs, row, ctx, logf, obs)``: log row ``row``'s plant part and the observation (:func:`_observe_row`).
    plant : object
        The plant object (:class:`plant.hrom.HROM` or :class:`plant.mujoco.MujocoPlant`).
    """

    backend: str
    x: np.ndarray
    step: Callable
    observe: Callable
    plant: object


def initial_state(plant: HROM, sc: Scenario) -> np.ndarray:
    """The run's initial state (HROM layout): the standing pose (:meth:`plant.hrom.HROM.standing_state`) and,
    with ``initial.com_offset_m``, the body displaced by that offset while the feet (and their stick-slip
    anchors) stay where they stand, the legs re-solved by inverse kinematics. The reference starts at the
    undisplaced CoM (:func:`run`), so the controller starts with the offset as its error. A zero offset leaves
    the standing state untouched (bit for bit)."""
    x = plant.standing_state(sc.initial_height_m, preload=sc.preload)
    offset = np.asarray(sc.initial_com_offset_m, dtype=float)
    if np.any(offset != 0.0):
        feet = plant.foot_positions(x)
        x[POSITION] = x[POSITION] + offset
        q_legs, _ = plant.leg_ik(feet - x[POSITION])  # R_B = I at the standing pose: world offsets = body frame
        x[Q_LEGS] = q_legs
    return x


def _hrom_loop(sc: Scenario) -> PlantLoop:
    """The stick-slip HROM at the scenario's initial state (:func:`initial_state`), stepped by :func:`_step`."""
    hrom = HROM(sc.husky, sc.ground, backend="fast")
    return PlantLoop("hrom", initial_state(hrom, sc), _step, _observe_row, hrom)


PLANT_LOOPS: dict[str, Callable[[Scenario], PlantLoop]] = {"hrom": _hrom_loop}
"""The plant-stepping seam: ``[plant] backend`` -> a factory of the run's :class:`PlantLoop`. The MuJoCo plant
(``"mujoco"``) is registered by :mod:`bench.loop.mujoco`, which builds on this module's kernels."""


def make_plant_loop(sc: Scenario) -> PlantLoop:
    """The plant of scenario ``sc`` (``sc.plant_backend``), at the scenario's initial state."""
    factory = PLANT_LOOPS.get(sc.plant_backend)
    if factory is None:
        raise UnknownNameError("plant.backend", sc.plant_backend, sorted(PLANT_LOOPS))
    return factory(sc)


def _fall_reason(x: np.ndarray, sc: Scenario) -> str:
    """'' if the state is within the scenario's bounds, else why not."""
    if not np.all(np.isfinite(x)):
        return "non-finite state"
    z = x[I_POS + 2] - float(sc.ground.surface_height_m(x[I_POS]))
    if z < sc.min_height_m:
        return f"body height {z:.3f} m below {sc.min_height_m} m"
    if z > sc.max_height_m:
        return f"body height {z:.3f} m above {sc.max_height_m} m"
    roll, pitch, _ = gf.euler_zyx(x)
    limit = math.radians(sc.max_tilt_deg)
    if abs(roll) > limit or abs(pitch) > limit:
        return f"tilt (roll {math.degrees(roll):.1f}, pitch {math.degrees(pitch):.1f} deg) beyond {sc.max_tilt_deg} deg"
    return ""


def _make_enforcer(enforcer: Any, options: Mapping[str, Any] | None) -> tuple[Enforcer, str]:
    """The enforcer to run and its label: a ``NAME`` / ``NAME:SOLVER`` label (:func:`bench.loop.enforcers.spec_for`)
    with ``options`` is built (labelled as given); an instance is passed through (labelled by its ``name``)."""
    if isinstance(enforcer, str):
        spec = spec_for(enforcer, options)
        return spec.make(), spec.label
    if options:
        raise InputError("enforcer_options", dict(options), "no options when an Enforcer instance is given")
    if not (callable(getattr(enforcer, "command", None)) and callable(getattr(enforcer, "reset", None))):
        raise InputError("enforcer", enforcer, "an enforcer name or an object with reset(obs) and command(obs)")
    return enforcer, str(getattr(enforcer, "name", type(enforcer).__name__))


# ---------------------------------------------------------------- the loop
def run(scenario: "str | Scenario", enforcer: "str | Enforcer" = "none", *,
        enforcer_options: Mapping[str, Any] | None = None, record_observations: bool = False,
        **overrides: Any) -> Result:
    """Run one closed loop.

    Parameters
    ----------
    scenario : str, path or Scenario
        A shipped scenario's name (``"paper"``), a TOML path, or a :class:`Scenario`.
    enforcer : str or Enforcer
        A registered name, optionally with a solver (``"qp:gi_numba"`` is ``governors.make("qp",
        solver="gi_numba")``, as on the command line; :mod:`bench.loop.enforcers`), or an instance.
    enforcer_options : mapping, optional
        Keyword options for ``governors.make`` (only with a name).
    record_observations : bool
        Keep every observation given to the enforcer in :attr:`Result.observations`.
    **overrides
        Dotted scenario keys, e.g. ``**{"ground.mu_s": 0.3}``.

    Returns
    -------
    Result
    """
    sc = load_scenario(scenario).with_overrides(overrides)
    enf, name = _make_enforcer(enforcer, enforcer_options)

    body, ground = params_fast.pack_params(sc.husky, sc.ground)
    prm = sc.gait.pack(sc.ground.slope_deg)
    loop = make_plant_loop(sc)  # the plant-stepping seam: the HROM (default) or MuJoCo
    x = loop.x
    cs = np.zeros(gf.N_CS)
    schedule = TrotSchedule(sc.gait.step_time_s, sc.gait.stand_time_s, sc.n_steps)
    dt_c = sc.control_dt_s
    n_rows = int(round(schedule.end_time_s / dt_c))
    steps_per_phase = int(round(sc.gait.step_time_s / dt_c))
    stand_rows = int(round(sc.gait.stand_time_s / dt_c))
    K = np.array(sc.K, dtype=float)
    # what the enforcers believe ([model]: the mass; mu_s per control step in the observation, the TIP rows'
    # face coefficient, [model] pyramid, pyramid_faces: the faces' normals); the plant's own are sc.husky and sc.ground
    mass, u_min = sc.model.mass_kg, sc.u_min_N
    faces = sc.friction_faces
    p_ref0 = x[POSITION] - sc.initial_com_offset_m  # the undisplaced standing CoM (initial_state)
    z_ref = sc.target_height_m
    x_stand = np.array([p_ref0[0], p_ref0[1], z_ref, 0.0, 0.0, 0.0])
    K_ro = K.copy()
    K_ro.setflags(write=False)
    normal = sc.ground.surface_normal
    normal.setflags(write=False)
    changes = [(e.t_s, e.speed_mps, e.duration_s) for e in sc.events if e.kind == "speed"]
    profile = gf.pack_speed_profile(speed_breakpoints(sc.speed_mps, sc.gait.stand_time_s, changes))
    noise = sc.sensing.draw(n_rows) if sc.sensing.active else None
    # what stays constant while walking is passed as constants (a view and a float() cost ~0.2 us per step):
    # the coefficient without "under_feet", the reference's rate without a speed change
    mu_fixed = None if sc.model.under_feet else float(sc.model_mu)
    rate_fixed = None
    if not changes:
        c, s = math.cos(sc.ground.slope_rad), math.sin(sc.ground.slope_rad)
        rate_fixed = np.array([sc.speed_mps * c, 0.0, sc.speed_mps * s, 0.0, 0.0, 0.0]) if s != 0.0 else \
            np.array([sc.speed_mps, 0.0, 0.0, 0.0, 0.0, 0.0])
        rate_fixed.setflags(write=False)

    logf = np.full((n_rows, N_LOGF), np.nan)
    a_log = np.full((n_rows, 3), np.nan)
    xw_log = np.full((n_rows, 6), np.nan)
    pred_log = np.full((n_rows, 6), np.nan)
    pair_log = np.full(n_rows, -1, dtype=np.int8)
    ns_log = np.zeros(n_rows, dtype=np.int64)
    status_log = ["ok"] * n_rows
    iter_log = np.zeros(n_rows, dtype=np.int32)
    stime_log = np.full(n_rows, np.nan)
    fb_log = np.zeros(n_rows, dtype=bool)
    observations: list | None = [] if record_observations else None
    obs_scratch = np.empty(N_OBS)
    t_walk = schedule.stand_time_s
    perf = time.perf_counter_ns
    command = enf.command

    ctx = _make_context(sc, body, ground, prm, p_ref0, stand_rows, steps_per_phase, n_rows, profile, noise)
    ctx_body = ctx[X_BODY:X_BODY_END]  # a view: the events change the plant's truth in place
    actions = _event_actions(sc, dt_c, n_rows)
    action_rows = sorted(actions)
    next_action = action_rows[0] if action_rows else -1
    action_index = 0
    schedule_pairs = tuple(tuple(_PAIR_TUPLES[(j + p) % 2] for j in range(N_SCHEDULE)) for p in range(2))
    # phase of every row, as plain ints for the Python loop
    row_phase = [-1] * min(stand_rows, n_rows) + [(r - stand_rows) // steps_per_phase for r in range(stand_rows, n_rows)]
    pair_log[:] = [p if p < 0 else p % 2 for p in row_phase]

    # compile (or load) the kernels before the clock starts, on scratch copies
    warm = ctx.copy()
    warm[X_NROWS] = 0
    warm[X_NSUB] = 0
    loop.step(x.copy(), cs.copy(), np.zeros(3), 0, warm, logf, obs_scratch)
    loop.observe(x, cs, 0, ctx, logf, obs_scratch)

    gf.switch_phase(x, cs, np.ones(4), 0.0, t_walk, body, prm)
    cs[gf.C_VREF:gf.C_VREF + 3] = 0.0
    fell, fell_reason, fell_time = False, "", float("nan")
    n_done = 0
    physics_steps = 0
    step = loop.step
    wall_start = time.perf_counter()
    buf = np.empty(N_OBS)
    loop.observe(x, cs, 0, ctx, logf, buf)
    for row in range(n_rows):
        if row == next_action:  # an event starts or ends before this control step's physics
            for apply in actions[row]:
                apply(ctx_body, logf, row)
            action_index += 1
            next_action = action_rows[action_index] if action_index < len(action_rows) else -1
        phase = row_phase[row]
        if phase < 0:
            a = K @ (x_stand - buf[O_XP:O_XP + 6])
        else:
            pairs = schedule_pairs[phase % 2]
            obs = Observation(
                time_s=row * dt_c, x_p=buf[O_XP:O_XP + 6], x_r=buf[O_XR:O_XR + 6],
                x_r_rate=buf[O_RATE:O_RATE + 6] if rate_fixed is None else rate_fixed,
                stance_pair=pairs[0], stance_feet=buf[O_FEET:O_FEET + 6].reshape(2, 3), K=K_ro, mass=mass,
                mu_s=float(buf[O_MU]) if mu_fixed is None else mu_fixed, u_min=u_min, dt=dt_c, schedule_times_s=buf[O_TIMES:O_TIMES + N_SCHEDULE],
                schedule_pairs=pairs, schedule_feet=buf[O_SFEET:O_SFEET + 6 * N_SCHEDULE].reshape(N_SCHEDULE, 2, 3),
                friction_faces=faces, surface_normal=normal,
            )
            if row == stand_rows:
                enf.reset(obs)
            start = perf()
            cmd = command(obs)
            ns_log[row] = perf() - start
            if observations is not None:
                observations.append(obs)
            a = cmd.a
            if cmd.x_w is not None:
                xw_log[row] = cmd.x_w
            if cmd.grf is not None:
                pred_log[row] = np.ravel(cmd.grf)
            status_log[row] = cmd.status
            iter_log[row] = cmd.iterations
            stime_log[row] = cmd.solver_time_us
            fb_log[row] = cmd.fallback
        if type(a) is not np.ndarray or a.dtype != np.float64 or a.shape != (3,):
            a = np.asarray(a, dtype=np.float64).reshape(3)
        a_log[row] = a
        buf = np.empty(N_OBS)
        taken, out = step(x, cs, a, row, ctx, logf, buf)
        physics_steps += taken
        n_done = row + 1
        if out:
            fell, fell_reason, fell_time = True, _fall_reason(x, sc), (row + 1) * dt_c
            break
    wall = time.perf_counter() - wall_start

    log = _build_log(n_done, logf, a_log, xw_log, pred_log, pair_log, ns_log, status_log, iter_log, stime_log,
                     fb_log, K, mass, u_min, sc, faces)
    summary = metrics.summarize(log, sc, fell, wall_time_s=wall, physics_steps=physics_steps,
                                fell_time_s=fell_time, fell_reason=fell_reason)
    return Result(log=log, summary=summary, scenario=sc, enforcer_name=name, observations=observations,
                  wall_time_s=wall)


def _event_actions(sc: Scenario, dt_c: float, n_rows: int) -> dict[int, list]:
    """What the loop does at which control step: ``{row: [apply(ctx_body, logf, row), ...]}``.

    A push sets the net external force on the CoM from its start row to its end row (``duration_s`` in whole
    control steps; pushes may overlap); a payload sets the plant's body mass (the inertia scaled) at its start
    row. Each action also corrects that row's logged value (the row was observed before the change, which acts
    over the row's physics steps). Speed changes need nothing here: they are in the reference's speed profile.
    """
    actions: dict[int, list] = {}
    pushes = [e for e in sc.events if e.kind == "push"]
    edges = sorted({ev.start_row(e, dt_c) for e in pushes} | {ev.end_row(e, dt_c) for e in pushes})
    for row in edges:
        if row >= n_rows:
            continue
        force = np.zeros(3)
        for e in pushes:
            if ev.start_row(e, dt_c) <= row < ev.end_row(e, dt_c):
                force += np.asarray(e.force_N)

        def set_force(ctx_body, logf, r, f=force):
            params_fast.set_external_force(ctx_body, f)
            logf[r, L_PUSH:L_PUSH + 3] = f
        actions.setdefault(row, []).append(set_force)
    mass = sc.husky.mass
    for e in sc.events:
        if e.kind != "payload":
            continue
        mass += e.mass_kg
        row = ev.start_row(e, dt_c)
        if row >= n_rows:
            continue

        def set_mass(ctx_body, logf, r, m=mass):
            params_fast.set_body_mass(ctx_body, sc.husky, m)
            logf[r, L_MASS] = m
        actions.setdefault(row, []).append(set_mass)
    return actions


# ---------------------------------------------------------------- post-processing (vectorised)
def tip_acceleration_rows(p_com: np.ndarray, feet: np.ndarray, mass: float, mu_s: float,
                          u_min: float) -> tuple[np.ndarray, np.ndarray]:
    """Deprecated: :func:`governors.tip_fast.acceleration_rows` per support (the log's ``h`` rows come from
    :func:`governors.tip_fast.constraint_values_batch`). ``J_a`` (n, 10, 3), ``d_a`` (n, 10); NaN where
    the feet coincide."""
    warnings.warn("bench.loop.run.tip_acceleration_rows is deprecated: use governors.tip_fast.acceleration_rows",
                  DeprecationWarning, stacklevel=2)
    J_a, d_a, M = np.full((len(p_com), 10, 3), np.nan), np.full((len(p_com), 10), np.nan), np.empty((6, 3))
    for n in range(len(p_com)):
        tip_fast.acceleration_rows(p_com[n], feet[n], mass, mu_s, mu_s, u_min, tip.DEFAULT_FACES, M, J_a[n], d_a[n])
    return J_a, d_a


def _build_log(n, logf, a_log, xw_log, pred_log, pair_log, ns_log, status_log, iter_log, stime_log, fb_log,
               K, mass, u_min, sc: Scenario, faces=tip.DEFAULT_FACES) -> pd.DataFrame:
    """The log DataFrame: ``h_r``, ``h_w`` from the TIP rows of the pyramid ``faces`` (in the surface's frame), each
    row with the face coefficient the enforcer was given; the actual violation against the true friction under
    the feet (they differ with ``[model] pyramid = "inner"``). The per-row ``h`` columns are the paper
    pyramid's 10; another pyramid's rows fill only ``h_r_min``, ``h_w_min`` (the per-row columns are NaN)."""
    f = logf[:n]
    a = a_log[:n]
    walking = pair_log[:n] >= 0
    frame = np.ascontiguousarray(sc.ground.surface_frame)
    rows_h = tip.n_rows(faces)  # the model's rows: 10 for the paper's pyramid (the log's per-row columns)
    h_r = np.full((n, rows_h), np.nan)
    h_w = np.full((n, rows_h), np.nan)
    ratio = np.full((n, 2), np.nan)
    viol = np.full((n, 2), np.nan)
    if walking.any():
        idx = np.flatnonzero(walking)
        feet = f[idx, LOG_ROW.slice("stance_feet")].reshape(-1, 2, 3)
        x_p = f[idx, LOG_ROW.slice("obs")]  # what the enforcer observed: the model's view
        p = np.ascontiguousarray(x_p[:, :3])
        a_r = (f[idx, LOG_ROW.slice("xr")] - x_p) @ K.T
        mu_model = np.ascontiguousarray(f[idx, L_MU_MODEL])
        out = np.empty((len(idx), rows_h))
        # the TIP model's constraint values of both accelerations (governors.tip_fast, same for every enforcer), each
        # row with the coefficient the enforcer was given, in the surface's frame
        constraint_values_rows(p, feet, np.ascontiguousarray(a_r), mass, mu_model, u_min, faces, frame, out)
        h_r[idx] = out
        constraint_values_rows(p, feet, np.ascontiguousarray(a[idx]), mass, mu_model, u_min, faces, frame, out)
        h_w[idx] = out
        # actual GRF of the stance feet, front foot first, in the surface frame, against the true friction under them
        grf = f[idx, LOG_ROW.slice("grf")].reshape(-1, 4, 3)
        if not sc.ground.level:
            grf = grf @ frame.T
        pairs = pair_log[:n][idx]
        first, second = _PAIRS[pairs, 0], _PAIRS[pairs, 1]
        rows = np.arange(len(idx))
        for j, leg in enumerate((first, second)):
            u = grf[rows, leg]
            mu_true = f[idx, L_MU + j]
            tangential = np.maximum(np.abs(u[:, 0]), np.abs(u[:, 1]))
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio[idx, j] = np.where(u[:, 2] > 0.0, tangential / u[:, 2], np.nan)
            viol[idx, j] = np.maximum(0.0, np.maximum(tangential - mu_true * u[:, 2], u_min - u[:, 2]))
    with np.errstate(all="ignore"):
        h_r_min = np.where(walking, np.min(h_r, axis=1), np.nan)
        h_w_min = np.where(walking, np.min(h_w, axis=1), np.nan)
    if rows_h != tip.N_ROWS:  # the log keeps the paper pyramid's 10 per-row columns: another pyramid logs its minima
        h_r = np.full((n, tip.N_ROWS), np.nan)
        h_w = np.full((n, tip.N_ROWS), np.nan)
    # every schema group (bench/analysis/schema.py) once: those of the float row, then the others
    groups: dict[str, Any] = {g: f[:, LOG_ROW.slice(g)] for g in LOG_ROW.names if g in GROUPS}
    groups.update({
        "stance_pair": pair_log[:n], "xw": xw_log[:n], "a": a, "grf_pred": pred_log[:n], "h_r": h_r, "h_w": h_w,
        "h_r_min": h_r_min, "h_w_min": h_w_min, "friction_ratio": ratio, "violation": viol,
        "compute_ns": ns_log[:n], "solver_status": pd.array(status_log[:n], dtype="string"),
        "solver_iterations": iter_log[:n], "solver_time_us": stime_log[:n], "fallback": fb_log[:n],
        "event": ev.event_column(sc.events, len(logf), float(sc.control_dt_s))[:n],
    })
    if set(groups) != set(GROUPS):
        raise LogSchemaError(f"log groups filled {sorted(groups)} differ from the schema's {sorted(GROUPS)}")
    cols: dict[str, Any] = {}
    for group, values in groups.items():
        names = group_columns(group)
        for k, name in enumerate(names):
            column = values if len(names) == 1 and np.ndim(values) == 1 else values[:, k]
            if DTYPES[name] == "bool" and column.dtype.kind == "f":  # flags of the float row: 1.0 / 0.0
                column = column > 0.0
            cols[name] = column
    df = pd.DataFrame(cols, columns=list(COLUMN_NAMES))
    df = df.astype(DTYPES)
    check_log(df)
    return df
