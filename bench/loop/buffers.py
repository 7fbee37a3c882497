"""The closed loop's flat buffers, each declared once, and the per-row log arrays of one run.

The compiled per-step kernels take flat float64 arrays, because numba's dispatch cost grows with the number
and kind of arguments of a call made from Python. Each is a :class:`plant.layout.Layout`; the kernels read
the offsets below as module-level ints (numba freezes them as constants):

* :data:`LOG_ROW`, the float part of one log row (``LogBuffers.rows[row]``), written by the kernels;
* :data:`OBSERVATION`, the observation buffer the kernels fill for the enforcer (:mod:`bench.loop.observation`
  makes the :class:`governors.base.Observation` of it);
* :data:`CONTEXT`, the run context ``ctx``: every constant of the run and the kernels' scratch
  (:func:`bench.loop.plan.pack_context`), followed by the sensor noise of every control step.

:class:`LogBuffers` holds every per-row array of a run's log: the float rows and what the enforcer returned.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.analysis.schema import group_size
from governors.base import Command
from plant import gait_fast as gf
from plant import integrate_fast, params_fast
from plant.layout import Layout
from plant.path import PATH_TABLE_SIZE
from plant.state import INPUT_SIZE, STATE_SIZE

N_SCHEDULE = 4
"""Phases in the observation's schedule: the current one and the next three."""

NOISE_SIZE = gf.SENSOR_NOISE.size
"""Sensor noise entries per control step (:data:`plant.gait_fast.SENSOR_NOISE`: position, velocity, attitude,
angular velocity; drawn as bench.scenario.events says)."""

# ---------------------------------------------------------------- the float log row
# Schema groups (bench/analysis/schema.py, sized from it; "foot" holds all four feet) and the stance pair's foot
# positions (the TIP rows are computed from them after the loop; not a log group of their own, the log has them in
# "foot").
_ROW_GROUPS_BEFORE_FEET = ("time", "p", "v", "attitude", "w", "xr", "grf", "foot")
_ROW_GROUPS_AFTER_FEET = ("slip", "sliding", "sliding_speed", "slid", "push", "plant_mass", "mu_true", "patch",
                          "mu_model", "obs", "limits")
LOG_ROW = Layout([*((g, group_size(g)) for g in _ROW_GROUPS_BEFORE_FEET), ("stance_feet", 6), ("stance_hips", 6),
                  ("body_rotation", 9),
                  *((g, group_size(g)) for g in _ROW_GROUPS_AFTER_FEET)])
"""One float log row (``LogBuffers.rows[row]``); every field but ``stance_feet``, ``stance_hips`` (the stance legs'
hips, world, for the force-bound rows' axes) and ``body_rotation`` (the plant's ``R_B``, row-major, for the workspace
rows; neither a log group) is the schema group of that name."""
L_T = LOG_ROW.offset("time")
L_P = LOG_ROW.offset("p")
L_V = LOG_ROW.offset("v")
L_RPY = LOG_ROW.offset("attitude")
L_W = LOG_ROW.offset("w")
L_XR = LOG_ROW.offset("xr")
L_GRF = LOG_ROW.offset("grf")
L_FOOT = LOG_ROW.offset("foot")  # positions of all four feet, world (4 x 3)
L_FEET = LOG_ROW.offset("stance_feet")
L_HIPS = LOG_ROW.offset("stance_hips")
L_ROT = LOG_ROW.offset("body_rotation")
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
L_LIMITS = LOG_ROW.offset("limits")  # the actuator limit bits per leg (plant.actuators), written after the step
N_LOGF = LOG_ROW.size

# ---------------------------------------------------------------- the observation buffer
OBSERVATION = Layout([("x_p", 6), ("x_r", 6), ("stance_feet", 6), ("schedule_times_s", N_SCHEDULE),
                      ("schedule_feet", 6 * N_SCHEDULE), ("x_r_rate", 6), ("mu_s", 1), ("stance_hips", 6),
                      ("body_rotation", 9)])
"""The observation buffer ``obs`` the kernels fill; the :class:`~governors.base.Observation` fields are views of it."""
O_XP = OBSERVATION.offset("x_p")
O_XR = OBSERVATION.offset("x_r")
O_FEET = OBSERVATION.offset("stance_feet")
O_TIMES = OBSERVATION.offset("schedule_times_s")
O_SFEET = OBSERVATION.offset("schedule_feet")
O_RATE = OBSERVATION.offset("x_r_rate")
O_MU = OBSERVATION.offset("mu_s")
O_HIPS = OBSERVATION.offset("stance_hips")
O_ROT = OBSERVATION.offset("body_rotation")  # R_B (3, 3) row-major, for the workspace rows
N_OBS = OBSERVATION.size

