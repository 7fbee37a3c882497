"""The executors' speed on one machine: per-trial overhead and scaling from one worker to two.

``python -m bench.runs.robust.speed [--trials N] [--rounds R] [--steps S]`` runs the same robustness map (the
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

``--out DIR`` also writes ``DIR/benchmark.csv`` (the table, one row per executor) and ``DIR/benchmark.md``
(the table, the machine's load average before and after, the targets and what limits the scaling, every
figure computed from the table), so the committed numbers come from a command, not from hand.
"""

from __future__ import annotations

import argparse
import logging
import os
import platform
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from bench.runs.executors import DaskExecutor, Executor, ProcessExecutor, SerialExecutor
from bench.runs.robust.plan import make_plan
from bench.runs.robust.runner import run_robust
from bench.scenario import load_scenario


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
                     "overhead_pct": 100.0 * (med["worker_seconds_per_trial"] - med["trial_wall_s_mean"])
                     / med["trial_loop_s_mean"],
                     "harness_pct": 100.0 * (med["trial_wall_s_mean"] - med["trial_loop_s_mean"])
                     / med["trial_loop_s_mean"]})
    by_name = {r["executor"]: r for r in rows}
    for kind in ("pool", "dask"):
        by_name[f"{kind} x2"]["speedup"] = by_name[f"{kind} x2"]["trials_per_s"] / by_name[f"{kind} x1"]["trials_per_s"]
    return rows


KEYS = ("executor", "batch", "elapsed_s", "worker_s_per_trial", "trial_wall_s", "loop_s", "trials_per_s", "cpu_share",
        "command_cpu_pct", "overhead_pct", "harness_pct", "speedup")
"""The columns of the table (``benchmark.csv``), in order."""

OVERHEAD_TARGET_PCT = 10.0
"""Issue 10's target: per-trial overhead of ``--jobs 2`` and a 2-worker LocalCluster within 10 % of the loop time."""
SPEEDUP_TARGET = 1.7
"""Issue 10's target: two workers' throughput at least 1.7 x one worker's."""


