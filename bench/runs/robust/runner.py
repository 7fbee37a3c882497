"""Running a robustness map: resume from what is done, run the rest on an executor, write the tables and report.

:func:`run_robust` holds the output lock (:func:`bench.store.atomic.output_lock`) the whole time and

1. reads the finished trials (``trials.parquet`` of an earlier run and the journal, :mod:`bench.runs.robust.journal`),
   keeping those whose fingerprint matches the plan's and that ran (status ``ok``): a trial that failed (an
   exception, a ``MemoryError`` of a crowded machine) is run again by every rerun, never taken as done;
2. moves a previous ``trials.parquet`` into the journal and removes the derived files (``trials.parquet``,
   ``cells.csv``, ``report.md``), then writes ``metadata.json`` without its fingerprint, so an interrupted
   map never shows old results under the new definition nor checks as current;
3. runs the remaining trials in batches (:func:`batch_size`) on the executor, journalling each batch the
   moment it returns, with a progress bar (trials done / total, estimated time left);
4. when every trial is done: ``trials.parquet``, ``cells.csv``, the report, ``metadata.json`` with the
   fingerprint and the run's timing, and removes the journal.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from bench.runs import progress as _progress
from bench.runs.compare import enforcers_metadata
from bench.runs.executors import Executor, SerialExecutor
from bench.runs.robust import journal
from bench.runs.robust.cells import cells_frame, records_from_frame, trials_frame
from bench.runs.robust.plan import REFERENCE_RATE_STEPS_PER_S, Plan, Trial
from bench.runs.robust.trial import run_batch, worker_sources
from bench.runs.warm import WarmRun, warm_cache
from bench.store.atomic import atomic_write_bytes, atomic_write_text, is_grfbench_output, output_lock
from bench.store.files import METADATA_FILE
from bench.store.logs import read_parquet_checked
from bench.store.metadata import collect_metadata, read_metadata
from plant.exceptions import GrfbenchError, InputError

TRIALS_PARQUET = "trials.parquet"
CELLS_CSV = "cells.csv"
REPORT_MD = "report.md"
ROBUST_KIND = "robust"
"""``kind`` in the ``metadata.json`` of a robustness map (other results: ``comparison``, ``sweep``, ``timing``, ...)."""

TASK_TARGET_S = 0.5
"""Work per task the automatic batch size aims at [s]: the per-task cost of a pool or a Dask worker (a few
milliseconds, docs/benchmark.md) is then about 1 % of it."""

TASKS_PER_WORKER_MIN = 4
"""The automatic batch size leaves at least this many tasks per worker, so the load stays balanced."""

TRIAL_LINE_EVERY_S = 5.0
"""Shortest interval between two phase lines of the trials [s] (the last line excepted)."""


class WorkerSourcesError(GrfbenchError):
    """A worker ran other grfbench sources than the command (a cluster with another version installed)."""


@dataclass
class RobustOutcome:
    """What :func:`run_robust` did.

    Attributes
    ----------
    total, ran, reused, failed : int
        Trials planned, run now, taken from an earlier run, and failed (in all).
    retried : int
        Of those run now, the trials an earlier run of the same definition had recorded as failed.
    elapsed_s : float
        Wall time of this invocation's trials [s] (from the first submission to the last result).
    command_cpu_s : float
        CPU time of this process over the same span [s] (submission, result handling, journal; with a
        LocalCluster also its scheduler and nannies, which run in this process).
    trial_wall_s, trial_loop_s, trial_cpu_s : float
        Sum over the trials run now of their whole time, of their closed loop's time and of their worker's CPU
        time [s].
    workers : int
    batch : int
    executor : str
    cells, trials : DataFrame
    """

    total: int = 0
    ran: int = 0
    reused: int = 0
    failed: int = 0
    retried: int = 0
    elapsed_s: float = 0.0
    command_cpu_s: float = 0.0
    trial_wall_s: float = 0.0
    trial_loop_s: float = 0.0
    trial_cpu_s: float = 0.0
    workers: int = 1
    batch: int = 1
    executor: str = ""
    cells: Any = field(default=None, repr=False)
    trials: Any = field(default=None, repr=False)

    def timing(self) -> dict[str, Any]:
        """The timing record stored in ``metadata.json`` (``robust_timing``) and shown in the report."""
        per_trial = self.elapsed_s * self.workers / self.ran if self.ran else math.nan
        loop = self.trial_loop_s / self.ran if self.ran else math.nan
        wall = self.trial_wall_s / self.ran if self.ran else math.nan
        return {
            "executor": self.executor, "workers": self.workers, "batch": self.batch, "trials_run": self.ran,
            "trials_reused": self.reused, "trials_retried": self.retried, "elapsed_s": self.elapsed_s,
            "worker_seconds_per_trial": per_trial, "trial_wall_s_mean": wall, "trial_loop_s_mean": loop,
            "trial_cpu_share": self.trial_cpu_s / self.trial_wall_s if self.trial_wall_s > 0 else math.nan,
            "command_cpu_s_per_trial": self.command_cpu_s / self.ran if self.ran else math.nan,
            "throughput_trials_per_s": self.ran / self.elapsed_s if self.elapsed_s > 0 else math.nan,
        }


def batch_size(plan: Plan, todo: int, workers: int) -> int:
    """Trials per task: enough for :data:`TASK_TARGET_S` of work at :data:`REFERENCE_RATE_STEPS_PER_S`, but at
    least :data:`TASKS_PER_WORKER_MIN` tasks per worker."""
    estimate_s = plan.physics_steps_per_trial() / REFERENCE_RATE_STEPS_PER_S
    size = max(1, math.ceil(TASK_TARGET_S / max(estimate_s, 1e-6)))
    cap = max(1, todo // (TASKS_PER_WORKER_MIN * max(1, workers)))
    return int(min(size, cap))


def run_robust(plan: Plan, out_dir: str | Path, *, executor: Executor | None = None, batch: int | None = None,
               progress: bool = False, command: str = "", figures: bool = True) -> RobustOutcome:
    """Run every trial of ``plan`` not already done, then write the tables and the report into ``out_dir``.

    Parameters
    ----------
    plan : Plan
        From :func:`bench.runs.robust.plan.make_plan`.
    out_dir : path
        New, empty, or a previous grfbench output.
    executor : Executor, optional
        Where the trials run (default: this process). Not closed here.
    batch : int, optional
        Trials per task (default :func:`batch_size`).
    progress : bool
        A progress bar on stderr.
    command : str
        The command line, for the metadata.
    figures : bool
        Draw the figures.
    """
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int) or batch < 1):
        raise InputError("--batch", batch, "an integer >= 1")
    out = Path(out_dir)
    executor = executor or SerialExecutor()
    with output_lock(out):
        if out.exists() and not is_grfbench_output(out):
            raise InputError("--out", str(out),
                             "a new directory, an empty one or a previous grfbench output (metadata.json)")
        _check_same_kind(out)
        out.mkdir(parents=True, exist_ok=True)
        return _run_locked(plan, out, executor, batch, progress, command, figures)


def _check_same_kind(out: Path) -> None:
    """Refuse an ``out`` that holds a result of another kind (``metadata.json`` ``kind`` other than ``robust``: a
    comparison's summary and logs would stay beside the map's tables, and ``grfbench report`` would read the mixture
    as a map). A map is resumed in place, so it is never swapped in whole; the other result is kept as it is."""
    metadata = out / METADATA_FILE
    if not metadata.is_file():
        return
    kind = read_metadata(out).get("kind")
    if kind != ROBUST_KIND:
        raise InputError("--out", str(out), "a new directory, an empty one or a previous robustness map (this one "
                         f"holds a result of kind {kind!r}, says its {METADATA_FILE}: choose another --out or "
                         "remove it first)")


def _finished(out: Path, plan: Plan) -> tuple[dict[str, dict[str, Any]], int]:
    """Records of the plan's trials that ran (status ``ok``, matching fingerprint) from ``trials.parquet`` and the
    journal, and how many other trials of the plan were recorded only as failed (they run again)."""
    table = out / TRIALS_PARQUET
    if table.is_file():
        with contextlib.suppress(GrfbenchError, OSError, ValueError):
            previous = records_from_frame(read_parquet_checked(table))
            if previous:
                journal.write_records(out, list(previous.values()))  # kept before the table is removed
    journalled, _ = journal.read_records(out)
    wanted = {t.trial_id: t.fingerprint for t in plan.trials}
    current = [r for r in journalled if wanted.get(str(r["trial_id"])) == r.get("fingerprint")]
    done = journal.by_id(r for r in current if r.get("status") == "ok")  # an ok record wins, whatever file holds it
    failed_before = {str(r["trial_id"]) for r in current} - set(done)
    return done, len(failed_before)


def _run_locked(plan: Plan, out: Path, executor: Executor, batch: int | None, progress: bool, command: str,
                figures: bool) -> RobustOutcome:
    from bench.report import robust as report

    done, retried = _finished(out, plan)
    for derived in (TRIALS_PARQUET, CELLS_CSV, REPORT_MD):
        with contextlib.suppress(FileNotFoundError):
            (out / derived).unlink()
    metadata = collect_metadata(
        scenario_name=str(getattr(plan.scenario, "name", "") or plan.scenario_arg),
        scenario_text=plan.scenario.to_toml_text(),
        extra={
            "kind": ROBUST_KIND,
            "command": command,
            "overrides": dict(plan.overrides),
            "robust": plan.definition(),
            "enforcers": enforcers_metadata(plan.enforcers),
            "mu_s": float(plan.scenario.ground.mu_s),
            "randomize": plan.scenario.randomize.describe(),
        },
    )
    report.write_metadata(out, {k: v for k, v in metadata.items() if k != "fingerprint"})

    todo = [t for t in plan.trials if t.trial_id not in done]
    size = batch or batch_size(plan, len(todo), executor.workers)
    tasks: list[list[Trial]] = [todo[i:i + size] for i in range(0, len(todo), size)]
    outcome = RobustOutcome(total=len(plan.trials), ran=len(todo), reused=len(plan.trials) - len(todo),
                            retried=retried, workers=executor.workers, batch=size, executor=executor.description)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(plan.trials), initial=len(plan.trials) - len(todo), desc="robust trials", unit="trial",
                   smoothing=0.05)
    if todo and executor.shares_cache:  # local workers then load the kernels this process compiles once
        warm_cache((WarmRun(t.name, t.options, t.scenario, t.overrides, t.runner) for t in todo), progress=progress)
    expected_sources = worker_sources()
    lines = _TrialLines(plan, outcome)
    start, cpu_start = time.perf_counter(), time.process_time()
    try:
        for _, records in executor.map_unordered(run_batch, tasks):
            for record in records:
                if record.get("sources") != expected_sources:
                    raise WorkerSourcesError(
                        f"worker {record.get('worker', '?')} runs other grfbench sources than this command "
                        f"(digest {str(record.get('sources'))[:12]}, here {expected_sources[:12]}): install the same "
                        "grfbench on every worker; nothing it ran was kept")
            journal.write_records(out, records)
            for record in records:
                done[str(record["trial_id"])] = record
                outcome.trial_wall_s += float(record.get("wall_time_s") or 0.0)
                loop = record.get("loop_time_s")
                outcome.trial_loop_s += float(loop) if loop is not None and math.isfinite(float(loop)) else 0.0
                outcome.trial_cpu_s += float(record.get("cpu_time_s") or 0.0)
            lines.done(records)
            if bar is not None:
                bar.update(len(records))
    finally:
        outcome.elapsed_s = time.perf_counter() - start
        outcome.command_cpu_s = time.process_time() - cpu_start
        if bar is not None:
            bar.close()

    trials = trials_frame(plan, done)
    cells = cells_frame(plan, trials)
    outcome.failed = int((trials["status"] != "ok").sum())
    outcome.trials, outcome.cells = trials, cells
    _write_parquet(out / TRIALS_PARQUET, trials)
    atomic_write_text(out / CELLS_CSV, cells.to_csv(index=False))
    metadata["robust_timing"] = outcome.timing()
    _progress.phase("report and figures ..." if figures else "report ...")
    report.write_report(out, cells=cells, trials=trials, metadata=metadata, figures=figures)
    report.write_metadata(out, metadata)
    journal.clear(out)
    _progress.phase(f"report written to {out}")
    return outcome


class _TrialLines:
    """The phase lines of the trials: what is to run, then one line at every tenth of the trials to run (and at
    the last), never more often than :data:`TRIAL_LINE_EVERY_S` apart except the last."""

    def __init__(self, plan: Plan, outcome: RobustOutcome):
        self.todo, self.finished, self.failed, self.next_fraction = outcome.ran, 0, 0, 0.1
        self.last_s = time.perf_counter()
        what = f"robust {getattr(plan.scenario, 'name', '') or plan.scenario_arg}"
        again = f" ({outcome.retried} of them failed before)" if outcome.retried else ""
        _progress.phase(f"{what}: {outcome.total} trials, {outcome.reused} already done, {outcome.ran} to run{again} "
                        f"on {outcome.executor} (batches of {outcome.batch})")

    def done(self, records: list[dict[str, Any]]) -> None:
        """Count a finished batch; say so when a tenth more is done."""
        self.finished += len(records)
        self.failed += sum(1 for r in records if r.get("status") != "ok")
        now = time.perf_counter()
        last = self.finished >= self.todo
        if last or (self.finished >= self.next_fraction * self.todo and now - self.last_s >= TRIAL_LINE_EVERY_S):
            _progress.phase(f"trials {self.finished} of {self.todo} ({100 * self.finished / self.todo:.0f} %), "
                            f"{self.failed} failed")
            self.last_s = now
            while self.next_fraction * self.todo <= self.finished:
                self.next_fraction += 0.1


def _write_parquet(path: Path, frame: pd.DataFrame) -> None:
    import io

    buffer = io.BytesIO()
    frame.to_parquet(buffer, index=False)
    atomic_write_bytes(path, buffer.getvalue())


def describe_outcome(outcome: RobustOutcome, out: str | Path) -> str:
    """The command's last line."""
    timing = outcome.timing()
    again = f" ({outcome.retried} of them failed before)" if outcome.retried else ""
    parts = [f"wrote {Path(out) / REPORT_MD}: {outcome.ran} trials run{again}, {outcome.reused} already done, "
             f"{outcome.failed} failed" + (" (run the command again to retry them)" if outcome.failed else "")]
    if outcome.ran:
        parts.append(f"{outcome.elapsed_s:.1f} s on {outcome.executor} (batches of {outcome.batch}; "
                     f"{timing['worker_seconds_per_trial']:.3f} worker-s per trial, "
                     f"loop {timing['trial_loop_s_mean']:.3f} s)")
    return "; ".join(parts)
