"""The per-class model metrics (bench/analysis/metrics.py, the last block of METRICS before the path metrics) from
the logged per-class minima (bench/analysis/schema.py, the ``h_class_min`` group after ``h_w_min``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.analysis import metrics
from bench.analysis.schema import COLUMN_NAMES, GROUPS
from tests.support.logs import synthetic_log

CLASSES = ("friction", "unilateral", "force_bound", "workspace")


class _Scenario:
    control_period_steps = 1
    gait = type("Gait", (), {"stand_time_s": 0.0})
    control_dt_s = 1e-3
    physics_dt_s = 1e-3
    u_min_N = 1.0


def test_the_class_columns_are_one_block_after_h_w_min():
    names = list(COLUMN_NAMES)
    start = names.index("h_w_min") + 1
    expected = [f"h_{at}_min_{cls}" for at in "wr" for cls in CLASSES]
    assert names[start:start + 8] == expected and list(GROUPS["h_class_min"]) == expected


def test_the_class_metrics_are_the_last_block_of_metrics_before_the_path_metrics():
    names = [m.name for m in metrics.METRICS]
    names = names[:names.index("cross_track_rms_m")]  # issue 21's path metrics, appended after them
    assert names[-8:] == [f"model_violation_{w}" for c in CLASSES for w in (f"steps_{c}", f"max_{c}_N")]


def test_class_violations_count_each_class_and_the_off_class_is_zero_and_nan():
    log = synthetic_log(400, seed=3)
    walk = log[log["stance_pair"] >= 0]
    out = metrics.summarize(log, _Scenario(), False)
    for cls in ("friction", "unilateral"):
        h = walk[f"h_w_min_{cls}"].to_numpy()
        assert out[f"model_violation_steps_{cls}"] == int(np.count_nonzero(h < -metrics.MODEL_VIOLATION_TOL_N))
        assert out[f"model_violation_max_{cls}_N"] == pytest.approx(max(0.0, -h.min()))
    for cls in ("force_bound", "workspace"):
        assert out[f"model_violation_steps_{cls}"] == 0 and math.isnan(out[f"model_violation_max_{cls}_N"])


def test_a_bound_violation_counts_in_its_class_and_in_the_whole():
    log = synthetic_log(400, seed=4)
    log["h_w_min_force_bound"] = 5.0
    log.loc[10:19, "h_w_min_force_bound"] = -2.5
    log["h_w_min"] = log[[f"h_w_min_{c}" for c in CLASSES]].min(axis=1)
    out = metrics.summarize(log, _Scenario(), False)
    assert out["model_violation_steps_force_bound"] == 10
    assert out["model_violation_max_force_bound_N"] == pytest.approx(2.5)
    assert out["model_violation_max_N"] >= 2.5 and out["model_violation_steps"] >= 10


def test_a_run_without_walking_has_the_class_metrics_too():
    log = synthetic_log(50)
    log["stance_pair"] = -1
    out = metrics.summarize(log, _Scenario(), True)
    assert all(out[f"model_violation_steps_{c}"] == 0 for c in CLASSES)
    assert all(math.isnan(out[f"model_violation_max_{c}_N"]) for c in CLASSES)
