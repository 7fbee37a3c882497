"""The two closed loops side by side (bench.loop.run's Python loop and bench.loop.episode's compiled episode): a
scenario shortened to what it needs, and the check that both give the same log but its timing columns."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

import bench
from bench.scenario import Scenario, load_scenario

TIMING_COLUMNS = ("compute_ns", "solver_time_us")
"""The log's columns that time the enforcer's call: the only ones the two loops may differ in."""


def shortened(name: str, min_steps: int = 4, after_events_steps: int = 3, **overrides: Any) -> Scenario:
    """Shipped scenario ``name`` (with ``overrides``) cut to ``min_steps`` trot steps, or to its last event's end
    plus ``after_events_steps`` steps, whichever is longer (never longer than it is)."""
    sc = load_scenario(name).with_overrides(overrides)
    end_s = max((e.t_s + getattr(e, "duration_s", 0.0) for e in sc.events), default=0.0)
    needed = math.ceil(max(end_s - sc.gait.stand_time_s, 0.0) / sc.gait.step_time_s) + after_events_steps
    return sc.with_overrides({"run.n_steps": min(sc.n_steps, max(min_steps, needed))})


def differing_columns(python: pd.DataFrame, compiled: pd.DataFrame) -> list[str]:
    """The columns of two logs that differ (NaN equal to NaN; every column but :data:`TIMING_COLUMNS`), or
    ``["<shape>"]`` if their shapes do."""
    if python.shape != compiled.shape or list(python.columns) != list(compiled.columns):
        return ["<shape>"]
    out = []
    for col in python.columns:
        if col in TIMING_COLUMNS:
            continue
        a, b = python[col], compiled[col]
        if a.dtype.kind == "f":
            same = np.array_equal(a.to_numpy(), b.to_numpy(), equal_nan=True)
        else:
            same = a.equals(b)
        if not same:
            out.append(col)
    return out


def both_loops(scenario: Scenario, label: str, **options: Any):
    """``(python result, compiled result)`` of ``label`` on ``scenario`` (``options``: the enforcer's)."""
    python = bench.run(scenario.with_overrides({"run.loop": "python"}), label, enforcer_options=options or None)
    compiled = bench.run(scenario.with_overrides({"run.loop": "compiled"}), label, enforcer_options=options or None)
    return python, compiled
