"""The compiled episode's Python side: which runs it can take, the enforcer's arrays it works on, the rows it
hands back (docs/harness.md, "The two loops").

:func:`compiled_family` says whether a run can go through :mod:`bench.loop.episode_fast` and, if not, why;
:func:`drive_compiled` runs it: the standing rows compiled, ``enforcer.reset`` in Python at the first walking row,
then the walking rows compiled, any row the compiled step hands back (:data:`bench.loop.episode_fast.ESCAPE`) run
by the enforcer's own ``command`` as the Python loop runs it, and the log's status columns filled from the codes
at the end. Each family's binder (``_bind_<family>``) gives the episode the enforcer's own state arrays and says
how to hand the rest of its state (the QP's last good command, the MPC's plan) to Python and back.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from bench.loop import episode_fast as ef
from bench.loop.buffers import N_OBS, N_SCHEDULE, X_SCHEDULE
from bench.loop.observation import fixed_rate
from bench.loop.plan import RunPlan
from bench.loop.result import LoopOutcome
from bench.scenario import Scenario
from governors import erg_constants as ec
from governors.base import NO_SOLVER_TIME
from governors.dsm import constants as dc

FAMILY_OF_LABEL = {"none": "none", "erg": "erg", "erg_recover": "erg", "erg_dsm": "dsm", "erg_cbf": "dsm",
                   "qp:gi_numba": "qp", "mpc:gi_numba": "mpc"}
"""The enforcers with a compiled episode, by their ``NAME:SOLVER`` label, and their family."""
_CLASS_OF_FAMILY = {"none": ("NoEnforcer",), "erg": ("ErgEnforcer", "ErgRecoverEnforcer"),
                    "dsm": ("ErgDsmEnforcer", "ErgCbfEnforcer"), "qp": ("QpEnforcer",), "mpc": ("MpcEnforcer",)}


def label_of(enforcer: object) -> str:
    """The ``NAME`` / ``NAME:SOLVER`` label of an enforcer object (its ``name``, and its ``solver`` if it has one):
    what :data:`FAMILY_OF_LABEL` is keyed by, whatever label the caller gave the run."""
    name = str(getattr(enforcer, "name", type(enforcer).__name__))
    solver = getattr(enforcer, "solver", None)
    return f"{name}:{solver}" if isinstance(solver, str) and solver else name


def compiled_family(sc: Scenario, plan: RunPlan, enforcer: object) -> tuple[str | None, str]:
    """The family of the compiled episode that can run this run, or ``(None, why not)``.

    It can when the enforcer is a shipped one with a compiled step (:data:`FAMILY_OF_LABEL` by :func:`label_of`, its
    own class, the compiled path on), the plant's step is a shipped kernel, every event says what it writes, and the
    run has no row class the compiled steps leave to Python (the force bound, the workspace rows); the QP also needs the
    friction coefficient fixed for the run (``[model] friction = "under_feet"`` re-sets it up whenever it changes)
    and a feasible ``u_z`` range, the MPC a re-plan every step.
    """
    label = label_of(enforcer)
    family = FAMILY_OF_LABEL.get(label)
    if family is None or type(enforcer).__name__ not in _CLASS_OF_FAMILY[family]:
        return None, f"enforcer {label!r} has no compiled episode (the ones that do: {', '.join(FAMILY_OF_LABEL)})"
    if not getattr(enforcer, "fast", True):
        return None, f"enforcer {label!r} runs its reference path (fast=False)"
    if plan.plant.kernel not in ef.PLANT_KERNELS:
        return None, f"plant backend {plan.plant.backend!r} has no compiled step the episode knows"
    if sc.model.force_bound or sc.model.workspace:
        return None, "[model] constraints with the force bound or the workspace rows (their steps are Python's)"
    if plan.events.write_table() is None:
        return None, "an event whose writes the episode does not know"
    if family == "qp" and (sc.model.under_feet or sc.u_min_N > getattr(enforcer, "u_max", math.inf)):
        return None, "the QP with [model] friction = 'under_feet' or u_min > u_max (set up again in Python)"
    if family == "mpc" and getattr(enforcer, "resolve_every", 1) != 1:
        return None, "the MPC with resolve_every > 1"
    return family, ""


def reads_schedule(family: str, enforcer: object) -> bool:
    """Whether the enforcer reads the observation's schedule: the MPC, and the DSM governor with its trajectory
    margin (``uses_schedule``); the others never do, at ``reset`` or ``command``."""
    return family == "mpc" or (family == "dsm" and bool(getattr(enforcer, "uses_schedule", True)))


@dataclass(frozen=True)
class Binding:
    """What the episode of one family works on.

    Attributes
    ----------
    cargs : tuple
        The family's ``c`` (:mod:`bench.loop.episode_fast`, ``cmd_<family>``).
    to_python, from_python : callable
        Hand the compiled state to the enforcer object before it runs a row, and take it back after.
    statuses : callable
        ``statuses(code) -> (status, fallback)`` of a compiled row's code.
    """

    cargs: tuple
    to_python: Callable[[], None]
    from_python: Callable[[], None]
    statuses: Callable[[int], tuple[str, bool]]


def _nothing() -> None:
    """No state outside the shared arrays."""


def _scalars(sc: Scenario) -> tuple[float, float, float]:
    """``(mass [kg], u_min [N], dt [s])`` as the observation gives them."""
    return float(sc.model.mass_kg), float(sc.u_min_N), float(sc.control_dt_s)


def _inputs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scratch ``x_p``, ``x_r`` (6,) and stance feet (2, 3)."""
    return np.empty(6), np.empty(6), np.empty((2, 3))