def write_outputs(rows: Sequence[dict[str, Any]], out: Path, *, command: str, load_before: Sequence[float],
                  load_after: Sequence[float], started: str, seconds: float) -> None:
    """``out/benchmark.csv`` and ``out/benchmark.md`` from the rows of :func:`measure`.

    Parameters
    ----------
    load_before, load_after : sequence of 3 floats
        ``os.getloadavg()`` before and after the measurement (1, 5, 15 min).
    started : str
        UTC time the measurement started (ISO 8601).
    seconds : float
        Its duration [s].
    """
    import pandas as pd

    out.mkdir(parents=True, exist_ok=True)
    frame = pd.DataFrame([{k: row.get(k, float("nan")) for k in KEYS} for row in rows])
    frame.to_csv(out / "benchmark.csv", index=False, float_format="%.6g")
    by = {r["executor"]: r for r in rows}

    def fmt(v: Any, digits: int = 3) -> str:
        return f"{v:.{digits}g}" if isinstance(v, float) else str(v)

    lines = [
        "# Robustness maps: the executors' speed",
        "",
        f"`{command}` (`bench/runs/robust/speed.py`), {started}, {seconds / 60:.1f} min, on {os.cpu_count()} CPUs "
        f"({platform.processor() or platform.machine()}), Python {platform.python_version()}.",
        f"Load average (1, 5, 15 min) before: {', '.join(f'{v:.2f}' for v in load_before)}; after: "
        f"{', '.join(f'{v:.2f}' for v in load_after)}.",
        "",
        "The same map (the `short` scenario, a randomised CoM offset, `none` and `erg`, 3 friction values) on each "
        "executor, each started and warmed up before its map and closed after it, rounds in rotating order; "
        "medians over the rounds. Every trial records its own wall, loop and CPU time, so the overheads are "
        "measured within one run (the module docstring defines every column).",
        "",
        "| " + " | ".join(KEYS) + " |",
        "|" + "|".join([":--"] + ["--:"] * (len(KEYS) - 1)) + "|",
    ]
    for row in rows:
        lines.append("| " + " | ".join(fmt(row.get(k, "")) for k in KEYS) + " |")
    lines += ["", "## Against the targets", ""]
    for name in ("pool x2", "dask x2"):
        r = by[name]
        verdict = "within" if r["overhead_pct"] <= OVERHEAD_TARGET_PCT else "above"
        lines.append(f"* Overhead, {name}: {r['overhead_pct']:.2f} % of the loop time ({verdict} the "
                     f"{OVERHEAD_TARGET_PCT:g} % target); the run's own cost outside its loop (scenario, enforcer, "
                     f"log, summary), the same on every executor: {r['harness_pct']:.1f} %.")
    for kind in ("pool", "dask"):
        two, one = by[f"{kind} x2"], by[f"{kind} x1"]
        ratio = two["speedup"]
        share = two["cpu_share"] / one["cpu_share"] if one["cpu_share"] > 0 else float("nan")
        verdict = "meets" if ratio >= SPEEDUP_TARGET else "misses"
        lines.append(f"* Throughput, {kind}: 2 workers {ratio:.2f}x 1 worker ({verdict} the {SPEEDUP_TARGET:g}x "
                     f"target). A trial's worker got {one['cpu_share']:.2f} of a core alone and {two['cpu_share']:.2f} "
                     f"with two workers (CPU time over wall time): divided by that ratio ({share:.2f}) the scaling "
                     f"is {ratio / share:.2f}x, what two free cores would give (an approximation).")
    lines += ["", "What limits the scaling, from the table: "
              "2x would need each of two workers to run a trial as fast as one alone, at no overhead."]
    for kind in ("pool", "dask"):
        two, one = by[f"{kind} x2"], by[f"{kind} x1"]
        slower = two["trial_wall_s"] / one["trial_wall_s"]
        ideal = 2.0 / slower / (1.0 + two["overhead_pct"] / 100.0 * two["loop_s"] / two["trial_wall_s"])
        lines.append(f"* {kind}: a trial took {slower:.2f}x its one-worker wall time with two workers running "
                     "(CPU share "
                     f"{two['cpu_share']:.2f}: below 1, other jobs took CPU; near 1, the two logical CPUs share one "
                     f"core's resources), and the overhead adds {two['overhead_pct']:.1f} % of the loop: together "
                     f"they allow {ideal:.2f}x, against {two['speedup']:.2f}x measured.")
    lines += ["", f"The machine has {os.cpu_count()} logical CPUs, shared with other jobs (the load average above); "
              "the command's own CPU (`command_cpu_pct`: result handling, journal, and a LocalCluster's scheduler and "
              "nannies, which run in the command's process) competes with the workers for them.", ""]
    (out / "benchmark.md").write_text("\n".join(lines), encoding="utf-8")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.runs.robust.speed", description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=8, help="trials per cell and enforcer (3 cells, 2 enforcers)")
    parser.add_argument("--rounds", type=int, default=3, help="timed rounds per executor (medians)")
    parser.add_argument("--steps", type=int, default=4, help="trot steps per trial (run.n_steps)")
    parser.add_argument("--out", type=Path, default=None, help="write DIR/benchmark.csv and DIR/benchmark.md")
    args = parser.parse_args(argv)
    for name in ("trials", "rounds", "steps"):
        if getattr(args, name) < 1:
            print(f"error: --{name} = {getattr(args, name)} is not allowed: expected an integer >= 1", file=sys.stderr)
            return 2
    logging.disable(logging.INFO)  # several clusters start and stop: no INFO lines
    load_before, start = os.getloadavg(), time.time()
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime(start))
    rows = measure(args.trials, args.rounds, args.steps)
    if args.out is not None:
        command = "python -m bench.runs.robust.speed " + " ".join(
            f"--{k} {getattr(args, k)}" for k in ("trials", "rounds", "steps")) + f" --out {args.out}"
        write_outputs(rows, args.out, command=command, load_before=load_before, load_after=os.getloadavg(),
                      started=started, seconds=time.time() - start)
    keys = list(KEYS)
    print(" | ".join(keys))
    for row in rows:
        print(" | ".join(f"{row[k]:.3g}" if isinstance(row.get(k), float) else str(row.get(k, "")) for k in keys))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
