"""Turning on the MuJoCo plant (issue 21 phase 2): the path reference, the heading placement and the attitude
stabiliser's yaw term reach the MuJoCo loop (they live in the run context and the shared controller), and the path
metrics of its summary are those of its log, computed as on the HROM."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bench
from bench.scenario import Scenario
from tests.support.circles import circle_scenario

RADIUS_M = 1.0
"""The circle's radius [m] (that of the HROM's test, tests/bench/loop/test_turning.py)."""
SPEED_MPS = 0.2
"""The walking speed along it [m/s] (the issue's)."""
N_STEPS = 12
"""Trot steps: 3 s of walking (0.6 m, 0.6 rad of the circle), about 6 s warm on MuJoCo."""
CROSS_TRACK_RMS_M = 0.05
HEADING_RMS_DEG = 5.0
"""The issue's tracking bounds on grippy, those of the HROM's test: the MuJoCo plant runs the same controller, so
it is held to the same bounds (measured: 1.64 cm and 0.11 deg on MuJoCo over these 12 steps; 1.40 cm on both plants
over 24)."""
YAW_END_TOL_RAD = 0.05
"""The yaw at the end against ``v t / R`` [rad]: about 3 deg, inside the heading bound."""
METRIC_TOL_M = 1e-3
"""The summary's cross-track RMS against the body's radial distance from the circle, computed here from the
positions alone [m]: the two differ only by the along-track error's effect on the normal's direction (about
e_along * e_cross / R, well under a millimetre)."""


def _mujoco_circle(**extra) -> Scenario:
    """`grippy` on MuJoCo, walking the circle (the HROM's test's scenario); ``extra``: dotted keys replaced."""
    return circle_scenario("mujoco_circle_test", N_STEPS, SPEED_MPS, RADIUS_M, **{"plant.backend": "mujoco", **extra})


@pytest.fixture(scope="module")
def mujoco_circle():
    return bench.run(_mujoco_circle(), "none")


def test_a_circle_on_grippy_is_tracked_on_mujoco(mujoco_circle):
    s = mujoco_circle.summary
    assert mujoco_circle.scenario.plant_backend == "mujoco"
    assert not s["fell"], s["fell_reason"]
    assert s["cross_track_rms_m"] < CROSS_TRACK_RMS_M and s["heading_error_rms_deg"] < HEADING_RMS_DEG, s
    assert s["path_speed_mps"] == pytest.approx(SPEED_MPS, rel=0.1)
    walk_s = N_STEPS * mujoco_circle.scenario.gait.step_time_s
    assert s["path_progress_m"] == pytest.approx(SPEED_MPS * walk_s, rel=0.1)


def test_the_heading_follows_the_tangent_on_mujoco(mujoco_circle):
    """The yaw turns with the tangent: ``v t / R`` after ``t`` of walking (the log's last row is one control step
    before the end)."""
    sc = mujoco_circle.scenario
    log = mujoco_circle.log
    walked_s = log["time_s"].iloc[-1] + sc.control_dt_s - sc.gait.stand_time_s
    assert log["yaw_rad"].iloc[-1] == pytest.approx(SPEED_MPS * walked_s / RADIUS_M, abs=YAW_END_TOL_RAD)


def test_the_mujoco_path_metrics_are_those_of_its_log(mujoco_circle):
    """The reference logged on MuJoCo is the circle (its points at distance R from the centre ``(x0, y0 + R)``), and
    the summary's cross-track RMS is the body's radial error about it, recomputed here from ``p_x``, ``p_y``."""
    log = mujoco_circle.log
    walk = log[log["stance_pair"] >= 0]
    x0, y0 = log["xr_px"].iloc[0], log["xr_py"].iloc[0]
    reference_radius = np.hypot(walk["xr_px"] - x0, walk["xr_py"] - (y0 + RADIUS_M))
    assert np.max(np.abs(reference_radius - RADIUS_M)) < 1e-4
    body_radius = np.hypot(walk["p_x"] - x0, walk["p_y"] - (y0 + RADIUS_M))
    radial_rms = math.sqrt(float(np.mean((body_radius - RADIUS_M) ** 2)))
    assert mujoco_circle.summary["cross_track_rms_m"] == pytest.approx(radial_rms, abs=METRIC_TOL_M)


@pytest.mark.slow  # a second MuJoCo run, about 4 s warm
def test_without_the_yaw_term_the_mujoco_body_does_not_turn(mujoco_circle):
    """``gait.attitude_heading`` off: the attitude stabiliser pulls the yaw back to zero, as on the HROM; the switch
    reaches the MuJoCo loop through the packed gait. A yaw held at zero against the tangent's ``v t / R`` is a
    heading error of RMS ``(v T / R) / sqrt(3)`` over a walk of ``T`` (19.8 deg here); at least half of it is asked."""
    off = bench.run(_mujoco_circle(**{"gait.attitude_heading": False}), "none").summary
    held_at_zero_deg = math.degrees(SPEED_MPS * N_STEPS * mujoco_circle.scenario.gait.step_time_s / RADIUS_M)
    assert off["heading_error_rms_deg"] > 0.5 * held_at_zero_deg / math.sqrt(3.0) > HEADING_RMS_DEG, off
