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

from governors.base import Enforcer, Observation
from governors import tip, tip_fast
from governors.tip_fast import constraint_values_batch
from plant import fast as pf
from plant import gait_fast as gf
from plant.exceptions import InputError, UnknownNameError
from plant.gait import TrotSchedule
from plant.hrom import HROM
from plant.state import I_OMEGA, I_POS, I_SLID, I_VEL, INPUT_SIZE, POSITION, STATE_SIZE, TROT_PAIRS

from . import metrics
from .enforcers import spec_for
from .layout import Layout
from .scenario import Scenario, load_scenario
from .schema import COLUMN_NAMES, DTYPES, GROUPS, LogSchemaError, check_log, group_columns, group_size

N_SCHEDULE = 4
"""Phases in the observation's schedule: the current one and the next three."""

# ---------------------------------------------------------------- buffer layouts (declared once)
# The float part of a log row, written by _observe_into: schema groups (bench/schema.py, sized from it;
# "foot" holds all four feet) and the stance pair's foot positions (the TIP rows are computed from them
# after the loop; not a log group of their own, the log has them in "foot").
_ROW_GROUPS_BEFORE_FEET = ("time", "p", "v", "attitude", "w", "xr", "grf", "foot")
_ROW_GROUPS_AFTER_FEET = ("slip", "sliding", "sliding_speed", "slid")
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
N_LOGF = LOG_ROW.size

OBSERVATION = Layout([("x_p", 6), ("x_r", 6), ("stance_feet", 6), ("schedule_times_s", N_SCHEDULE),
                      ("schedule_feet", 6 * N_SCHEDULE)])
"""The observation buffer ``obs`` _observe_into fills; the :class:`Observation` fields are views of it."""
O_XP = OBSERVATION.offset("x_p")
O_XR = OBSERVATION.offset("x_r")
O_FEET = OBSERVATION.offset("stance_feet")
O_TIMES = OBSERVATION.offset("schedule_times_s")
O_SFEET = OBSERVATION.offset("schedule_feet")
N_OBS = OBSERVATION.size

# The run context: one float64 array holding every constant of the run and the kernels' scratch, so
# that the per-control-step compiled call takes few arguments (numba's dispatch cost grows with them).
# Integers (counts of steps and rows) are stored as floats, exactly (they are far below 2**53); a
# structured dtype would name them as integers but costs about 0.1 us per control step more.
CONTEXT = Layout([
    ("physics_dt_s", 1), ("control_dt_s", 1), ("stand_time_s", 1), ("step_time_s", 1), ("speed_mps", 1),
    ("target_height_m", 1), ("p_ref0_m", 3), ("min_height_m", 1), ("max_height_m", 1), ("max_tilt_rad", 1),
    ("control_period_steps", 1), ("stand_rows", 1), ("rows_per_phase", 1), ("n_rows", 1),  # integers
    ("body", pf.BODY_SIZE), ("ground", pf.GROUND_SIZE), ("gait", gf.N_PRM),
    ("rk4_work", pf.WORK_ROWS * STATE_SIZE),  # (pf.WORK_ROWS, STATE_SIZE) RK4 scratch
    ("u_leg", INPUT_SIZE),  # joint accelerations, scratch
])
"""The run context ``ctx`` (:func:`_make_context`)."""
X_DT = CONTEXT.offset("physics_dt_s")
X_DTC = CONTEXT.offset("control_dt_s")
X_TWALK = CONTEXT.offset("stand_time_s")
X_STEP = CONTEXT.offset("step_time_s")
X_SPEED = CONTEXT.offset("speed_mps")
X_ZREF = CONTEXT.offset("target_height_m")
X_P0 = CONTEXT.offset("p_ref0_m")
X_MINH = CONTEXT.offset("min_height_m")
X_MAXH = CONTEXT.offset("max_height_m")
X_TILT = CONTEXT.offset("max_tilt_rad")
X_NSUB = CONTEXT.offset("control_period_steps")
X_STAND = CONTEXT.offset("stand_rows")
X_SPP = CONTEXT.offset("rows_per_phase")
X_NROWS = CONTEXT.offset("n_rows")
X_BODY, X_BODY_END = CONTEXT.offset("body"), CONTEXT.end("body")
X_GROUND, X_GROUND_END = CONTEXT.offset("ground"), CONTEXT.end("ground")
X_PRM, X_PRM_END = CONTEXT.offset("gait"), CONTEXT.end("gait")
X_WORK, X_WORK_END = CONTEXT.offset("rk4_work"), CONTEXT.end("rk4_work")
X_ULEG, X_ULEG_END = CONTEXT.offset("u_leg"), CONTEXT.end("u_leg")

