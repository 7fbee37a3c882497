"""Warm the numba cache on two cores before the test workers start, on a first run (an empty cache).

Each pytest-xdist worker compiles every kernel it calls that is not cached yet, and at the start of a run on a
fresh clone the two workers need the same kernels at the same time: each compiles the plant, the loops and the
enforcers' steps itself (the slowest tests' set-up was their compile: 147 s and 138 s, ``--durations``). So when
``pytest -n 2`` (or more) starts on an empty cache, the controller first runs ``python3 -m
bench.runs.warm_background`` twice, side by side, over groups of shortened runs chosen to share few kernels: the
HROM with ``none``, ``erg``, ``qp:gi_numba`` (the plant, the loop, the ERG's and the QP's steps, their episodes), and
MuJoCo with ``erg_dsm``, ``mpc:gi_numba``, ``none`` (the DSM's and the MPC's steps, compiled first, while the other
process compiles the plant, then MuJoCo's step and episodes). Then the workers start and load what the two wrote.

Nothing here decides a test: a warm-up that fails or runs past :data:`WARM_TIMEOUT_S` is stopped with one line on
the terminal and the workers compile what it did not, as they did before. ``GRFBENCH_PARALLEL_COMPILE=0`` turns it
off (as it does the first run's background compile, :mod:`bench.runs.warm_background`).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WARM_TIMEOUT_S = 600.0
"""Longest the warm-up may take [s] before it is stopped (it takes about 1.5 min on an AMD EPYC core pair)."""

GROUPS: tuple[tuple[dict, tuple[str, ...]], ...] = (
    ({}, ("none", "erg", "qp:gi_numba")),
    ({"plant.backend": "mujoco"}, ("erg_dsm", "mpc:gi_numba", "none")),
)
"""Each warm-up process: the overrides of ``paper`` it runs on and its labels, in order."""


def wanted(config) -> bool:
    """A controller (not a worker) with two or more xdist workers, an empty numba cache, the switch not off."""
    from bench.runs import progress
    from bench.runs.warm_background import ENV_SWITCH

    if hasattr(config, "workerinput") or os.environ.get(ENV_SWITCH, "1") == "0":
        return False
    workers = config.getoption("numprocesses", None) if config.pluginmanager.hasplugin("xdist") else None
    try:
        many = workers is not None and (workers == "auto" or int(workers) >= 2)
    except (TypeError, ValueError):
        many = False
    return many and progress.first_run()


def warm_before_workers(config) -> None:
    """Run the :data:`GROUPS` side by side and wait for both (the module docstring), when :func:`wanted`."""
    if not wanted(config):
        return
    from bench.runs.lifeline import start_tied, stop_tied
    from bench.scenario import load_scenario

    reporter = config.pluginmanager.get_plugin("terminalreporter")
    say = reporter.write_line if reporter is not None else (lambda text: print(text, file=sys.stderr))
    start = time.perf_counter()
    say("warming the numba cache on two cores before the workers start (first run) ...")
    with tempfile.TemporaryDirectory(prefix="grfbench-warm-suite-") as scratch:
        children = []
        for k, (overrides, labels) in enumerate(GROUPS):
            path = Path(scratch) / f"scenario_{k}.toml"
            path.write_text(load_scenario("paper").with_overrides(overrides).to_toml_text())
            log = open(Path(scratch) / f"stderr_{k}.txt", "w")
            children.append((start_tied([sys.executable, "-m", "bench.runs.warm_background", str(path), *labels],
                                        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log), log))
        for k, (child, log) in enumerate(children):
            try:
                child.wait(timeout=max(1.0, WARM_TIMEOUT_S - (time.perf_counter() - start)))
            except subprocess.TimeoutExpired:  # stopped (its group killed): the workers compile the rest
                stop_tied([child])
                child.wait()
            log.close()
            if child.returncode != 0:
                lines = (Path(scratch) / f"stderr_{k}.txt").read_text(errors="replace").splitlines()
                say(f"warning: warm-up {k} ended with {child.returncode} ({(lines or ['no message'])[-1][:200]}); "
                    "the workers compile its kernels themselves")
    say(f"warmed in {time.perf_counter() - start:.0f} s")
