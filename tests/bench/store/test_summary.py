"""bench/store/summary.py: the declared summary schema, idempotent updates, the CSV round trip."""

from __future__ import annotations

import pandas as pd
import pytest

from bench.store.columns import ResultsSchemaError
from bench.store.summary import METRIC_NAMES, SUMMARY_NAMES, ResultsTable
from plant.exceptions import InputError
from tests.support import REPO_ROOT
from tests.support.logs import synthetic_summary


def test_summary_schema_is_declared_once_and_covers_the_issue_metrics():
    issue_keys = (
        "fell distance_m mean_speed_mps speed_rmse_mps model_violation_steps model_violation_max_N "
        "model_unknown_steps actual_violation_steps actual_violation_max_N slip_distance_m sliding_distance_m "
        "scuff_distance_m "
        "friction_limit_steps friction_ratio_max compute_median_us compute_p95_us "
        "compute_p99_us compute_max_us solver_internal_median_us fallbacks loop_steps_per_s realtime_factor "
        "actuator_saturated_steps actuator_saturated_fraction joint_stop_steps leg_force_peak_N"  # issue 26: limits
    ).split()
    class_keys = [f"model_violation_{what}" for cls in ("friction", "unilateral", "force_bound", "workspace")
                  for what in (f"steps_{cls}", f"max_{cls}_N")]  # issue 26: the row classes, appended
    path_keys = ["cross_track_rms_m", "cross_track_max_m", "heading_error_rms_deg", "path_progress_m",
                 "path_speed_mps"]  # issue 21: following a path, appended
    assert list(METRIC_NAMES) == issue_keys + class_keys + path_keys + ["loop"]  # issue 23: the loop that ran
    table = ResultsTable()
    assert table.to_frame().columns.tolist() == list(SUMMARY_NAMES)
    assert dict(table.to_frame().dtypes.astype(str)) == table.dtypes


def test_update_is_idempotent_and_replaces_the_row_with_the_same_key():
    table = ResultsTable()
    table.update("erg", synthetic_summary(0))
    table.update("qp", synthetic_summary(1))
    second = synthetic_summary(2)
    table.update("erg", second)
    table.update("erg", second)
    frame = table.to_frame()
    assert len(frame) == 2
    assert frame.set_index("enforcer").loc["erg", "distance_m"] == pytest.approx(second["distance_m"])


def test_parameter_columns_are_part_of_the_key():
    table = ResultsTable(["mu_s"])
    table.update("erg", synthetic_summary(), parameters={"mu_s": 0.2})
    table.update("erg", synthetic_summary(), parameters={"mu_s": 0.3})
    table.update("erg", synthetic_summary(), parameters={"mu_s": 0.2})
    assert sorted(table.to_frame()["mu_s"]) == [0.2, 0.3]
    with pytest.raises(InputError, match="parameters"):
        table.update("erg", synthetic_summary(), parameters={"mu": 0.2})


def test_failed_row_keeps_status_and_a_one_line_error_and_empty_metrics(tmp_path):
    table = ResultsTable()
    table.update("mpc", None, status="failed", error="SolverError: boom\n  at line 3")
    table.update("erg", synthetic_summary())
    path = tmp_path / "summary.csv"
    table.save(path)
    back = ResultsTable.load(path).to_frame().set_index("enforcer")
    assert back.loc["mpc", "status"] == "failed"
    assert back.loc["mpc", "error"] == "SolverError: boom at line 3"
    assert pd.isna(back.loc["mpc", "distance_m"]) and pd.isna(back.loc["mpc", "fell"])
    assert back.loc["erg", "error"] == ""


def test_csv_round_trip_keeps_values_and_dtypes(tmp_path):
    table = ResultsTable(["mu_s"])
    for k, mu in enumerate((0.1, 0.15)):
        table.update("erg", synthetic_summary(k), parameters={"mu_s": mu}, wall_time_s=1.5)
    path = tmp_path / "s.csv"
    table.save(path)
    a, b = table.to_frame(), ResultsTable.load(path).to_frame()
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-12)


def test_load_rejects_a_table_without_the_declared_columns(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("enforcer,status\nerg,ok\n")
    with pytest.raises(ResultsSchemaError, match="misses"):
        ResultsTable.load(path)


def test_summary_schema_declares_exactly_the_harness_metrics_in_order():
    from bench.analysis import metrics

    # fell_time_s and fell_reason are the harness's, not summary-table columns (a failed run's error is)
    assert METRIC_NAMES == tuple(k for k in metrics.SUMMARY_KEYS if k not in ("fell_time_s", "fell_reason"))


def test_every_committed_summary_still_loads_with_the_actuator_metrics_unknown():
    paths = sorted((REPO_ROOT / "reports").glob("**/summary.csv"))
    assert paths
    for path in paths:
        frame = ResultsTable.load(path).to_frame()
        for name in ("actuator_saturated_steps", "joint_stop_steps", "leg_force_peak_N",
                     "model_violation_steps_force_bound", "model_violation_max_force_bound_N"):
            assert name in frame.columns, path
