"""The executors' speed on one machine: per-trial overhead and scaling from one worker to two.

``python -m bench.robust.speed [--trials N] [--rounds R] [--steps S]`` runs the same robustness map (the
``short`` scenario with ``S`` trot steps, a randomised CoM offset, ``none`` and ``erg``, ``N`` trials on three
friction values) on every executor: serial, a local pool and a Dask LocalCluster, each with one and with
two workers, each started (and warmed up: imports and the numba cache loaded in every worker) before the
clock starts and closed after its map. The rounds rotate the order of the executors, and the table reports
medians over the rounds, so that the load of a shared machine falls on all of them alike.

Per executor: ``elapsed_s`` (the trials of one map, first submission to last result, journal writes
included), ``worker_s_per_trial`` (elapsed x workers / trials: what a trial costs a worker),
``trial_wall_s`` and ``loop_s`` (mean whole run and closed loop of a trial, measured inside it, in the same
window), ``overhead_pct``: ``(worker_s_per_trial - trial_wall_s) / loop_s`` in percent, the time a worker
spends per trial on anything but the trial (submission, transfer, result handling, journal, idle at the
end), relative to the loop time; ``harness_pct``: ``(trial_wall_s - loop_s) / loop_s``, the run's own cost
outside its loop (scenario, enforcer, log table, summary), the same for every executor. ``speedup`` is the
throughput of the two-worker executor over its one-worker twin; ``cpu_share`` the CPU time a trial's worker
got over its wall time (1 on an idle core, below 1 when other processes take the cores); ``command_cpu_pct``
the command's own CPU time per trial (serial: the trials themselves; otherwise result handling and journal,
and a LocalCluster's scheduler) over the loop time. On a machine shared with other jobs the
absolute times move with the load; the two overheads, each measured within one run, much less.
"""

from __future__ import annotations

import argparse
import logging
import statistics
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from ..executors import DaskExecutor, Executor, ProcessExecutor, SerialExecutor
from ..scenario import load_scenario
from .plan import make_plan
from .runner import run_robust


@dataclass(frozen=True)
class _Spec:
    label: str
    name: str
    options: dict[str, Any] = field(default_factory=dict)


def _plan(trials: int, steps: int, seed: int):
    overrides = {"randomize.com_offset_m": [0.0, 0.03, 0.0], "run.n_steps": steps}
    scenario = load_scenario("short").with_overrides(overrides)
    specs = [_Spec("none", "none"), _Spec("erg", "erg")]
    return make_plan(scenario=scenario, scenario_arg="short", overrides=overrides, vary=["ground.mu_s=0.2:0.4:0.1"],
                     enforcers=specs, trials=trials, seed=seed)


_EXECUTORS: dict[str, Callable[[], Executor]] = {
    "serial": SerialExecutor,
    "pool x1": lambda: ProcessExecutor(1),
    "pool x2": lambda: ProcessExecutor(2),
    "dask x1": lambda: DaskExecutor(None, 1),
    "dask x2": lambda: DaskExecutor(None, 2),
}


def measure(trials: int = 8, rounds: int = 3, steps: int = 4) -> list[dict[str, float | str]]:
    """Run the map ``rounds`` times on each executor; one row of medians per executor (see the module docstring).

    Each measurement starts its executor, warms it up on a small map (imports and the numba cache loaded in
    every worker), times the map and closes it, so that no other executor's processes (a LocalCluster's
    scheduler and nannies live in this process) run beside it.
    """
    samples: dict[str, list[dict[str, float]]] = {name: [] for name in _EXECUTORS}
    names = list(_EXECUTORS)
    with tempfile.TemporaryDirectory(prefix="grfbench-speed-") as tmp:
        for round_index in range(rounds):
            order = names[round_index % len(names):] + names[:round_index % len(names)]
            for name in order:
                with _EXECUTORS[name]() as executor:
                    tag = f"{name.replace(' ', '_')}-{round_index}"
                    run_robust(_plan(2, steps, seed=10_000 + round_index), Path(tmp) / f"warm-{tag}", executor=executor,
                               figures=False)
                    plan = _plan(trials, steps, seed=round_index)  # new draws: nothing is reused from a round before
                    samples[name].append(run_robust(plan, Path(tmp) / tag, executor=executor, figures=False).timing())
    executors = _EXECUTORS
    rows = []
    for name in executors:
        med = {key: statistics.median(float(s[key]) for s in samples[name])
               for key in ("elapsed_s", "worker_seconds_per_trial", "trial_wall_s_mean", "trial_loop_s_mean",
                           "throughput_trials_per_s", "trial_cpu_share", "command_cpu_s_per_trial")}
        rows.append({"executor": name, "batch": samples[name][0]["batch"], "elapsed_s": med["elapsed_s"],
                     "worker_s_per_trial": med["worker_seconds_per_trial"], "trial_wall_s": med["trial_wall_s_mean"],
                     "loop_s": med["trial_loop_s_mean"], "trials_per_s": med["throughput_trials_per_s"],
                     "cpu_share": med["trial_cpu_share"],
                     "command_cpu_pct": 100.0 * med["command_cpu_s_per_trial"] / med["trial_loop_s_mean"],
                     "overhead_pct": 100.0 * (med["worker_seconds_per_trial"] - med["trial_wall_s_mean"]) / med["trial_loop_s_mean"],
                     "harness_pct": 100.0 * (med["trial_wall_s_mean"] - med["trial_loop_s_mean"]) / med["trial_loop_s_mean"]})
    by_name = {r["executor"]: r for r in rows}
    for kind in ("pool", "dask"):
        by_name[f"{kind} x2"]["speedup"] = by_name[f"{kind} x2"]["trials_per_s"] / by_name[f"{kind} x1"]["trials_per_s"]
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.robust.speed", description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=8, help="trials per cell and enforcer (3 cells, 2 enforcers)")
    parser.add_argument("--rounds", type=int, default=3, help="timed rounds per executor (medians)")
    parser.add_argument("--steps", type=int, default=4, help="trot steps per trial (run.n_steps)")
    args = parser.parse_args(argv)
    logging.disable(logging.INFO)  # several clusters start and stop: no INFO lines
    rows = measure(args.trials, args.rounds, args.steps)
    keys = ["executor", "batch", "elapsed_s", "worker_s_per_trial", "trial_wall_s", "loop_s", "trials_per_s", "cpu_share", "command_cpu_pct", "overhead_pct", "harness_pct",
            "speedup"]
    print(" | ".join(keys))
    for row in rows:
        print(" | ".join(f"{row[k]:.3g}" if isinstance(row.get(k), float) else str(row.get(k, "")) for k in keys))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
