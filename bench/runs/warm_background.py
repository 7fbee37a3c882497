"""On a first run, compile the plant's and the MPC's kernels in a second process while this one compiles the ERG's.

A first ``grfbench compare --scenario paper`` on an empty numba cache spends about half its time compiling
(``python3 -m bench.timing.compile --commands compare``: 52 of 102 s on an AMD EPYC, family 26): 24 CPU s for
the ERG's and the compiled QP's kernels when :func:`bench.loop.enforcers.parse_enforcers` builds every enforcer,
then 20 s for the plant and the closed loop at the first run and 7 s for the MPC's kernels at the first MPC run,
one after the other on one core. These groups share no kernel, and the machine has a second core. So, when
:func:`bench.runs.progress.first_run` says the cache is empty and there are two cores or more,
:func:`background_warmup` starts ``python3 -m bench.runs.warm_background SCENARIO.toml LABEL ...`` first: it runs
one very short closed loop (:func:`bench.runs.warm.warm_scenario`) without enforcement (the plant's and the
loop's kernels) and one with each MPC label of the command (the MPC's kernels, compiled at its first step, not
at its construction), and writes them to the cache, where this process then loads them instead of compiling
them. If this process gets to a kernel first, it compiles it itself, as without the warm-up: nothing waits.

The second process never decides a result: it writes nothing but numba's cache (which numba writes atomically)
and is stopped when the command ends, on success, error or interrupt; it is tied to the command
(:func:`bench.runs.lifeline.start_tied`), so it dies with it even when the command is killed with ``kill -9``.
If it fails, one warning line says so and the command goes on (having compiled everything itself).
``GRFBENCH_PARALLEL_COMPILE=0`` turns it off.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Sequence

from bench.runs import progress as _progress
from bench.runs.lifeline import arm_from_environment, start_tied, stop_tied

ENV_SWITCH = "GRFBENCH_PARALLEL_COMPILE"
"""Environment variable: ``0`` turns the background compile off."""

RUN_TIME_COMPILED = ("mpc",)
"""Enforcer kinds whose kernels compile at their first step rather than at their construction (measured:
``MpcEnforcer._compile_kernels`` and its solver's ``build``); the others are compiled by ``parse_enforcers``."""


def wanted(*, cpu_count: int | None = None, environ: Any = None) -> bool:
    """Whether to start the background compile: a first run (:func:`bench.runs.progress.first_run`), two cores or
    more, and :data:`ENV_SWITCH` not ``0``."""
    environ = os.environ if environ is None else environ
    cores = os.cpu_count() if cpu_count is None else cpu_count
    return environ.get(ENV_SWITCH, "1") != "0" and (cores or 1) >= 2 and _progress.first_run()


def labels_to_warm(labels: Sequence[str]) -> list[str]:
    """``none`` (the plant, the loop, the standing rows' compiled episode), then every label of ``labels`` of a
    :data:`RUN_TIME_COMPILED` kind, then the first label of each other family of the compiled episode
    (:data:`bench.loop.episode.FAMILY_OF_LABEL`: its episode compiles at its first run, about 4 s each)."""
    from bench.loop.episode import FAMILY_OF_LABEL

    out = ["none"] + [label for label in labels if label.partition(":")[0] in RUN_TIME_COMPILED]
    families = {FAMILY_OF_LABEL.get(label) for label in out}
    for label in labels:
        family = FAMILY_OF_LABEL.get(label)
        if family is not None and family not in families:
            out.append(label)
            families.add(family)
    return out


@contextmanager
def background_warmup(scenario: Any, labels: Sequence[str]) -> Iterator[subprocess.Popen | None]:
    """Start the background compile of ``labels_to_warm(labels)`` on ``scenario`` (a loaded scenario with
    ``to_toml_text()``) when :func:`wanted`, and stop it when the block ends.

    Yields the child process, or None when none was started. A child that failed is reported on stderr in one
    line when the block ends; a child still running then is stopped (its compiles are not needed any more).
    """
    writer = getattr(scenario, "to_toml_text", None)
    if not callable(writer) or not wanted():
        yield None
        return
    with tempfile.TemporaryDirectory(prefix="grfbench-warm-") as scratch:
        scenario_file = Path(scratch) / "scenario.toml"
        scenario_file.write_text(str(writer()))
        log_path = Path(scratch) / "stderr.txt"
        with open(log_path, "w") as log:
            child = start_tied([sys.executable, "-m", "bench.runs.warm_background", str(scenario_file),
                                *labels_to_warm(labels)], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=log)
        try:
            yield child
        finally:
            _stop(child, log_path)


STOP_GRACE_S = 10.0
"""Time [s] a still-running compile process gets after its SIGINT before its process group is killed."""


def _stop(child: subprocess.Popen, log_path: Path) -> None:
    """Stop ``child`` if it still runs (:func:`bench.runs.lifeline.stop_tied`); say in one line if it failed."""
    if child.poll() is None:
        stop_tied([child], grace_s=STOP_GRACE_S)
        return
    if child.returncode != 0:
        lines = [line for line in log_path.read_text(errors="replace").splitlines() if line.strip()]
        why = lines[-1] if lines else "no message"
        print(f"grfbench: warning: the background compile failed (exit {child.returncode}: {why[:300]}); this "
              "command compiled its kernels itself", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """``python3 -m bench.runs.warm_background SCENARIO.toml LABEL ...``: one shortened run per label, in order."""
    import governors
    from bench.loop.run import run as harness_run
    from bench.runs.warm import warm_scenario
    from bench.scenario import load_scenario

    arm_from_environment()  # dies with the command, even on its kill -9 (bench/runs/lifeline.py)
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 2:
        print("usage: python3 -m bench.runs.warm_background SCENARIO.toml LABEL [LABEL ...]", file=sys.stderr)
        return 2
    scenario = warm_scenario(load_scenario(Path(args[0])))
    for label in args[1:]:
        harness_run(scenario, governors.make(label))
    return 0


if __name__ == "__main__":
    sys.exit(main())
