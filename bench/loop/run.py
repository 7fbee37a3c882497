"""The closed loop: plant + shared trot controller + one enforcer; one log row per control step.

:func:`run` is the entry point (also ``bench.run``)::

    result = bench.run("grippy", "none")
    result = bench.run("paper", "erg", enforcer_options={...}, **{"ground.mu_s": 0.3})

It is four steps: set the run up (:func:`bench.loop.plan.plan_run`), drive the loop, build the log
(:func:`bench.loop.log.build_log`; with ``keep_log=False`` only its columns, :func:`bench.loop.log.log_columns`) and
summarize it (:func:`bench.analysis.metrics.summarize`). The loop is
:func:`drive` (below: Python per control step) or, for an enforcer with a compiled step, the compiled episode
(:func:`bench.loop.episode.drive_compiled`: the same steps with no Python between them, the same log but its timing
columns); ``[run] loop`` chooses (:func:`choose_loop`; default ``auto``). Per control step (docs/harness.md, "One
control step"):

1. the events due at this row act on the plant (:mod:`bench.loop.actions`);
2. walking: ``enforcer.command(obs)``, timed with ``perf_counter_ns`` around that call only (``enforcer.reset(obs)``
   at the first walking step); standing: ``a = K (x_stand - x_p)``, no enforcer call, ``compute_ns = 0``; the
   command of an enforcer the loop did not build is checked after that call (:mod:`bench.loop.commands`);
3. one compiled call, the plant's ``step`` behind the seam (:mod:`bench.loop.seam`): ``control_period_steps``
   physics steps with ``a`` held, the fall test, at a phase boundary the gait's phase switch, and the log row's
   plant part and the observation of the next row;
4. a fall (non-finite state, body height or tilt out of the scenario's bounds) stops the run, marked fell, with
   the reason of :mod:`bench.loop.falls`.
"""

from __future__ import annotations

import time
from typing import Any, Mapping

import numpy as np

from bench.analysis import metrics
from bench.loop import hrom, mujoco  # noqa: F401 - the shipped plants register themselves behind the seam
from bench.loop.buffers import N_OBS, O_XP
from bench.loop.commands import CommandCheck, command_check
from bench.loop.enforcers import resolve_enforcer
from bench.loop.episode import compiled_family, drive_compiled
from bench.loop.falls import fall_reason
from bench.loop.log import build_log, log_columns
from bench.loop.plan import RunPlan, plan_run
from bench.loop.result import LoopOutcome, Result
from bench.scenario import Scenario, load_scenario
from governors.base import Enforcer
from plant.exceptions import InputError


