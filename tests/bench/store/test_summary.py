"""bench/store/summary.py: the declared summary schema, idempotent updates, the CSV round trip.

Also the synthetic log and summary other test modules build on (``synthetic_log``, ``synthetic_summary``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from bench.analysis.schema import COLUMN_NAMES, DTYPES
from bench.store.columns import ResultsSchemaError
from bench.store.summary import METRIC_NAMES, SUMMARY_NAMES, ResultsTable
from plant.exceptions import InputError
from plant.state import LEG_NAMES


def synthetic_log(n: int = 400, *, seed: int = 0, mu_s: float = 0.2, dt_s: float = 1e-3) -> pd.DataFrame:
    """A log that follows bench/analysis/schema.py: forward walk at 0.2 m/s, trot pairs alternating every 0.25 s."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt_s
    pair = ((t // 0.25).astype(int) % 2).astype(np.int8)
    data: dict[str, object] = {"time_s": t, "stance_pair": pair}
    for ax, (p0, v0) in zip("xyz", ((0.0, 0.2), (0.0, 0.0), (0.5, 0.0))):
        data[f"p_{ax}"] = p0 + v0 * t + rng.normal(0, 1e-3, n)
        data[f"v_{ax}"] = v0 + rng.normal(0, 1e-2, n)
    for name in ("roll_rad", "pitch_rad", "yaw_rad"):
        data[name] = rng.normal(0, 1e-2, n)
    for ax in "xyz":
        data[f"w_{ax}"] = rng.normal(0, 1e-2, n)
    for c, val in zip(("px", "py", "pz", "vx", "vy", "vz"), (0.2 * t, 0 * t, 0.5 + 0 * t, 0.2 + 0 * t, 0 * t, 0 * t)):
        data[f"xr_{c}"] = val
        data[f"xw_{c}"] = val + rng.normal(0, 1e-3, n)
    for ax in "xyz":
        data[f"a_{ax}"] = rng.normal(0, 0.1, n)
    stance_legs = {0: (0, 3), 1: (1, 2)}
    for i, leg in enumerate(LEG_NAMES):
        on = np.array([i in stance_legs[int(p)] for p in pair])
        uz = np.where(on, 21.1 + rng.normal(0, 1, n), 0.0)
        data[f"grf_{leg}_x"] = np.where(on, rng.normal(0, 3, n), 0.0)
        data[f"grf_{leg}_y"] = np.where(on, rng.normal(0, 2, n), 0.0)
        data[f"grf_{leg}_z"] = uz
    hips = {"FR": (0.2, -0.1), "FL": (0.2, 0.1), "HR": (-0.2, -0.1), "HL": (-0.2, 0.1)}
    for i, leg in enumerate(LEG_NAMES):
        on = np.array([i in stance_legs[int(p)] for p in pair])
        data[f"foot_{leg}_x"] = data["p_x"] + hips[leg][0]
        data[f"foot_{leg}_y"] = data["p_y"] + hips[leg][1]
        data[f"foot_{leg}_z"] = np.where(on, -data[f"grf_{leg}_z"] / 8000.0, 0.05)
    for i in (1, 2):
        for ax in "xyz":
            data[f"grf_pred_{i}_{ax}"] = rng.normal(0, 1, n)
    for k in range(10):
        data[f"h_r_{k}"] = rng.normal(3, 2, n)
        data[f"h_w_{k}"] = rng.normal(4, 2, n)
    data["h_r_min"] = np.min([data[f"h_r_{k}"] for k in range(10)], axis=0)
    data["h_w_min"] = np.min([data[f"h_w_{k}"] for k in range(10)], axis=0)
    for i in (1, 2):
        data[f"friction_ratio_{i}"] = np.abs(rng.normal(0.1, 0.06, n))
        data[f"violation_{i}_N"] = np.maximum(0.0, rng.normal(-1, 1, n))
        data[f"slip_{i}_mps"] = np.abs(rng.normal(0, 1e-3, n))
    for i in (1, 2):
        data[f"sliding_{i}"] = rng.random(n) < 0.05
    for i in (1, 2):
        data[f"sliding_speed_{i}_mps"] = np.where(data[f"sliding_{i}"], data[f"slip_{i}_mps"], 0.0)
    for leg in LEG_NAMES:
        data[f"slid_{leg}_m"] = np.cumsum(np.abs(rng.normal(0, 1e-6, n)))
    data["event"] = np.where(t > 0.2, 0, -1)
    for ax in "xyz":
        data[f"push_{ax}_N"] = np.where((t > 0.2) & (t < 0.3), 10.0, 0.0)
    data["plant_mass_kg"] = np.full(n, 4.3)
    for i in (1, 2):
        data[f"mu_true_{i}"] = np.full(n, mu_s)
        data[f"patch_{i}"] = np.full(n, -1)
    data["mu_model"] = np.full(n, mu_s)
    for c in ("px", "py", "pz", "vx", "vy", "vz"):
        data[f"obs_{c}"] = data[f"{c[0]}_{c[1]}"]
    data["compute_ns"] = rng.integers(2_000, 40_000, n)
    data["solver_status"] = ["ok"] * n
    data["solver_iterations"] = rng.integers(0, 20, n)
    data["solver_time_us"] = np.full(n, np.nan)
    data["fallback"] = np.zeros(n, bool)
    frame = pd.DataFrame(data)[list(COLUMN_NAMES)]
    return frame.astype(DTYPES)


def synthetic_summary(seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    out = {name: float(rng.uniform(0, 1)) for name in METRIC_NAMES}
    out.update(fell=False, model_violation_steps=3, actual_violation_steps=5, fallbacks=0)
    return out


# ------------------------------------------------------------------ schema
def test_summary_schema_is_declared_once_and_covers_the_issue_metrics():
    issue_keys = (
        "fell distance_m mean_speed_mps speed_rmse_mps model_violation_steps model_violation_max_N "
        "model_unknown_steps actual_violation_steps actual_violation_max_N slip_distance_m sliding_distance_m "
        "scuff_distance_m "
        "friction_limit_steps friction_ratio_max compute_median_us compute_p95_us "
        "compute_p99_us compute_max_us solver_internal_median_us fallbacks loop_steps_per_s realtime_factor"
    ).split()
    assert list(METRIC_NAMES) == issue_keys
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
