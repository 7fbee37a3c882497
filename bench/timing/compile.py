"""What the first run compiles, and for how long: ``python3 -m bench.timing.compile [--commands ...] [--out DIR]``.

Runs each workload of :func:`bench.timing.compile_workloads.default_workloads` (or those ``--commands`` names)
twice in fresh subprocesses: first on an empty numba cache of its own (a temporary ``NUMBA_CACHE_DIR``; the
checkout's ``__pycache__`` is not touched), then again on the cache the first run left. Every process of a
run (the command, its pool and Dask workers) records numba's ``"numba:compile"`` events
(:mod:`bench.timing.compile_events`). Prints, and with ``--out`` writes:

* ``compile.md``: the machine, the per-command table (both runs' wall time, the compile time of the first),
  the per-kernel table (kernel, signature, self and inclusive seconds, compiled at import or at first call,
  the commands that need it), sorted by self CPU time;
* ``compile_kernels.csv``, ``compile_commands.csv``: the same tables in full (every signature, numba's own
  implementations too);
* ``compile_events.jsonl``: every record of every run, for further questions.

``docs/compile.md`` says how to read the tables and what they showed on the development machine.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Sequence

from bench.store.atomic import atomic_write_text
from bench.store.metadata import cpu_name, git_revision
from bench.timing import compile_table as tables
from bench.timing import compile_workloads as workloads
from bench.timing.compile_table import AGAIN, FIRST
from bench.timing.compile_workloads import Workload, WorkloadRun

MARKDOWN = "compile.md"
KERNELS_CSV = "compile_kernels.csv"
COMMANDS_CSV = "compile_commands.csv"
EVENTS_JSONL = "compile_events.jsonl"

DEFAULT_TIMEOUT_S = 3600.0
"""Longest a single run of a workload may take [s] before it is killed and reported as failed."""


def machine_text(runs: Sequence[WorkloadRun]) -> str:
    """One paragraph: CPU, cores, Python, numba and llvmlite versions, the load average over the runs, the
    revision and the date."""
    import llvmlite
    import numba

    loads = [v for run in runs for v in run.load_average if v == v]
    load = f"{min(loads):.1f} to {max(loads):.1f}" if loads else "unknown"
    return (f"{cpu_name()}, {os.cpu_count()} cores; Python {platform.python_version()}, numba {numba.__version__}, "
            f"llvmlite {llvmlite.__version__}; 1-minute load average {load} at the starts and ends of the runs; "
            f"revision {git_revision(workloads.ROOT)}; "
            f"{_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}.")


def _log(start: float, text: str) -> None:
    print(f"[{time.perf_counter() - start:6.0f} s] {text}", file=sys.stderr, flush=True)


def measure(chosen: Sequence[Workload], scratch: Path, *, again: bool = True, timeout_s: float | None = None,
            start: float | None = None) -> list[WorkloadRun]:
    """Run each workload on its own empty cache under ``scratch`` (and ``again`` on that cache), one line on
    stderr per run; returns every run, in order."""
    start = time.perf_counter() if start is None else start
    hook = workloads.write_hook(scratch / "hook")
    runs: list[WorkloadRun] = []
    for workload in chosen:
        place = scratch / workload.name.replace(":", "_")
        for phase in (FIRST, AGAIN) if again else (FIRST,):
            _log(start, f"{workload.name} ({phase} run) ...")
            run = workloads.run_workload(workload, place, hook, phase, timeout_s=timeout_s)
            compiles = [r for r in run.records if r.get("kind") == "compile"]
            cpu = sum(r["self_cpu_s"] for r in compiles)
            _log(start, f"{workload.name} ({phase} run): {run.wall_s:.0f} s, {len(compiles)} compiles, "
                        f"{cpu:.0f} s of compile CPU" + ("" if run.ok else f", exit {run.returncode}"))
            runs.append(run)
    return runs


def failures_text(runs: Sequence[WorkloadRun]) -> str:
    """The failed runs, each with the end of its stderr ('' when none failed)."""
    failed = [run for run in runs if not run.ok]
    if not failed:
        return ""
    parts = ["## Failed runs", ""]
    for run in failed:
        parts += [f"* `{run.workload.name}` ({run.phase} run), exit {run.returncode}:", "", "```",
                  run.stderr_tail, "```", ""]
    return "\n".join(parts)


def again_text(runs: Sequence[WorkloadRun]) -> str:
    """The kernels compiled again on a warm cache (none when numba's cache works for every kernel)."""
    seen = sorted({(r["workload"], r["kernel"], r.get("signature_short", "")) for run in runs if run.phase == AGAIN
                   for r in run.records if r.get("kind") == "compile"})
    if not seen:
        return "No kernel compiled again in a second run: every compile was loaded from the cache."
    lines = ["Compiled again in a second run (the cache did not serve them):", ""]
    lines += [f"* `{w}`: `{k}` `{s}`" for w, k, s in seen]
    return "\n".join(lines)


def report_text(runs: Sequence[WorkloadRun], machine: str, packages: Sequence[str]) -> str:
    """The whole Markdown report."""
    kernels = tables.kernel_rows(runs, packages)
    commands = tables.command_rows(runs, packages)
    described = "\n".join(f"* `{w.name}`: {w.description}" for w in dict.fromkeys(run.workload for run in runs))
    parts = [
        "# First-run compile times", "",
        f"Machine: {machine}", "",
        "Each command ran twice in fresh processes: first on an empty numba cache of its own, then again on the "
        "cache it left. Times in seconds; CPU seconds are the compiling threads' (load-independent, roughly), wall "
        "seconds grow with the machine's load. Self times exclude nested compiles of callees and cache "
        "writes; summing them counts every second once. *of it LLVM*: the part of the self CPU time spent in "
        "LLVM (code generation, optimisation); the rest is numba's typing, inlining and lowering.", "",
        "## Commands", "", described, "",
        tables.commands_markdown(commands), "",
        "## Kernels and signatures (the project's), slowest first", "",
        "Medians over the first runs that compiled each one. *compiled*: during the import of a module (an "
        "eager signature, or a call at module level), or at the first call. *needed by*: the commands whose "
        "first run compiled it.", "",
        tables.kernels_markdown(kernels), "",
        tables.numba_internal_line(kernels), "",
        again_text(runs), "",
        failures_text(runs),
    ]
    return "\n".join(parts).rstrip() + "\n"


def write_outputs(out: Path, runs: Sequence[WorkloadRun], report: str, packages: Sequence[str]) -> None:
    """``compile.md``, the two CSV files and the records, each written atomically into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / MARKDOWN, report)
    atomic_write_text(out / KERNELS_CSV, tables.to_csv(tables.kernel_rows(runs, packages)))
    atomic_write_text(out / COMMANDS_CSV, tables.to_csv(tables.command_rows(runs, packages)))
    atomic_write_text(out / EVENTS_JSONL,
                      "".join(json.dumps(r, default=str) + "\n" for run in runs for r in run.records))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python3 -m bench.timing.compile", description=__doc__.splitlines()[0])
    parser.add_argument("--commands", action="append", default=[], metavar="NAME[,NAME...]",
                        help="workloads to measure (repeatable; NAME* takes every one it starts, e.g. run:*; "
                             "default: all but the test session, see --list)")
    parser.add_argument("--out", default=None, help="directory for compile.md, the CSV files and the records")
    parser.add_argument("--once", action="store_true", help="only the first run of each workload (no second run)")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S,
                        help="seconds per run (default %(default)s)")
    parser.add_argument("--keep", action="store_true", help="keep the scratch directory (caches, outputs, stderr)")
    parser.add_argument("--list", action="store_true", help="list the workloads and exit")
    parser.add_argument("--report-from", default=None, metavar="SCRATCH",
                        help="run nothing: the report of the runs kept in SCRATCH by an earlier --keep")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    every = workloads.default_workloads()
    if args.list:
        for w in every:
            print(f"{w.name:<20} {w.description}")
        return 0
    names = [n.strip() for item in args.commands for n in item.split(",") if n.strip()]
    try:
        chosen = workloads.select(every, names) if names else [w for w in every if w.default]
    except KeyError as exc:
        print(f"error: {exc.args[0]}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    if args.report_from:
        runs = workloads.load_runs(Path(args.report_from))
    else:
        scratch = Path(tempfile.mkdtemp(prefix="grfbench-compile-"))
        try:
            runs = measure(chosen, scratch, again=not args.once, timeout_s=args.timeout, start=start)
        finally:
            if args.keep:
                _log(start, f"kept {scratch}")
            else:
                shutil.rmtree(scratch, ignore_errors=True)
    packages = workloads.project_packages()
    report = report_text(runs, machine_text(runs), packages)
    if args.out:
        write_outputs(Path(args.out), runs, report, packages)
        _log(start, f"wrote {Path(args.out) / MARKDOWN}")
    print(report)
    return 0 if all(run.ok for run in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