def run(scenario: str | Scenario, enforcer: str | Enforcer = "none", *,
        enforcer_options: Mapping[str, Any] | None = None, record_observations: bool = False,
        keep_log: bool = True, **overrides: Any) -> Result:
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
    keep_log : bool
        Build the log DataFrame (:attr:`Result.log`). False: the summary alone, from the log's columns
        (:func:`bench.loop.log.log_columns`, the same numbers), and ``Result.log`` is None: what a robustness trial
        keeps, a quarter of a short run's time saved.
    **overrides
        Dotted scenario keys, e.g. ``**{"ground.mu_s": 0.3}``.

    Returns
    -------
    Result
    """
    sc = load_scenario(scenario).with_overrides(overrides)
    enf, label = resolve_enforcer(enforcer, enforcer_options)
    plan = plan_run(sc)
    check = command_check(enf, label)
    family = choose_loop(sc, plan, enf, label, check)
    if family is None:
        outcome = drive(plan, enf, record_observations, check)
    else:
        outcome = drive_compiled(plan, enf, family, record_observations)
    log = build_log(plan, outcome.n_rows) if keep_log else log_columns(plan, outcome.n_rows)
    fell_time = outcome.n_rows * sc.control_dt_s if outcome.fell else float("nan")
    reason = fall_reason(plan.plant.x, plan.ctx, sc) if outcome.fell else ""
    summary = metrics.summarize(log, sc, outcome.fell, wall_time_s=outcome.wall_time_s,
                                physics_steps=outcome.physics_steps, fell_time_s=fell_time, fell_reason=reason,
                                loop="python" if family is None else "compiled")
    return Result(log=log if keep_log else None, summary=summary, scenario=sc, enforcer_name=label,
                  observations=outcome.observations, wall_time_s=outcome.wall_time_s)


def choose_loop(sc: Scenario, plan: RunPlan, enf: Enforcer, label: str, check: CommandCheck | None) -> str | None:
    """The compiled episode's family for this run (:mod:`bench.loop.episode`), or None for the Python loop.

    ``[run] loop = "auto"`` takes the episode where it can run; ``"python"`` never does; ``"compiled"`` must.
    The episode checks no command (only the loop's own enforcers run in it); it records observations as
    :func:`drive` does.

    Raises
    ------
    InputError
        With ``[run] loop = "compiled"`` for a run the episode cannot take, naming why.
    """
    if sc.loop == "python":
        return None
    family, why = compiled_family(sc, plan, enf)
    if family is not None and check is not None:
        family, why = None, f"an enforcer the loop did not build ({label!r}: its commands are checked)"
    if family is None and sc.loop == "compiled":
        raise InputError("run.loop", "compiled", f"'auto' or 'python' for this run: {why}")
    return family


def drive(plan: RunPlan, enf: Enforcer, record_observations: bool = False,
          check: CommandCheck | None = None) -> LoopOutcome:
    """Run the control loop of ``plan`` with the enforcer ``enf`` until the end or a fall (the module's steps).

    ``check`` (:func:`bench.loop.commands.command_check`: None for a built-in enforcer) is applied to every
    command after the timed call: it raises :class:`~plant.exceptions.EnforcerOutputError` on a command the loop
    cannot apply and replaces a non-finite one by a logged fallback. The clock runs from the first observation to
    the last step; every name the loop reads is a local.
    """
    x, cs, ctx, step = plan.plant.x, plan.cs, plan.ctx, plan.plant.step
    buffers = plan.buffers
    logf, a_log, ns_log, record = buffers.rows, buffers.a, buffers.compute_ns, buffers.record_command
    phases, stand_rows, n_rows = plan.rows.phases, plan.rows.stand_rows, plan.rows.n_rows
    K, x_stand, observation = plan.K, plan.x_stand, plan.observation
    events, next_event = plan.events, plan.events.first_row
    observations: list | None = [] if record_observations else None
    perf = time.perf_counter_ns
    command = enf.command
    fell, n_done, physics_steps = False, 0, 0
    wall_start = time.perf_counter()
    buf = np.empty(N_OBS)
    plan.plant.observe(x, cs, 0, ctx, logf, buf)
    for row in range(n_rows):
        if row == next_event:  # an event starts or ends before this control step's physics
            next_event = events.apply(row, ctx, logf)
        phase = phases[row]
        if phase < 0:
            a = K @ (x_stand - buf[O_XP:O_XP + 6])
        else:
            obs = observation(row, phase, buf)
            if row == stand_rows:
                enf.reset(obs)
                command = enf.command  # reset may rebind it (the ERG's compiled path for the force-bound rows)
            start = perf()
            cmd = command(obs)
            ns_log[row] = perf() - start
            if check is not None:
                cmd = check(cmd, obs)
            if observations is not None:
                observations.append(obs)
            a = cmd.a
            record(row, cmd)
        if type(a) is not np.ndarray or a.dtype != np.float64 or a.shape != (3,):
            a = np.asarray(a, dtype=np.float64).reshape(3)
        a_log[row] = a
        buf = np.empty(N_OBS)
        taken, fell = step(x, cs, a, row, ctx, logf, buf)
        physics_steps += taken
        n_done = row + 1
        if fell:
            break
    wall = time.perf_counter() - wall_start
    return LoopOutcome(n_rows=n_done, physics_steps=physics_steps, fell=fell, wall_time_s=wall,
                       observations=observations)
