"""Warm the numba cache before local workers start, so that they load the compiled kernels instead of compiling.

Every kernel is compiled lazily, at its first call, and cached (``cache=True``); a worker process that calls one
before any process of the command has written it compiles it again (``grfbench robust --jobs 2`` measured 45
such repeated compiles before this: ``python3 -m bench.timing.compile --commands robust-pool``). So before
``grfbench robust`` or ``grfbench sweep --jobs N`` hands its runs to local workers, :func:`warm_cache` runs here
one very short closed loop (:data:`WARM_OVERRIDES`) per distinct enforcer of the command: the plant's, the
loop's and that enforcer's kernels are then compiled once, by this process, and the workers load them.

Only runs of the harness itself (:func:`bench.loop.run.run`) are warmed: a substituted runner (tests' fakes)
is never called here. A warm-up that fails (a scenario the shortening makes invalid) is skipped with a warning
line on stderr: its workers then compile what it would have, as before. Enforcers warmed once are not warmed
again in the same process.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping

WARM_OVERRIDES: Mapping[str, Any] = {"run.n_steps": 1}
"""What shortens a run to a warm-up: one walking step after the scenario's standing phase (every kernel of a
walking run is called in it); more when an event needs them (:func:`warm_scenario`)."""


def warm_scenario(scenario: Any) -> Any:
    """``scenario`` shortened to a warm-up: :data:`WARM_OVERRIDES`' one walking step, or as many as it takes for
    its last event to end inside the run, at the latest start ``[randomize] push_t_s`` allows (an event after the
    run's end is refused by the scenario: a push map's push at 2.6 s, and then its randomised window, made every
    warm-up fail before, and its workers compiled everything themselves); never longer than the scenario itself."""
    gait = scenario.gait
    late_s = float(getattr(getattr(scenario, "randomize", None), "push_t_s", 0.0) or 0.0)  # a drawn push may start late
    last_end_s = max((event.end_s + late_s for event in scenario.events), default=0.0)
    steps_for_events = math.floor(max(0.0, last_end_s - gait.stand_time_s) / gait.step_time_s) + 1
    n_steps = min(scenario.n_steps, max(int(WARM_OVERRIDES["run.n_steps"]), steps_for_events))
    return scenario.with_overrides({**WARM_OVERRIDES, "run.n_steps": n_steps})

_WARMED: set[tuple[str, str, str]] = set()
"""The (enforcer name, options, plant backend) warmed by this process."""


@dataclass(frozen=True)
class WarmRun:
    """One run to warm: enforcer ``name`` with ``options`` on ``scenario`` (``overrides`` applied first, as the
    trial applies them), through ``runner`` (``None``: the harness)."""

    name: str
    options: dict[str, Any]
    scenario: Any
    overrides: Mapping[str, Any] = field(default_factory=dict)
    runner: Callable[..., Any] | None = None


def warm_cache(runs: Iterable[WarmRun], *, progress: bool = False) -> float:
    """Run the first of ``runs`` of each enforcer not warmed yet, shortened to :data:`WARM_OVERRIDES`, here.

    Parameters
    ----------
    runs : iterable of WarmRun
        The runs the workers will do (only the first of each enforcer, name and options, is run).
    progress : bool
        One line on stderr before the warm-up and one after it, with its seconds.

    Returns
    -------
    float
        The wall seconds it took (0 when there was nothing to warm).
    """
    import governors
    from bench.loop.run import run as harness_run

    todo: dict[tuple[str, str, str], WarmRun] = {}
    for run in runs:
        key = (run.name, repr(sorted(run.options.items())), str(getattr(run.scenario, "plant_backend", "")))
        if run.runner in (None, harness_run) and key not in _WARMED and key not in todo:
            todo[key] = run
    if not todo:
        return 0.0
    start = time.perf_counter()
    if progress:
        print(f"compiling the kernels once for the workers ({len(todo)} enforcers, a one-step run each) ...",
              file=sys.stderr, flush=True)
    for key, run in todo.items():
        try:
            scenario = warm_scenario(run.scenario.with_overrides(dict(run.overrides)))
            harness_run(scenario, governors.make(run.name, **run.options))
        except Exception as exc:  # noqa: BLE001 - best effort: the workers compile what a failed warm-up did not
            print(f"grfbench: warning: the warm-up run of {run.name} failed ({type(exc).__name__}: "
                  f"{' '.join(str(exc).split())[:300]}); its workers compile its kernels themselves",
                  file=sys.stderr, flush=True)
            continue
        _WARMED.add(key)
    elapsed_s = time.perf_counter() - start
    if progress:
        print(f"compiled in {elapsed_s:.0f} s", file=sys.stderr, flush=True)
    return elapsed_s