def _bind_none(plan: RunPlan, enf: object, K_ro: np.ndarray) -> Binding:
    return Binding((K_ro, *_inputs()), _nothing, _nothing, lambda code: ("ok", False))


def _bind_erg(plan: RunPlan, enf: object, K_ro: np.ndarray) -> Binding:
    from governors import erg_fast

    cargs = (K_ro, plan.faces, enf._work, np.empty(erg_fast.OUT_SIZE), *_inputs(), *_scalars(plan.scenario))
    return Binding(cargs, _nothing, _nothing, lambda code: (ec.STATUS_NAMES[code], code >= ec.FALLBACK_FROM))


def _bind_dsm(plan: RunPlan, enf: object, K_ro: np.ndarray) -> Binding:
    from governors.dsm import step_fast

    cargs = (K_ro, plan.faces, enf._work, np.empty(step_fast.OUT_SIZE), *_inputs(), np.empty(N_SCHEDULE),
             np.empty((N_SCHEDULE, 2, 3)), *_scalars(plan.scenario), bool(enf.uses_schedule))
    return Binding(cargs, _nothing, _nothing, lambda code: (dc.STATUS_NAMES[code], False))


def _bind_qp(plan: RunPlan, enf: object, K_ro: np.ndarray) -> Binding:
    backend = enf.backend
    mass, u_min, _ = _scalars(plan.scenario)
    last = np.zeros(4)  # [has a last good a, a]

    def to_python() -> None:
        enf._last_a = last[1:4].copy() if last[0] else None

    def from_python() -> None:
        last[0] = 0.0 if enf._last_a is None else 1.0
        if enf._last_a is not None:
            last[1:4] = enf._last_a

    cargs = (K_ro, backend.faces, backend.frame, backend._out, *_inputs(), mass, u_min, float(backend.u_max),
             float(backend.settings.regularization), float(backend.f_max), last)
    return Binding(cargs, to_python, from_python, lambda code: ("solved", False))


