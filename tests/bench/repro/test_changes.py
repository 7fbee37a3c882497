"""What changed between two result tables (bench/repro/changes.py): timing columns ignored, each changed metric
listed, rows added or removed."""

from __future__ import annotations

import pandas as pd

from bench.repro import changes
from bench.store import summary


def _table(**metrics):
    rows = [{"enforcer": "none", "status": "ok", "error": "", "wall_time_s": 1.0, "fell": False,
             "slip_distance_m": 0.01, "compute_median_us": 2.0, "model_violation_max_N": float("nan")},
            {"enforcer": "erg", "status": "ok", "error": "", "wall_time_s": 1.0, "fell": False,
             "slip_distance_m": 0.02, "compute_median_us": 2.5, "model_violation_max_N": float("nan")}]
    for key, value in metrics.items():
        label, column = key.split("__")
        next(r for r in rows if r["enforcer"] == label)[column] = value
    return pd.DataFrame(rows)


def test_changes_ignore_timing_and_list_each_changed_metric(tmp_path):
    old = _table()
    timing_only = _table(none__wall_time_s=9.0, erg__compute_median_us=7.0)
    assert changes.table_changes("r", old, timing_only, ["enforcer"]) == []
    found = changes.table_changes("r", old, _table(erg__slip_distance_m=0.03, none__fell=True), ["enforcer"])
    assert [(c.row, c.metric, c.old, c.new) for c in found] == [("none", "fell", "False", "True"),
                                                                 ("erg", "slip_distance_m", "0.02", "0.03")]
    fewer = _table().iloc[:1]
    removed = changes.table_changes("r", old, fewer, ["enforcer"])
    assert [(c.row, c.metric, c.new) for c in removed] == [("erg", "(row)", "removed")]
    old.to_csv(tmp_path / "s.csv", index=False)  # as read back from disk: NaN stays equal to NaN
    assert changes.table_changes("r", changes.read_table(tmp_path / "s.csv"), old, ["enforcer"]) == []
    text = changes.format_changes(found, ["r", "quiet"])
    assert "slip_distance_m" in text and "quiet: no change beyond the timing columns" in text


def test_timing_columns_are_summary_columns():
    assert set(changes.TIMING_COLUMNS) <= set(summary.SUMMARY_NAMES)
    metrics = ("fell", "slip_distance_m", "model_violation_steps", "actual_violation_max_N")
    assert not any(changes.is_timing_column(name) for name in metrics)


def test_a_row_whose_key_cell_is_empty_is_the_same_row_in_both_tables(tmp_path):
    from bench.repro.changes import read_table, table_changes

    text = "check,faces,enforcer,value\nviolated steps,4,,63.0\nviolated steps,4,erg,0.0\n"
    (tmp_path / "a.csv").write_text(text)
    (tmp_path / "b.csv").write_text(text.replace("63.0", "64.0"))
    old, new = read_table(tmp_path / "a.csv"), read_table(tmp_path / "b.csv")
    assert table_changes("r", old, old, ["check", "faces", "enforcer"]) == []  # NaN key: not removed and added
    changes = table_changes("r", old, new, ["check", "faces", "enforcer"])
    assert [(c.metric, c.old, c.new) for c in changes] == [("value", "63", "64")]
