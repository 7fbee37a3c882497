"""The report's limits table (bench/report/limits.py): shown exactly when a limit is in play, on declared columns."""

from __future__ import annotations

import math

import pandas as pd

from bench.analysis.metrics import METRICS
from bench.report.limits import LIMITS_HEADERS, has_limits, limits_section


def _summary(**columns) -> pd.DataFrame:
    base = {"enforcer": ["none", "erg"], "status": ["ok", "ok"], "fell": [False, False],
            "actuator_saturated_steps": [0, 0], "joint_stop_steps": [0, 0],
            "model_violation_steps_force_bound": [math.nan, math.nan]}
    base.update(columns)
    return pd.DataFrame(base)


def test_every_limits_column_is_a_declared_metric():
    declared = {m.name for m in METRICS} | {"enforcer"}
    assert set(LIMITS_HEADERS) <= declared, set(LIMITS_HEADERS) - declared


def test_no_limits_no_section():
    summary = _summary()
    assert not has_limits(summary)
    assert limits_section(summary) == []


def test_a_saturated_run_shows_the_table():
    summary = _summary(actuator_saturated_steps=[12, 0])
    lines = limits_section(summary)
    assert lines[0] == "### Limits"
    table = "\n".join(lines)
    assert "actuator saturated steps" in table and "| none" in table


def test_force_bound_rows_on_show_the_table_even_without_violations():
    assert has_limits(_summary(model_violation_steps_force_bound=[0, 0]))


def test_a_limited_scenario_shows_the_table_even_when_nothing_saturates():
    assert has_limits(_summary(), actuators_limited=True)


def test_failed_runs_are_left_out_of_the_table():
    summary = _summary(status=["ok", "error"], actuator_saturated_steps=[3, 7])
    table = "\n".join(limits_section(summary))
    assert "| none" in table and "| erg" not in table
