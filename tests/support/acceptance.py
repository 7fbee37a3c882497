"""The closed-loop acceptance bounds of a walking run (issue 3) and the figures they are checked on."""

from __future__ import annotations

import math

SPEED_TOL = 0.15  # mean forward speed within 15 % of the target
TILT_DEG = 10.0  # |roll|, |pitch| below 10 deg throughout
DRIFT_M = 0.1  # lateral drift below 0.1 m


def acceptance(result) -> dict:
    """The acceptance figures of a run (walking phase for the speed, whole log for tilt and drift)."""
    log = result.log
    return {
        "fell": result.summary["fell"],
        "speed_error": abs(result.summary["mean_speed_mps"] / result.scenario.speed_mps - 1.0),
        "max_roll_deg": math.degrees(log["roll_rad"].abs().max()),
        "max_pitch_deg": math.degrees(log["pitch_rad"].abs().max()),
        "max_drift_m": float(log["p_y"].abs().max()),
    }


def meets(fig: dict) -> bool:
    return (not fig["fell"] and fig["speed_error"] < SPEED_TOL and fig["max_roll_deg"] < TILT_DEG
            and fig["max_pitch_deg"] < TILT_DEG and fig["max_drift_m"] < DRIFT_M)
