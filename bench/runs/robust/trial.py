"""What a worker runs: one trial (a closed-loop run) or a batch of them, returned as plain records.

The records travel back to the command that submitted them (in this process, from a local pool or from
a Dask worker on another machine), which alone writes files: workers need no shared file system.
A trial that raises is recorded as ``failed`` with its error, and the batch goes on; only an interrupt
stops it. Each record carries the digest of the sources the worker ran
(:func:`bench.store.fingerprint.sources_digest`), so a worker running other code than the command is caught.
"""

from __future__ import annotations

import functools
import os
import socket
import time
from typing import Any, Sequence

from bench.runs.robust.plan import Trial
from bench.store.fingerprint import sources_digest

#: Columns of ``trials.parquet`` that measure time or place (machine load, not the closed-loop result):
#: the trial's wall time, loop time and CPU time, the worker, and the summary's timing metrics.
TIMING_COLUMNS: tuple[str, ...] = (
    "wall_time_s", "loop_time_s", "cpu_time_s", "worker", "compute_median_us", "compute_p95_us", "compute_p99_us",
    "compute_max_us", "solver_internal_median_us", "loop_steps_per_s", "realtime_factor",
)


@functools.lru_cache(maxsize=1)
def worker_sources() -> str:
    """The sources digest of the code this process runs (hashed once per process)."""
    return sources_digest()


def run_trial(trial: Trial) -> dict[str, Any]:
    """Run one trial; never raises for a failed run (only for an interrupt).

    Returns
    -------
    dict
        ``trial_id``, ``fingerprint``, ``status`` (``ok`` / ``failed``), ``error``, ``summary`` (the run's
        :func:`bench.analysis.metrics.summarize` dict, empty when failed), ``wall_time_s`` (the whole trial: scenario,
        enforcer, loop, log and summary), ``loop_time_s`` (the closed loop alone) and ``cpu_time_s`` (the
        worker process's CPU time over the whole trial: below ``wall_time_s`` when the machine is busy) [s],
        ``worker`` (``host:pid``) and ``sources``.
    """
    import governors  # imported (the first time: a worker's start-up) before the trial's clock starts
    from bench.loop.run import run as harness_run

    start, cpu_start = time.perf_counter(), time.process_time()
    record: dict[str, Any] = {"trial_id": trial.trial_id, "fingerprint": trial.fingerprint}
    try:
        scenario = trial.scenario.with_overrides(trial.overrides) if trial.overrides else trial.scenario
        enforcer = governors.make(trial.name, **trial.options)
        if trial.runner is None:  # the summary alone: the log's frame is never built (bench.run's keep_log)
            result = harness_run(scenario, enforcer, keep_log=False)
        else:
            result = trial.runner(scenario, enforcer)
        record.update(status="ok", error="", summary=dict(result.summary),
                      loop_time_s=float(getattr(result, "wall_time_s", float("nan"))))
    except Exception as exc:  # recorded; the other trials go on
        record.update(status="failed", error=f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:500], summary={},
                      loop_time_s=float("nan"))
    record["wall_time_s"] = time.perf_counter() - start
    record["cpu_time_s"] = time.process_time() - cpu_start
    record["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    record["sources"] = worker_sources()
    return record


def run_batch(trials: Sequence[Trial]) -> list[dict[str, Any]]:
    """:func:`run_trial` for each trial of a task, in order."""
    return [run_trial(trial) for trial in trials]
