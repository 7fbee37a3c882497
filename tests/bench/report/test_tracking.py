"""The report's path-tracking table (bench/report/tracking.py): shown exactly when the path steers, declared
columns."""

from __future__ import annotations

import pandas as pd

from bench.analysis.metrics import METRICS
from bench.report.tracking import PATH_HEADERS, path_section


def test_every_path_column_is_a_declared_metric():
    declared = {m.name for m in METRICS} | {"enforcer"}
    assert set(PATH_HEADERS) <= declared, set(PATH_HEADERS) - declared


def test_the_table_is_shown_only_on_a_steering_run():
    summary = pd.DataFrame({"enforcer": ["none", "erg"], "status": ["ok", "failed"], "fell": [False, False],
                            "cross_track_rms_m": [0.012, 0.5], "heading_error_rms_deg": [1.5, 9.0]})
    assert path_section(summary, steering=False) == []
    lines = path_section(summary, steering=True)
    assert lines[0] == "### Following the path"
    table = "\n".join(lines)
    assert "cross-track RMS [m]" in table and "| none" in table and "| erg" not in table  # failed runs left out