# ---------------------------------------------------------------- the run context
# One float64 array holding every constant of the run and the kernels' scratch, so that the per-control-step
# compiled call takes few arguments. Integers (counts of steps and rows) are stored as floats, exactly (they are
# far below 2**53); a structured dtype would name them as integers but costs about 0.1 us per control step more.
CONTEXT = Layout([
    ("physics_dt_s", 1), ("control_dt_s", 1), ("stand_time_s", 1), ("step_time_s", 1),
    ("target_height_m", 1), ("p_ref0_m", 3), ("min_height_m", 1), ("max_height_m", 1), ("max_tilt_rad", 1),
    ("control_period_steps", 1), ("stand_rows", 1), ("rows_per_phase", 1), ("n_rows", 1),  # integers
    ("model_mu_s", 1), ("pyramid_divisor", 1),  # the TIP rows' face coefficient: [model] mu_s / divisor
    ("under_feet", 1), ("noisy", 1),  # flags 1.0 / 0.0: [model] friction = "under_feet", [sensing] on
    ("observe_schedule", 1),  # flag: fill the observation's schedule (0.0: the enforcer does not read it)
    ("body", params_fast.BODY_SIZE), ("ground", params_fast.GROUND_SIZE), ("gait", gf.N_PRM),
    ("speed_profile", gf.SPEED_PROFILE_SIZE),  # the target speed over time (plant.gait_fast.pack_speed_profile)
    ("path", PATH_TABLE_SIZE),  # the path along which it is walked (plant.path.pack_path)
    ("path_point", 6),  # a point of the path, scratch (plant.path_fast.path_point)
    ("rk4_work", integrate_fast.WORK_ROWS * STATE_SIZE),  # (integrate_fast.WORK_ROWS, STATE_SIZE) RK4 scratch
    ("u_leg", INPUT_SIZE),  # joint accelerations, scratch
    ("sensed", STATE_SIZE),  # the state as the noisy sensors read it, scratch
])
"""The run context ``ctx`` (:func:`bench.loop.plan.pack_context`). With ``[sensing]`` on, the sensor noise of every
control step follows it, ``n_rows x NOISE_SIZE`` entries from :data:`X_NOISE` on (its length depends on the run)."""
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
X_SCHEDULE = CONTEXT.offset("observe_schedule")
X_BODY, X_BODY_END = CONTEXT.offset("body"), CONTEXT.end("body")
X_GROUND, X_GROUND_END = CONTEXT.offset("ground"), CONTEXT.end("ground")
X_PRM, X_PRM_END = CONTEXT.offset("gait"), CONTEXT.end("gait")
X_PROFILE, X_PROFILE_END = CONTEXT.offset("speed_profile"), CONTEXT.end("speed_profile")
X_PATH, X_PATH_END = CONTEXT.offset("path"), CONTEXT.end("path")
X_PATH_POINT = CONTEXT.offset("path_point")
X_WORK, X_WORK_END = CONTEXT.offset("rk4_work"), CONTEXT.end("rk4_work")
X_ULEG, X_ULEG_END = CONTEXT.offset("u_leg"), CONTEXT.end("u_leg")
X_SENSED, X_SENSED_END = CONTEXT.offset("sensed"), CONTEXT.end("sensed")
X_NOISE = CONTEXT.size


# ---------------------------------------------------------------- the per-row log arrays
@dataclass(frozen=True, slots=True)
class LogBuffers:
    """Every per-row array of one run's log, ``n_rows`` rows each (the rows not reached keep their fill values).

    Attributes
    ----------
    rows : ndarray (n_rows, LOG_ROW.size)
        The float part of every row (:data:`LOG_ROW`), written by the kernels; NaN until written.
    a : ndarray (n_rows, 3)
        The commanded body acceleration [m/s^2] (standing: the body PD's).
    x_w : ndarray (n_rows, 6)
        The enforcer's applied reference [m, m/s]; NaN where it reports none.
    grf_pred : ndarray (n_rows, 6)
        The enforcer's predicted stance GRF, front foot first [N]; NaN where it predicts none.
    stance_pair : ndarray (n_rows,) int8
        0 or 1 (:data:`plant.state.TROT_PAIRS`) while walking, -1 standing.
    compute_ns : ndarray (n_rows,) int64
        Wall time of the ``enforcer.command`` call [ns]; 0 standing.
    solver_status : list of str
        The command's status; ``"ok"`` standing.
    solver_iterations : ndarray (n_rows,) int32
    solver_time_us : ndarray (n_rows,)
        The solver's own time [us]; NaN standing or where not reported.
    fallback : ndarray (n_rows,) bool
    """

    rows: np.ndarray
    a: np.ndarray
    x_w: np.ndarray
    grf_pred: np.ndarray
    stance_pair: np.ndarray
    compute_ns: np.ndarray
    solver_status: list
    solver_iterations: np.ndarray
    solver_time_us: np.ndarray
    fallback: np.ndarray

    @classmethod
    def allocate(cls, n_rows: int) -> LogBuffers:
        """Buffers of ``n_rows`` rows, every entry at its fill value (NaN, -1, 0, ``"ok"``, False)."""
        return cls(rows=np.full((n_rows, N_LOGF), np.nan), a=np.full((n_rows, 3), np.nan),
                   x_w=np.full((n_rows, 6), np.nan), grf_pred=np.full((n_rows, 6), np.nan),
                   stance_pair=np.full(n_rows, -1, dtype=np.int8), compute_ns=np.zeros(n_rows, dtype=np.int64),
                   solver_status=["ok"] * n_rows, solver_iterations=np.zeros(n_rows, dtype=np.int32),
                   solver_time_us=np.full(n_rows, np.nan), fallback=np.zeros(n_rows, dtype=bool))

    @property
    def n_rows(self) -> int:
        """Rows allocated."""
        return len(self.rows)

    def record_command(self, row: int, cmd: Command) -> None:
        """The enforcer's outputs of control step ``row`` but the acceleration and the timing (the loop logs
        those): applied reference and predicted GRF where given, status, iterations, solver time, fallback."""
        if cmd.x_w is not None:
            self.x_w[row] = cmd.x_w
        if cmd.grf is not None:
            self.grf_pred[row] = np.ravel(cmd.grf)
        self.solver_status[row] = cmd.status
        self.solver_iterations[row] = cmd.iterations
        self.solver_time_us[row] = cmd.solver_time_us
        self.fallback[row] = cmd.fallback
