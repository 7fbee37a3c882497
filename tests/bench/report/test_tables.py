"""The report's tables (bench/report/tables.py): Markdown and LaTeX formatting, and headers that name declared
summary columns only."""

from __future__ import annotations

import numpy as np
import pandas as pd

from bench import report


def test_markdown_table_formats_numbers_and_missing_values():
    frame = pd.DataFrame({"enforcer": ["erg", "qp"], "x": [1.23456, np.nan],
                          "fell": pd.array([True, pd.NA], dtype="boolean"), "n": [3, 4]})
    text = report.markdown_table(frame, {"x": "x [N]"})
    lines = text.splitlines()
    assert lines[0] == "| enforcer | x [N] | fell | n |"
    assert lines[1] == "|:--|--:|--:|--:|"
    assert lines[2] == "| erg | 1.23 | yes | 3 |"
    assert lines[3] == "| qp | – | – | 4 |"


def test_latex_table_escapes_and_uses_booktabs():
    frame = pd.DataFrame({"enforcer": ["erg_recover"], "distance_m": [0.95]})
    tex = report.latex_table(frame, {"enforcer": "Enforcer", "distance_m": "Distance [m]"}, "A 5% caption", "tab:x")
    assert r"erg\_recover & 0.95 \\" in tex and r"\toprule" in tex and r"A 5\% caption" in tex
    assert r"\begin{tabular}{lr}" in tex


def test_the_report_tables_show_declared_columns():
    from bench.analysis import metrics
    from bench.repro import changes
    from bench.store import summary

    declared = set(summary.SUMMARY_NAMES)
    for headers in (report.SUMMARY_HEADERS, report.LATEX_SUMMARY_HEADERS, report.SWEEP_METRICS):
        assert set(headers) <= declared
    assert summary.METRIC_NAMES == tuple(m.name for m in metrics.METRICS if m.tabulated)
    assert set(metrics.SUMMARY_KEYS) - set(summary.METRIC_NAMES) == {"fell_time_s", "fell_reason"}
    assert set(changes.TIMING_COLUMNS) <= declared
