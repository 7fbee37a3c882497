"""Turning in the closed loop (issue 21): a straight run is bit-identical to main, a circle is tracked, the TIP
model's lateral force is the centripetal one, and the turning terms of the gait each matter."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

import bench
from bench.scenario import Scenario
from governors import tip
from plant.exceptions import ScenarioError
from tests.support.circles import circle_scenario

DIGESTS = Path(__file__).resolve().parent / "data" / "short_log_digests_main.json"
"""Per-column digests of main's `short` log, before the paths existed."""
TIMING_COLUMNS = ("compute_ns", "solver_time_us")


def _digests(log) -> dict[str, str]:
    return {c: hashlib.sha256(np.ascontiguousarray(log[c].to_numpy()).tobytes()).hexdigest()[:16]
            for c in log.columns if log[c].dtype.kind in "fiub" and c not in TIMING_COLUMNS}


def _assert_like_main(enforcer: str) -> None:
    want = json.loads(DIGESTS.read_text())[enforcer]
    got = _digests(bench.run("short", enforcer).log)
    differ = sorted(c for c in want if got.get(c) != want[c])
    assert not differ, f"{enforcer}: columns that differ from main's log: {differ}"


def test_a_straight_run_is_bit_identical_to_main():
    _assert_like_main("none")


@pytest.mark.slow
def test_a_straight_erg_run_is_bit_identical_to_main():
    _assert_like_main("erg")


def _circle(n_steps: int = 24, speed: float = 0.2, **extra) -> Scenario:
    """`grippy` on a circle of 1 m at ``speed`` (0.2 m/s: the issue's); ``extra``: dotted keys replaced."""
    return circle_scenario("circle_test", n_steps, speed, **extra)


@pytest.fixture(scope="module")
def circle_run():
    return bench.run(_circle(), "none")


def test_a_circle_on_grippy_is_tracked(circle_run):
    s = circle_run.summary
    assert not s["fell"]
    assert s["cross_track_rms_m"] < 0.05 and s["heading_error_rms_deg"] < 5.0, s
    assert s["path_speed_mps"] == pytest.approx(0.2, rel=0.1)
    assert circle_run.log["yaw_rad"].iloc[-1] == pytest.approx(0.2 * 6.0, abs=0.05)  # 6 s at 0.2 rad/s


def test_in_steady_turning_the_tip_lateral_force_is_the_centripetal_one(circle_run):
    """Over the last 16 steps (4 s, after 2 s of settling): the TIP model's stance forces of the reference's
    acceleration (``x_r_rate[3:]``, what the Observation carries), summed over the stance pair and projected on the
    reference's inward normal, are ``m v^2 / R``; the plant's actual GRF, summed over the feet, average it within
    10 % (the body is on a circle 1 cm wider, its speed oscillates with the gait). The commanded acceleration of
    `none` asks about four times as much inward (docs/gait.md, "Paths and heading"): the part across the support
    diagonal is not realised by the stance legs, the inverted-pendulum mode is held by the placement instead."""
    log = circle_run.log
    walk = log[(log["stance_pair"] >= 0) & (log["time_s"] >= circle_run.scenario.gait.stand_time_s + 2.0)]
    tangent = walk[["xr_vx", "xr_vy"]].to_numpy() / 0.2
    inward = np.column_stack([-tangent[:, 1], tangent[:, 0]])  # left normal: the centre of a left turn
    centripetal = 4.3 * 0.2**2 / 1.0
    sc = circle_run.scenario
    table = {"scenario": {"base": "grippy", "name": "c"}, **{k: sc.data[k] for k in ("controller", "target", "run")}}
    observed = bench.run(Scenario.from_dict({**table, "run": {"n_steps": 12}}, source="<test>"), "none",
                         record_observations=True).observations[-2000::50]
    for obs in observed:
        u = tip.grf_from_acceleration(obs.x_p[:3], obs.stance_feet, obs.x_r_rate[3:], obs.mass)
        t = obs.x_r[3:5] / np.linalg.norm(obs.x_r[3:5])
        assert u.sum(axis=0)[:2] @ np.array([-t[1], t[0]]) == pytest.approx(centripetal, rel=0.05)
    grf = sum(walk[[f"grf_{leg}_x", f"grf_{leg}_y"]].to_numpy() for leg in ("FR", "FL", "HR", "HL"))
    assert np.mean(np.sum(grf * inward, axis=1)) == pytest.approx(centripetal, rel=0.10)


def test_without_the_yaw_reference_the_body_does_not_turn(circle_run):
    """``attitude_heading`` off: the attitude reference pulls the yaw back to zero in every stance, whatever the
    placement does (the body crabs round the circle)."""
    off = bench.run(_circle(**{"gait.attitude_heading": False}), "none").summary
    assert off["heading_error_rms_deg"] > 20.0 > 5.0 > circle_run.summary["heading_error_rms_deg"]


HIPS = {"FR": (0.2, -0.1), "FL": (0.2, 0.1), "HR": (-0.2, -0.1), "HL": (-0.2, 0.1)}
PAIRS = {0: ("FR", "HL"), 1: ("FL", "HR")}


def foot_from_under_hip_rms(log) -> float:
    """RMS horizontal distance of the stance feet from under their hips, in the heading frame [m]."""
    walk = log[log["stance_pair"] >= 0]
    c, s = np.cos(walk["yaw_rad"].to_numpy()), np.sin(walk["yaw_rad"].to_numpy())
    out = []
    for pair, legs in PAIRS.items():
        mask = (walk["stance_pair"] == pair).to_numpy()
        for leg in legs:
            dx = (walk[f"foot_{leg}_x"] - walk["p_x"]).to_numpy()
            dy = (walk[f"foot_{leg}_y"] - walk["p_y"]).to_numpy()
            out.append(np.hypot(c * dx + s * dy - HIPS[leg][0], -s * dx + c * dy - HIPS[leg][1])[mask])
    return float(np.sqrt(np.mean(np.concatenate(out) ** 2)))


def test_the_placement_law_keeps_the_feet_under_the_turning_hips():
    """Turning on the spot at 30 deg/s: with the law the feet land where the hips will be at mid-stance (+-omega T/2
    about them, 1.5 cm at the hips' 0.22 m); without it, where the hips are at touchdown (0 to omega T, 2.9 cm):
    the RMS distance of a stance foot from under its hip about halves."""
    spin = {"target.speed_mps": 0.0, "target.path": "line", "target.yaw_rate_dps": 30.0}
    on = bench.run(_circle(**spin), "none")
    off = bench.run(_circle(**spin, **{"gait.heading_placement": False}), "none")
    assert not on.summary["fell"] and on.summary["heading_error_rms_deg"] < 2.0
    assert on.log["yaw_rad"].iloc[-1] == pytest.approx(math.pi, abs=0.05)  # 6 s at 30 deg/s: half a turn
    assert foot_from_under_hip_rms(on.log) < 0.7 * foot_from_under_hip_rms(off.log)


@pytest.mark.parametrize("table, key", [
    ({"target": {"path": "circle"}, "ground": {"slope_deg": 5.0}}, "target.path"),
    ({"target": {"path": "circle", "radius_m": -1.0}}, "target.radius_m"),
    ({"target": {"path": "waypoints", "waypoints_m": [[0.0, 0.0]]}}, "target.waypoints_m"),
    ({"target": {"heading": "north"}}, "target.heading"),
])
def test_bad_or_unsupported_paths_are_refused_naming_the_key(table, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        Scenario.from_dict({"scenario": {"base": "short", "name": "bad"}, **table}, source="<test>")
