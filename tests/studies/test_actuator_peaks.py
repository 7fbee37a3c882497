"""studies/actuator_peaks.py: the peaks of a run and the profile made from them (docs/plant.md 2d)."""

from __future__ import annotations

import pytest

from plant.params import HUSKY_ACTUATOR_PROFILE, ActuatorParams
from studies import actuator_peaks as ap

PEAKS = {"leg_force_N": 38.48, "hip_frontal_min": -0.1078, "hip_frontal_max": 0.05327, "hip_frontal_rate": 0.8667,
         "hip_frontal_accel": 497.3, "hip_sagittal_min": -0.2478, "hip_sagittal_max": 0.2708,
         "hip_sagittal_rate": 6.404, "hip_sagittal_accel": 430.2, "leg_min": 0.2498, "leg_max": 0.5679,
         "leg_rate": 2.814, "leg_accel": 132.7}
"""The overall peaks docs/plant.md 2d reports."""


def test_the_shipped_profile_is_the_rule_applied_to_the_reported_peaks():
    assert ap.profile_from(PEAKS) == HUSKY_ACTUATOR_PROFILE
    assert ActuatorParams(**ap.profile_from(PEAKS)) == ActuatorParams.husky_profile()


def test_rounding_is_away_from_the_peak():
    assert ap._up(57.72) == 58.0 and ap._up(9.606) == 9.7 and ap._up(0.0) == 0.0
    assert ap._outward(0.25, 0.57) == (0.17, 0.65)  # 25 % of the span (0.08) each side, to 0.01 outward
    assert ap._outward(0.251, 0.569) == (0.17, 0.65)


def test_a_run_is_measured_and_printed(capsys):
    peaks = ap.measure("short", "none")
    assert peaks["leg_force_N"] > 20.0 and peaks["leg_min"] < peaks["leg_max"]
    assert peaks["leg_accel"] > 0.0 and peaks["hip_sagittal_rate"] > 0.0 and peaks["fell"] == 0.0
    assert ap.main(["short", "--enforcers", "none"]) == 0
    out = capsys.readouterr().out
    assert "overall peaks" in out and "leg_force_max_N" in out


@pytest.mark.parametrize("rows", [[{"a_min": 1.0, "b": 2.0, "fell": 0.0}, {"a_min": 0.5, "b": 1.0, "fell": 1.0}]])
def test_overall_takes_the_extremes(rows):
    assert ap.overall(rows) == {"a_min": 0.5, "b": 2.0}
