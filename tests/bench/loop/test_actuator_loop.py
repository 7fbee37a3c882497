"""The actuator limits in the closed loop (docs/plant.md 2d): the scenario's ``[actuators]`` reach the plant, the log's
``leg_force_<leg>_N`` and ``limits_<leg>`` columns and the summary's actuator metrics; without limits the run is
today's."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bench.analysis.metrics import SUMMARY_KEYS
from bench.loop.run import run
from bench.scenario import load_scenario
from plant.params import ActuatorParams
from plant.state import LEG_NAMES

LEG_FORCE = [f"leg_force_{leg}_N" for leg in LEG_NAMES]
LIMITS = [f"limits_{leg}" for leg in LEG_NAMES]
TIMING = ("compute_ns", "solver_time_us")
"""Wall-clock measurements: they differ between any two runs, limits or not."""
INFINITE = {"leg_force_max_N": math.inf, "leg_length_m": [-math.inf, math.inf],
            "hip_frontal_rad": [-math.inf, math.inf], "hip_sagittal_rad": [-math.inf, math.inf],
            "hip_rate_max_radps": math.inf, "leg_rate_max_mps": math.inf, "hip_accel_max_radps2": math.inf,
            "leg_accel_max_mps2": math.inf}


def test_an_all_infinite_table_gives_todays_log_column_for_column():
    sc = load_scenario("short")
    limited = sc.with_overrides({f"actuators.{key}": value for key, value in INFINITE.items()})
    assert limited.actuators == ActuatorParams() and sc.actuators is None
    a, b = run(sc, "erg"), run(limited, "erg")
    assert tuple(a.log.columns) == tuple(b.log.columns)
    for column in a.log.columns:
        if column not in TIMING:
            pd.testing.assert_series_equal(a.log[column], b.log[column], check_exact=True, obj=column)
    assert (a.log[LIMITS].to_numpy() == 0).all()
    for key in SUMMARY_KEYS:
        if "compute" not in key and "solver" not in key and key not in ("loop_steps_per_s", "realtime_factor"):
            assert a.summary[key] == b.summary[key] or (a.summary[key] != a.summary[key]), key


def test_without_limits_the_leg_force_is_the_stance_feet_load_and_the_metrics_are_zero():
    result = run("short", "none")
    log, summary = result.log, result.summary
    walk = log[log["stance_pair"] >= 0]
    assert summary["actuator_saturated_steps"] == 0 and summary["joint_stop_steps"] == 0
    assert summary["leg_force_peak_N"] == pytest.approx(np.nanmax(walk[LEG_FORCE].to_numpy()))
    swing = walk["stance_pair"].to_numpy() == 0  # FL, HR swing in pair 0
    in_air = (walk[["grf_FL_x", "grf_FL_y", "grf_FL_z"]].to_numpy() == 0.0).all(axis=1)
    assert (swing & in_air).sum() > 1000
    np.testing.assert_allclose(walk["leg_force_FL_N"].to_numpy()[swing & in_air], 0.0, rtol=0.0, atol=1e-9)
    standing = log[log["stance_pair"] < 0]
    # standing on four nearly vertical legs: each leg carries about a quarter of the weight
    np.testing.assert_allclose(standing[LEG_FORCE].to_numpy()[-1], standing[[f"grf_{leg}_z" for leg in LEG_NAMES]]
                               .to_numpy()[-1], rtol=1e-3)


def test_a_leg_force_limit_below_the_peak_saturates_and_sinks_the_body():
    free = run("grippy", "erg")
    peak = free.summary["leg_force_peak_N"]
    limited = run(load_scenario("grippy").with_overrides({"actuators.leg_force_max_N": 0.8 * peak}), "erg")
    s = limited.summary
    assert s["actuator_saturated_steps"] > 0 and s["joint_stop_steps"] == 0
    assert s["leg_force_peak_N"] <= 0.8 * peak + 1e-6  # the yield holds the axial force at the limit
    walk_free = free.log[free.log["stance_pair"] >= 0]
    walk = limited.log[limited.log["stance_pair"] >= 0]
    assert walk["p_z"].min() < walk_free["p_z"].min() - 5e-3  # the body sinks deeper
    assert ((walk[LIMITS].to_numpy() & 1) > 0).any(axis=1).sum() == s["actuator_saturated_steps"]


def test_joint_stops_are_counted():
    sc = load_scenario("short").with_overrides({"actuators.leg_length_m": [0.45, 0.5]})
    s = run(sc, "none").summary
    assert s["joint_stop_steps"] > 0 and s["actuator_saturated_steps"] == 0


def test_the_shipped_profile_leaves_the_paper_run_within_every_limit():
    profile = {f"actuators.{key}": list(value) if isinstance(value, tuple) else value
               for key, value in vars(ActuatorParams.husky_profile()).items()}
    s = run(load_scenario("paper").with_overrides(profile), "erg").summary
    assert s["actuator_saturated_steps"] == 0 and s["joint_stop_steps"] == 0 and not s["fell"]
    assert s["leg_force_peak_N"] < ActuatorParams.husky_profile().leg_force_max_N / 1.4