def _bind_mpc(plan: RunPlan, enf: object, K_ro: np.ndarray) -> Binding:
    backend = enf.backend
    mass, u_min, _ = _scalars(plan.scenario)
    N = enf.horizon
    plan_a = np.zeros((N, 3))
    state = np.zeros(6)  # [has plan, plan time, has last, last a]
    rate = fixed_rate(plan.scenario)

    def to_python() -> None:
        enf._plan = plan_a.copy() if state[0] else None
        enf._plan_time_s = float(state[1]) if state[0] else math.nan
        enf._last_a = state[3:6].copy() if state[2] else None

    def from_python() -> None:
        state[0] = 0.0 if enf._plan is None else 1.0
        if enf._plan is not None:
            plan_a[:] = enf._plan
            state[1] = enf._plan_time_s
        state[2] = 0.0 if enf._last_a is None else 1.0
        if enf._last_a is not None:
            state[3:6] = enf._last_a

    F0, F1, F2 = backend._F
    cargs = (K_ro, enf._faces, enf._frame, *_inputs()[0:2], np.empty(6) if rate is None else rate.copy(),
             np.empty((2, 3)), np.empty(N_SCHEDULE), np.empty((N_SCHEDULE, 2, 3)), enf._p_pred, enf._feet, enf._J,
             enf._d, F0, F1, F2, backend._Hi, backend._f, backend._w, backend._iters, plan_a, state, mass, u_min,
             float(enf.stage_dt_s), rate is not None)
    return Binding(cargs, to_python, from_python, lambda code: ("ok", False))


_BINDERS = {"none": _bind_none, "erg": _bind_erg, "dsm": _bind_dsm, "qp": _bind_qp, "mpc": _bind_mpc}


@dataclass
class _Episode:
    """One run's compiled episode: its function and the arguments it keeps across calls."""

    plan: RunPlan
    function: Callable
    cargs: tuple
    buf: np.ndarray
    logs: tuple
    codes: np.ndarray
    writes: tuple
    counters: np.ndarray

    def run(self, row0: int, stop: int) -> tuple[int, int]:
        """Rows ``row0 .. stop - 1``; returns ``(outcome, row reached)``."""
        p = self.plan
        self.function(p.plant.kernel_args, self.cargs, p.plant.x, p.cs, p.ctx, p.buffers.rows, self.buf, p.K,
                      p.x_stand, row0, stop, p.rows.stand_rows, self.writes, self.logs, self.counters)
        return int(self.counters[ef.C_OUTCOME]), int(self.counters[ef.C_ROW])


def drive_compiled(plan: RunPlan, enf: object, family: str, record_observations: bool = False) -> LoopOutcome:
    """Run the loop of ``plan`` with ``enf`` in the compiled episode of ``family`` (the module's steps); returns
    the :class:`bench.loop.result.LoopOutcome` the Python loop would: with ``record_observations`` every walking
    row's observation, made after the run from the observation buffers the episode kept (one row each)."""

    b = plan.buffers
    n_rows, stand = plan.rows.n_rows, plan.rows.stand_rows
    codes = np.full(n_rows, -1, dtype=np.int64)
    table = plan.events.write_table()
    if not (reads_schedule(family, enf) or record_observations):  # (recorded ones are replayed to every enforcer)
        plan.ctx[X_SCHEDULE] = 0.0  # the observation's schedule is not filled (the log does not hold it)
    kept = np.zeros((n_rows if record_observations else 0, N_OBS))
    episode = _Episode(plan, ef.EPISODES[(plan.plant.kernel, family)], (), np.zeros(N_OBS),
                       (b.a, b.x_w, b.grf_pred, b.compute_ns, codes, b.solver_iterations, kept), codes, table,
                       np.zeros(3, dtype=np.int64))
    K_ro = plan.observation(0, 0, episode.buf).K
    standing = dataclasses.replace(episode, function=ef.EPISODES[(plan.plant.kernel, "none")],
                                   cargs=_bind_none(plan, enf, K_ro).cargs)  # the standing rows call no enforcer
    standing.run(n_rows, n_rows)  # compiled (or loaded) before the clock starts: a call that runs no row
    wall_start = time.perf_counter()
    plan.plant.observe(plan.plant.x, plan.cs, 0, plan.ctx, b.rows, episode.buf)
    outcome, row = standing.run(0, min(stand, n_rows))
    binding, compile_s = None, 0.0
    if outcome == ef.DONE and row < n_rows:  # the first walking row: the enforcer's reset (Python), its state bound
        enf.reset(plan.observation(row, plan.rows.phases[row], episode.buf.copy()))
        binding = _BINDERS[family](plan, enf, K_ro)
        episode.cargs = binding.cargs
        compile_s = _compile(episode, n_rows)
        outcome, row = episode.run(row, n_rows)
        while outcome == ef.ESCAPED:
            outcome, row = _python_row(plan, enf, binding, episode, row)
            if outcome == ef.DONE and row < n_rows:
                outcome, row = episode.run(row, n_rows)
    wall = time.perf_counter() - wall_start - compile_s
    _fill_statuses(b, codes[:row], binding)
    observations = None
    if record_observations:  # the observations of the walking rows run, each of its own kept buffer
        observations = [plan.observation(r, plan.rows.phases[r], kept[r]) for r in range(stand, row)]
    return LoopOutcome(n_rows=row, physics_steps=int(episode.counters[ef.C_PHYSICS]), fell=outcome == ef.FELL,
                       wall_time_s=wall, observations=observations)