_PAIRS = np.array(TROT_PAIRS, dtype=np.int64)
_PAIR_TUPLES = (tuple(TROT_PAIRS[0]), tuple(TROT_PAIRS[1]))


@dataclass(frozen=True)
class Result:
    """Outcome of one closed-loop run.

    Attributes
    ----------
    log : pandas.DataFrame
        One row per control step, columns and dtypes of :mod:`bench.schema`.
    summary : dict
        :func:`bench.metrics.summarize` of the log (walking phase).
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
def _observe_into(x, cs, t, phase, sched_t0, step_time, p_ref0, speed, z_ref, body, ground, prm,
                  logf, row, obs):
    """Fill log row ``row`` of ``logf`` and the observation buffer ``obs`` for the state ``x`` at time ``t``
    (the HROM: feet and contact forces from :func:`plant.fast.foot_states`)."""
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    grf = np.empty((4, 3))
    sliding = np.empty(4)
    pf.foot_states(x, body, ground, pos, vel, grf, sliding)
    _observe_feet_into(x, cs, t, phase, sched_t0, step_time, p_ref0, speed, z_ref, body, prm, pos, vel, logf, row, obs)
    _log_contacts(phase, grf, sliding, logf, row)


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
def _observe_feet_into(x, cs, t, phase, sched_t0, step_time, p_ref0, speed, z_ref, body, prm, pos, vel,
                       logf, row, obs):
    """:func:`_observe_into` for given foot positions and velocities ``pos``, ``vel`` (4, 3), except the
    contact columns (GRF, sliding flags and speeds: :func:`_log_contacts`), whichever plant computed them."""
    logf[row, L_T] = t
    for i in range(4):
        logf[row, L_SLID + i] = x[I_SLID + i]
    for k in range(3):
        logf[row, L_P + k] = x[I_POS + k]
        logf[row, L_V + k] = x[I_VEL + k]
        logf[row, L_W + k] = x[I_OMEGA + k]
        obs[O_XP + k] = x[I_POS + k]
        obs[O_XP + 3 + k] = x[I_VEL + k]
    roll, pitch, yaw = gf.euler_zyx(x)
    logf[row, L_RPY] = roll
    logf[row, L_RPY + 1] = pitch
    logf[row, L_RPY + 2] = yaw
    walking = phase >= 0
    tw = max(0.0, t - sched_t0)
    xr = np.empty(6)
    xr[0] = p_ref0[0] + (speed * tw if walking else 0.0)
    xr[1] = p_ref0[1]
    xr[2] = z_ref
    xr[3] = speed if walking else 0.0
    xr[4] = 0.0
    xr[5] = 0.0
    for k in range(6):
        logf[row, L_XR + k] = xr[k]
        obs[O_XR + k] = xr[k]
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


def _make_context(sc: Scenario, body: np.ndarray, ground: np.ndarray, prm: np.ndarray, p_ref0: np.ndarray,
                  stand_rows: int, steps_per_phase: int, n_rows: int) -> np.ndarray:
    """The run context :data:`CONTEXT` of scenario ``sc`` (scratch fields zero)."""
    return CONTEXT.pack({
        "physics_dt_s": sc.physics_dt_s, "control_dt_s": sc.control_dt_s,
        "stand_time_s": sc.gait.stand_time_s, "step_time_s": sc.gait.step_time_s,
        "speed_mps": sc.speed_mps, "target_height_m": sc.target_height_m, "p_ref0_m": p_ref0,
        "min_height_m": sc.min_height_m, "max_height_m": sc.max_height_m, "max_tilt_rad": math.radians(sc.max_tilt_deg),
        "control_period_steps": sc.control_period_steps, "stand_rows": stand_rows, "rows_per_phase": steps_per_phase,
        "n_rows": n_rows, "body": body, "ground": ground, "gait": prm,
    })


@njit(cache=True)
def _phase_of(row, ctx):
    """Phase index of control row ``row`` (-1 standing)."""
    stand = int(ctx[X_STAND])
    if row < stand:
        return -1
    return (row - stand) // int(ctx[X_SPP])


@njit(cache=True)
def _observe_row(x, cs, row, ctx, logf, obs):
    """:func:`_observe_into` for control row ``row`` (time and phase from the run context)."""
    _observe_into(x, cs, row * ctx[X_DTC], _phase_of(row, ctx), ctx[X_TWALK], ctx[X_STEP], ctx[X_P0:X_P0 + 3],
                  ctx[X_SPEED], ctx[X_ZREF], ctx[X_BODY:X_BODY_END], ctx[X_GROUND:X_GROUND_END], ctx[X_PRM:X_PRM_END],
                  logf, row, obs)


@njit(cache=True)
def _step(x, cs, a, row, ctx, logf, obs_next):
    """One control step after the command: advance, fall check, phase switch and observation of row + 1.

    Returns ``(physics steps taken, fell)``; when the run goes on, log row ``row + 1`` and the
    observation buffer ``obs_next`` are filled for the next control step. (The plant-stepping seam:
    ``bench.plant_backends`` gives the MuJoCo plant's step with the same signature.)
    """
    dt_c = ctx[X_DTC]
    body = ctx[X_BODY:X_BODY_END]
    prm = ctx[X_PRM:X_PRM_END]
    work = ctx[X_WORK:X_WORK_END].reshape(pf.WORK_ROWS, STATE_SIZE)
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
    z = x[I_POS + 2]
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
            cs[gf.C_VREF] = ctx[X_SPEED]
            cs[gf.C_VREF + 1] = 0.0
            cs[gf.C_VREF + 2] = 0.0
            t = nxt * ctx[X_DTC]
            gf.switch_phase(x, cs, mask, t, t + ctx[X_STEP], ctx[X_BODY:X_BODY_END], ctx[X_PRM:X_PRM_END])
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


def _hrom_loop(sc: Scenario) -> PlantLoop:
    """The stick-slip HROM at the scenario's initial state, stepped by :func:`_step`."""
    hrom = HROM(sc.husky, sc.ground, backend="fast")
    return PlantLoop("hrom", hrom.standing_state(sc.initial_height_m, preload=sc.preload), _step, _observe_row, hrom)


PLANT_LOOPS: dict[str, Callable[[Scenario], PlantLoop]] = {"hrom": _hrom_loop}
"""The plant-stepping seam: ``[plant] backend`` -> a factory of the run's :class:`PlantLoop`. The MuJoCo plant
(``"mujoco"``) is registered by :mod:`bench.plant_backends`, which builds on this module's kernels."""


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
    z = x[I_POS + 2]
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
    """The enforcer to run and its label: a ``NAME`` / ``NAME:SOLVER`` label (:func:`bench.enforcers.spec_for`)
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
        solver="gi_numba")``, as on the command line; :mod:`bench.enforcers`), or an instance.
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

    body, ground = pf.pack_params(sc.husky, sc.ground)
    prm = sc.gait.pack()
    loop = make_plant_loop(sc)  # the plant-stepping seam: the HROM (default) or MuJoCo
    x = loop.x
    cs = np.zeros(gf.N_CS)
    schedule = TrotSchedule(sc.gait.step_time_s, sc.gait.stand_time_s, sc.n_steps)
    dt_c = sc.control_dt_s
    n_rows = int(round(schedule.end_time_s / dt_c))
    steps_per_phase = int(round(sc.gait.step_time_s / dt_c))
    stand_rows = int(round(sc.gait.stand_time_s / dt_c))
    K = np.array(sc.K, dtype=float)
    # the TIP rows' pyramid ([model] pyramid, pyramid_faces): its face normals and coefficient (mu_s, or less for an
    # inner pyramid); the plant's own friction coefficient is sc.ground.mu_s
    mass, mu_s, u_min = sc.husky.mass, sc.model_mu, sc.u_min_N
    faces = sc.friction_faces
    p_ref0 = x[POSITION].copy()
    z_ref = sc.target_height_m
    x_stand = np.array([p_ref0[0], p_ref0[1], z_ref, 0.0, 0.0, 0.0])
    x_r_rate = np.array([sc.speed_mps, 0.0, 0.0, 0.0, 0.0, 0.0])
    x_r_rate.setflags(write=False)
    K_ro = K.copy()
    K_ro.setflags(write=False)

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

    ctx = _make_context(sc, body, ground, prm, p_ref0, stand_rows, steps_per_phase, n_rows)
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
        phase = row_phase[row]
        if phase < 0:
            a = K @ (x_stand - buf[O_XP:O_XP + 6])
        else:
            pairs = schedule_pairs[phase % 2]
            obs = Observation(
                time_s=row * dt_c, x_p=buf[O_XP:O_XP + 6], x_r=buf[O_XR:O_XR + 6], x_r_rate=x_r_rate,
                stance_pair=pairs[0], stance_feet=buf[O_FEET:O_FEET + 6].reshape(2, 3), K=K_ro, mass=mass,
                mu_s=mu_s, u_min=u_min, dt=dt_c, schedule_times_s=buf[O_TIMES:O_TIMES + N_SCHEDULE],
                schedule_pairs=pairs, schedule_feet=buf[O_SFEET:O_SFEET + 6 * N_SCHEDULE].reshape(N_SCHEDULE, 2, 3),
                friction_faces=faces,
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
                     fb_log, K, mass, mu_s, u_min, sc.ground.mu_s, faces)
    summary = metrics.summarize(log, sc, fell, wall_time_s=wall, physics_steps=physics_steps,
                                fell_time_s=fell_time, fell_reason=fell_reason)
    return Result(log=log, summary=summary, scenario=sc, enforcer_name=name, observations=observations,
                  wall_time_s=wall)


# ---------------------------------------------------------------- post-processing (vectorised)
def tip_acceleration_rows(p_com: np.ndarray, feet: np.ndarray, mass: float, mu_s: float,
                          u_min: float) -> tuple[np.ndarray, np.ndarray]:
    """Deprecated: :func:`governors.tip_fast.acceleration_rows` per support (the log's ``h`` rows come from
    :func:`governors.tip_fast.constraint_values_batch`). ``J_a`` (n, 10, 3), ``d_a`` (n, 10); NaN where
    the feet coincide."""
    warnings.warn("bench.harness.tip_acceleration_rows is deprecated: use governors.tip_fast.acceleration_rows",
                  DeprecationWarning, stacklevel=2)
    J_a, d_a, M = np.full((len(p_com), 10, 3), np.nan), np.full((len(p_com), 10), np.nan), np.empty((6, 3))
    for n in range(len(p_com)):
        tip_fast.acceleration_rows(p_com[n], feet[n], mass, mu_s, mu_s, u_min, tip.DEFAULT_FACES, M, J_a[n], d_a[n])
    return J_a, d_a


def _build_log(n, logf, a_log, xw_log, pred_log, pair_log, ns_log, status_log, iter_log, stime_log, fb_log,
               K, mass, mu_s, u_min, plant_mu_s, faces=tip.DEFAULT_FACES) -> pd.DataFrame:
    """The log DataFrame: ``h_r``, ``h_w`` from the TIP rows of the pyramid ``faces`` with face coefficient ``mu_s``;
    the actual violation against the plant's friction coefficient ``plant_mu_s`` (they differ with
    ``[model] pyramid = "inner"``). The per-row ``h`` columns are the paper pyramid's 10; another pyramid's
    rows fill only ``h_r_min``, ``h_w_min`` (the per-row columns are NaN)."""
    f = logf[:n]
    a = a_log[:n]
    walking = pair_log[:n] >= 0
    rows_h = tip.n_rows(faces)  # the model's rows: 10 for the paper's pyramid (the log's per-row columns)
    h_r = np.full((n, rows_h), np.nan)
    h_w = np.full((n, rows_h), np.nan)
    ratio = np.full((n, 2), np.nan)
    viol = np.full((n, 2), np.nan)
    if walking.any():
        idx = np.flatnonzero(walking)
        p = f[idx, LOG_ROW.slice("p")]
        feet = f[idx, LOG_ROW.slice("stance_feet")].reshape(-1, 2, 3)
        x_p = np.concatenate([p, f[idx, LOG_ROW.slice("v")]], axis=1)
        a_r = (f[idx, LOG_ROW.slice("xr")] - x_p) @ K.T
        out = np.empty((len(idx), rows_h))
        # the TIP model's constraint values of both accelerations (governors.tip_fast, same for every enforcer)
        constraint_values_batch(p, feet, np.ascontiguousarray(a_r), mass, mu_s, mu_s, u_min, faces, out)
        h_r[idx] = out
        constraint_values_batch(p, feet, np.ascontiguousarray(a[idx]), mass, mu_s, mu_s, u_min, faces, out)
        h_w[idx] = out
        # actual GRF of the stance feet, front foot first
        grf = f[idx, LOG_ROW.slice("grf")].reshape(-1, 4, 3)
        pairs = pair_log[:n][idx]
        first, second = _PAIRS[pairs, 0], _PAIRS[pairs, 1]
        rows = np.arange(len(idx))
        for j, leg in enumerate((first, second)):
            u = grf[rows, leg]
            tangential = np.maximum(np.abs(u[:, 0]), np.abs(u[:, 1]))
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio[idx, j] = np.where(u[:, 2] > 0.0, tangential / u[:, 2], np.nan)
            viol[idx, j] = np.maximum(0.0, np.maximum(tangential - plant_mu_s * u[:, 2], u_min - u[:, 2]))
    with np.errstate(all="ignore"):
        h_r_min = np.where(walking, np.min(h_r, axis=1), np.nan)
        h_w_min = np.where(walking, np.min(h_w, axis=1), np.nan)
    if rows_h != tip.N_ROWS:  # the log keeps the paper pyramid's 10 per-row columns: another pyramid logs its minima
        h_r = np.full((n, tip.N_ROWS), np.nan)
        h_w = np.full((n, tip.N_ROWS), np.nan)
    # every schema group (bench/schema.py) once: those of the float row, then the others
    groups: dict[str, Any] = {g: f[:, LOG_ROW.slice(g)] for g in LOG_ROW.names if g in GROUPS}
    groups.update({
        "stance_pair": pair_log[:n], "xw": xw_log[:n], "a": a, "grf_pred": pred_log[:n], "h_r": h_r, "h_w": h_w,
        "h_r_min": h_r_min, "h_w_min": h_w_min, "friction_ratio": ratio, "violation": viol,
        "compute_ns": ns_log[:n], "solver_status": pd.array(status_log[:n], dtype="string"),
        "solver_iterations": iter_log[:n], "solver_time_us": stime_log[:n], "fallback": fb_log[:n],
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
