"""Compile the kernels most tests share once, in two processes, before pytest's workers start (first run only).

On an empty numba cache both xdist workers start with closed-loop tests and each compiles the plant's, the loop's
and the ERG's kernels itself, at the same time: the same minute of compile CPU spent twice. ``tests/conftest.py``
calls :func:`warm_before_workers` from ``pytest_configure`` in the controlling process; when
:func:`bench.runs.progress.first_run` says the cache is empty it runs :data:`GROUPS` (two groups that share no
kernel: the plant, the loop and the MPC in one short closed loop; the ERG's and the compiled QP's kernels, which
compile when the enforcers are built) in two processes at once, waits for both, and the workers then load the
kernels from the cache. It writes nothing but numba's cache (atomically, by numba) and decides no result: a group
that fails prints one line and the tests compile what they need themselves. ``GRFBENCH_TEST_WARM=0`` turns it
off; a warm cache costs one directory scan.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ENV_SWITCH = "GRFBENCH_TEST_WARM"
"""Environment variable: ``0`` turns the session warm-up off."""

ROOT = Path(__file__).resolve().parents[2]

_LOOP_GROUP = (
    "import governors\n"
    "from bench.loop.run import run\n"
    "from bench.runs.warm import warm_scenario\n"
    "from bench.scenario import load_scenario\n"
    "scenario = warm_scenario(load_scenario('short'))\n"
    "for label in ('none', 'mpc'):\n"
    "    run(scenario, governors.make(label))\n"
)
_ENFORCER_GROUP = (
    "import governors\n"
    "for label in ('erg', 'erg_recover', 'qp:gi_numba'):\n"
    "    governors.make(label)\n"
)
GROUPS = {"plant, loop and MPC": _LOOP_GROUP, "ERG and compiled QP": _ENFORCER_GROUP}
"""The warm-up groups: a name and the code one process runs."""


def wanted(environ=os.environ) -> bool:
    """Whether to warm: not switched off, and :func:`bench.runs.progress.first_run` says the kernels compile."""
    if environ.get(ENV_SWITCH, "1") == "0":
        return False
    from bench.runs import progress

    return progress.first_run()


def warm_before_workers() -> float:
    """Run :data:`GROUPS` in parallel processes when :func:`wanted`; return the wall seconds (0.0 if not run)."""
    if not wanted():
        return 0.0
    start = time.perf_counter()
    print(f"\ntests: empty numba cache: compiling the shared kernels once, {len(GROUPS)} processes in parallel ...",
          file=sys.stderr, flush=True)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, (str(ROOT), os.environ.get("PYTHONPATH")))))
    children = {name: subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=env, stdin=subprocess.DEVNULL,
                                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                for name, code in GROUPS.items()}
    try:
        for name, child in children.items():
            _, err = child.communicate()
            if child.returncode != 0:
                last = (err.strip().splitlines() or ["no message"])[-1]
                print(f"tests: warning: warming {name} failed (exit {child.returncode}: {last[:200]}); the tests "
                      "compile it themselves", file=sys.stderr)
    finally:
        for child in children.values():
            if child.poll() is None:
                child.kill()
                child.wait()
    seconds = time.perf_counter() - start
    print(f"tests: shared kernels compiled in {seconds:.0f} s", file=sys.stderr, flush=True)
    return seconds