def _compile(episode: _Episode, n_rows: int) -> float:
    """Compile (or load) the family's episode with a call that runs no row; returns its wall time [s], which the
    loop's clock leaves out (the Python loop's kernels compile before its clock starts too)."""
    start = time.perf_counter()
    physics = int(episode.counters[ef.C_PHYSICS])
    episode.run(n_rows, n_rows)
    episode.counters[ef.C_PHYSICS] = physics
    return time.perf_counter() - start


def _python_row(plan: RunPlan, enf: object, binding: Binding, episode: _Episode, row: int) -> tuple[int, int]:
    """Row ``row`` as the Python loop runs it (its events already applied by the episode): the enforcer's own
    ``command``, timed, logged, then the plant's step. Returns ``(outcome, next row)``."""
    b = plan.buffers
    obs = plan.observation(row, plan.rows.phases[row], episode.buf.copy())
    binding.to_python()
    start = time.perf_counter_ns()
    cmd = enf.command(obs)
    b.compute_ns[row] = time.perf_counter_ns() - start
    binding.from_python()
    b.record_command(row, cmd)
    a = np.asarray(cmd.a, dtype=np.float64).reshape(3)
    b.a[row] = a
    taken, fell = plan.plant.step(plan.plant.x, plan.cs, a, row, plan.ctx, b.rows, episode.buf)
    episode.counters[ef.C_PHYSICS] += taken
    return (ef.FELL if fell else ef.DONE), row + 1


def _fill_statuses(b, codes: np.ndarray, binding: Binding | None) -> None:
    """The status, fallback flag and solver time of every row the episode ran (code >= 0); the rows Python ran
    were recorded from their commands, the standing rows keep their fill values."""
    if binding is None:
        return
    rows = np.flatnonzero(codes >= 0)
    if not len(rows):
        return
    run = codes[rows]
    kinds = np.unique(run)
    names = {int(code): binding.statuses(int(code)) for code in kinds}
    status = [names[code][0] for code in run.tolist()]
    if rows[-1] - rows[0] + 1 == len(rows):  # one block of rows (no row handed to Python): one slice assignment
        b.solver_status[rows[0]:rows[-1] + 1] = status
    else:
        for row, text in zip(rows.tolist(), status):
            b.solver_status[row] = text
    fallback = np.array([names[int(code)][1] for code in kinds], dtype=bool)
    b.fallback[rows] = fallback[np.searchsorted(kinds, run)]
    b.solver_time_us[rows] = NO_SOLVER_TIME
