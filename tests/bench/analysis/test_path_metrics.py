"""Path-tracking metrics (bench/analysis/path_metrics.py) on synthetic logs whose answers are known."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from bench.analysis.metrics import SUMMARY_KEYS
from bench.analysis.path_metrics import PATH_METRIC_KEYS, path_metrics
from plant.path import PathParams

DT = 1e-3


def _circle_log(offset_m: float, yaw_error_rad: float, lag_m: float = 0.0, n: int = 4000) -> pd.DataFrame:
    """A body on a circle of radius 1 (centre (0, 1)) at 0.3 m/s, ``offset_m`` outside the reference and ``lag_m``
    behind it along the arc, its yaw ``yaw_error_rad`` ahead of the tangent."""
    t = 0.5 + DT * np.arange(n)
    th = 0.3 * (t - 0.5)
    xr = np.column_stack([np.sin(th), 1.0 - np.cos(th)])
    tangent = np.column_stack([np.cos(th), np.sin(th)])
    outward = np.column_stack([np.sin(th), -np.cos(th)])
    p = xr + offset_m * outward - lag_m * tangent
    yaw = np.arctan2(np.sin(th + yaw_error_rad), np.cos(th + yaw_error_rad))
    return pd.DataFrame({"time_s": t, "p_x": p[:, 0], "p_y": p[:, 1], "xr_px": xr[:, 0], "xr_py": xr[:, 1],
                         "xr_vx": 0.3 * tangent[:, 0], "xr_vy": 0.3 * tangent[:, 1],
                         "v_x": 0.3 * tangent[:, 0], "v_y": 0.3 * tangent[:, 1], "yaw_rad": yaw})


def _scenario(path: PathParams) -> SimpleNamespace:
    return SimpleNamespace(path=path, gait=SimpleNamespace(stand_time_s=0.5), control_dt_s=DT)


def test_the_keys_are_declared_summary_metrics():
    assert set(PATH_METRIC_KEYS) <= set(SUMMARY_KEYS)


def test_a_constant_offset_and_heading_error_are_measured():
    out = path_metrics(_circle_log(0.03, math.radians(4.0)), _scenario(PathParams("circle")))
    assert out["cross_track_rms_m"] == pytest.approx(0.03, rel=1e-9)
    assert out["cross_track_max_m"] == pytest.approx(0.03, rel=1e-9)
    assert out["heading_error_rms_deg"] == pytest.approx(4.0, rel=1e-6)
    assert out["path_progress_m"] == pytest.approx(0.3 * 4000 * DT, rel=1e-9)
    assert out["path_speed_mps"] == pytest.approx(0.3, rel=1e-9)


def test_a_lag_along_the_path_is_not_cross_track():
    out = path_metrics(_circle_log(0.0, 0.0, lag_m=0.05), _scenario(PathParams("circle")))
    assert out["cross_track_rms_m"] < 2e-3  # only the chord's sag, 0.05^2 / 2 R
    assert out["heading_error_rms_deg"] < 1e-9


def test_fixed_heading_and_the_yaw_rate_set_the_heading_reference():
    log = _circle_log(0.0, 0.0)
    fixed = path_metrics(log, _scenario(PathParams("circle", heading="fixed")))
    th = 0.3 * (log["time_s"].to_numpy() - 0.5)
    assert fixed["heading_error_rms_deg"] == pytest.approx(math.degrees(np.sqrt(np.mean(th * th))), rel=1e-6)
    spin = log.assign(xr_vx=0.0, xr_vy=0.0, v_x=0.0, v_y=0.0, yaw_rad=np.arctan2(np.sin(th), np.cos(th)))
    out = path_metrics(spin, _scenario(PathParams(yaw_rate_dps=math.degrees(0.3))))
    assert out["heading_error_rms_deg"] < 1e-9 and out["path_progress_m"] == 0.0  # turning on the spot


def test_no_walking_rows():
    out = path_metrics(_circle_log(0.0, 0.0).iloc[:0], _scenario(PathParams()))
    assert out["path_progress_m"] == 0.0 and math.isnan(out["cross_track_rms_m"])
