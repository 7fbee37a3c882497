"""Setting a run up: everything the closed loop fixes before its first control step (:class:`RunPlan`).

:func:`plan_run` makes the scenario's plant behind the seam, counts the control rows, packs the run context,
allocates the log buffers, lists the event actions, builds the observation maker, compiles (or loads) the kernels
on scratch copies and starts the gait's first phase: standing on all four feet until the walk starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bench.loop.actions import EventActions, event_actions
from bench.loop.buffers import CONTEXT, N_OBS, X_BODY, X_BODY_END, X_NROWS, X_NSUB, X_PRM, X_PRM_END, LogBuffers
from bench.loop.observation import ObservationMaker, observation_maker
from bench.loop.seam import PlantLoop, make_plant_loop
from bench.scenario import Scenario
from plant import gait_fast as gf
from plant import params_fast
from plant.gait import TrotSchedule, speed_breakpoints
from plant.path import pack_path
from plant.state import POSITION


@dataclass(frozen=True)
class RowPlan:
    """The control rows of a run.

    Attributes
    ----------
    n_rows : int
        Control steps of the whole run (standing and walking).
    stand_rows : int
        Control steps standing, before the first walking phase.
    rows_per_phase : int
        Control steps per walking phase.
    phases : tuple of int
        The phase of every row: -1 standing, then 0, 1, 2, ... (plain ints, for the Python loop).
    """

    n_rows: int
    stand_rows: int
    rows_per_phase: int
    phases: tuple[int, ...]

    @classmethod
    def of(cls, sc: Scenario) -> RowPlan:
        """The rows of scenario ``sc`` (standing time, step time and run length in whole control periods)."""
        dt_c = sc.control_dt_s
        n_rows = int(round(TrotSchedule(sc.gait.step_time_s, sc.gait.stand_time_s, sc.n_steps).end_time_s / dt_c))
        per_phase = int(round(sc.gait.step_time_s / dt_c))
        stand = int(round(sc.gait.stand_time_s / dt_c))
        phases = (-1,) * min(stand, n_rows) + tuple((r - stand) // per_phase for r in range(stand, n_rows))
        return cls(n_rows, stand, per_phase, phases)


@dataclass(frozen=True)
class RunPlan:
    """One run, set up: the plant at its start, the run context, the log buffers and what the loop needs per row.

    Attributes
    ----------
    scenario : Scenario
        The scenario as run.
    plant : PlantLoop
        The plant behind the seam (:mod:`bench.loop.seam`), its state at the start.
    cs : ndarray (plant.gait_fast.N_CS,)
        The gait's state, its first phase (standing) started.
    ctx : ndarray
        The run context (:data:`bench.loop.buffers.CONTEXT`, then the sensor noise), what the kernels read.
    buffers : LogBuffers
        The log's per-row arrays, ``stance_pair`` filled.
    rows : RowPlan
    events : EventActions
    K : ndarray (3, 6)
        The body PD gains [1/s^2, 1/s] of the shared controller (the standing law, ``h_r``).
    x_stand : ndarray (6,)
        The standing reference ``[p_ref0_x, p_ref0_y, target height, 0, 0, 0]`` [m, m/s].
    faces : ndarray (F, 2)
        The normals of the TIP rows' pyramid faces (what the enforcers get, and ``h_r``, ``h_w`` use).
    observation : ObservationMaker
        The enforcer's observation of a walking row (:mod:`bench.loop.observation`).
    """

    scenario: Scenario
    plant: PlantLoop
    cs: np.ndarray
    ctx: np.ndarray
    buffers: LogBuffers
    rows: RowPlan
    events: EventActions
    K: np.ndarray
    x_stand: np.ndarray
    faces: np.ndarray
    observation: ObservationMaker


def plan_run(sc: Scenario) -> RunPlan:
    """Set up a run of scenario ``sc`` (the module's steps); the kernels are compiled or loaded from the cache."""
    plant = make_plant_loop(sc)  # the HROM (default) or MuJoCo
    rows = RowPlan.of(sc)
    p_ref0 = plant.x[POSITION] - sc.initial_com_offset_m  # the undisplaced standing CoM (seam.initial_state)
    ctx = pack_context(sc, p_ref0, rows, sc.sensing.draw(rows.n_rows) if sc.sensing.active else None)
    buffers = LogBuffers.allocate(rows.n_rows)
    buffers.stance_pair[:] = [p if p < 0 else p % 2 for p in rows.phases]
    K = np.array(sc.K, dtype=float)
    faces = sc.friction_faces
    cs = np.zeros(gf.N_CS)
    _compile_kernels(plant, cs, ctx, buffers.rows)
    gf.switch_phase(plant.x, cs, np.ones(4), 0.0, sc.gait.stand_time_s, ctx[X_BODY:X_BODY_END], ctx[X_PRM:X_PRM_END])
    cs[gf.C_VREF:gf.C_VREF + 3] = 0.0
    return RunPlan(scenario=sc, plant=plant, cs=cs, ctx=ctx, buffers=buffers, rows=rows,
                   events=event_actions(sc, rows.n_rows), K=K,
                   x_stand=np.array([p_ref0[0], p_ref0[1], sc.target_height_m, 0.0, 0.0, 0.0]), faces=faces,
                   observation=observation_maker(sc, K, faces))


def pack_context(sc: Scenario, p_ref0: np.ndarray, rows: RowPlan, noise: np.ndarray | None) -> np.ndarray:
    """The run context :data:`bench.loop.buffers.CONTEXT` of scenario ``sc`` (scratch fields zero): the reference
    starting at the standing CoM ``p_ref0`` (3,) [m], the target speed over time (``[run] speed_mps`` and the
    speed events), the path (``[target] path``, :func:`plant.path.pack_path`), the packed plant and gait
    parameters; followed by the sensor noise of every control step
    (``noise`` (n_rows, NOISE_SIZE), when ``[sensing]`` is on)."""
    body, ground = params_fast.pack_params(sc.husky, sc.ground, sc.actuators)  # [actuators]: docs/plant.md 2d
    changes = [(e.t_s, e.speed_mps, e.duration_s) for e in sc.events if e.kind == "speed"]
    ctx = CONTEXT.pack({
        "physics_dt_s": sc.physics_dt_s, "control_dt_s": sc.control_dt_s,
        "stand_time_s": sc.gait.stand_time_s, "step_time_s": sc.gait.step_time_s,
        "target_height_m": sc.target_height_m, "p_ref0_m": p_ref0,
        "min_height_m": sc.min_height_m, "max_height_m": sc.max_height_m, "max_tilt_rad": math.radians(sc.max_tilt_deg),
        "control_period_steps": sc.control_period_steps, "stand_rows": rows.stand_rows,
        "rows_per_phase": rows.rows_per_phase, "n_rows": rows.n_rows, "body": body, "ground": ground,
        "gait": sc.gait.pack(sc.ground.slope_deg, sc.path.steering),
        "speed_profile": gf.pack_speed_profile(speed_breakpoints(sc.speed_mps, sc.gait.stand_time_s, changes)),
        "path": pack_path(sc.path),
        "model_mu_s": sc.model_mu, "pyramid_divisor": sc.pyramid_divisor,
        "under_feet": 1.0 if sc.model.under_feet else 0.0, "noisy": 0.0 if noise is None else 1.0,
        "observe_schedule": 1.0,  # the compiled episode turns it off for an enforcer that does not read it
    })
    return ctx if noise is None else np.concatenate([ctx, np.ravel(noise)])


def _compile_kernels(plant: PlantLoop, cs: np.ndarray, ctx: np.ndarray, logf: np.ndarray) -> None:
    """Compile (or load) the plant's kernels before the clock starts: a step of no physics steps on scratch copies
    of the state (it writes nothing) and an observation of row 0 (the loop observes row 0 again)."""
    warm = ctx.copy()
    warm[X_NROWS] = 0
    warm[X_NSUB] = 0
    scratch = np.empty(N_OBS)
    plant.step(plant.x.copy(), cs.copy(), np.zeros(3), 0, warm, logf, scratch)
    plant.observe(plant.x, cs, 0, ctx, logf, scratch)
