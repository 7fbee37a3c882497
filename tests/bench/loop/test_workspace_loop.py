"""The workspace rows in the closed loop (``[model] constraints = [..., "workspace"]`` on the ``workspace``
scenario, shortened): the observation's R_B and joint ranges, the logged per-class minima, every enforcer's claim,
and a run without the class unchanged (its observation the default one, its workspace columns NaN)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bench
from bench.scenario import load_scenario
from governors import tip
from governors.base import NO_JOINT_RANGES, NO_ROTATION
from plant.exceptions import ScenarioError
from tests.support.claiming_enforcers import closed_loop_enforcers

WORKSPACE = ["unilateral", "friction", "workspace"]
SHORT = {"run.n_steps": 3, "gait.stand_time_s": 0.25}


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("workspace").with_overrides({**SHORT, "model.constraints": WORKSPACE})


def test_without_the_class_the_observation_is_the_default_and_the_columns_nan():
    paper_rows = {**SHORT, "model.constraints": ["unilateral", "friction"]}
    run = bench.run(load_scenario("workspace").with_overrides(paper_rows), "none", record_observations=True)
    obs = run.observations[len(run.observations) // 2]
    assert obs.body_rotation is NO_ROTATION and obs.joint_ranges is NO_JOINT_RANGES
    assert math.isnan(obs.workspace_preview_s) and obs.n_workspace_rows == 0
    assert run.log["h_w_min_workspace"].isna().all() and run.log["h_r_min_workspace"].isna().all()
    assert run.summary["model_violation_steps_workspace"] == 0
    assert math.isnan(run.summary["model_violation_max_workspace_N"])


def test_the_observation_carries_the_plants_attitude_and_ranges(scenario):
    run = bench.run(scenario, "none", record_observations=True)
    obs = run.observations[len(run.observations) // 2]
    R = obs.body_rotation
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    act = scenario.actuators
    np.testing.assert_array_equal(obs.joint_ranges, [act.leg_length_m, act.hip_frontal_rad, act.hip_sagittal_rad])
    assert obs.workspace_preview_s == tip.DEFAULT_WORKSPACE_PREVIEW_S
    assert obs.row_classes == ("friction", "unilateral", "workspace")
    walk = run.log[run.log["stance_pair"] >= 0]
    assert walk["h_w_min_workspace"].notna().all()
    np.testing.assert_array_equal(walk["h_w_min"], walk[[f"h_w_min_{c}" for c in ("friction", "unilateral",
                                                                                      "workspace")]].min(axis=1))


def test_the_class_needs_the_actuator_ranges():
    with pytest.raises(ScenarioError, match="actuators"):
        load_scenario("short").with_overrides({"model.constraints": WORKSPACE})
    with pytest.raises(ScenarioError, match="workspace_preview_s"):
        load_scenario("workspace").with_overrides({"model.constraints": WORKSPACE, "model.workspace_preview_s": 0.0})


@pytest.mark.parametrize("name", closed_loop_enforcers())
def test_every_enforcer_that_claims_a_feasible_command_keeps_every_enabled_row(scenario, name):
    run = bench.run(scenario, name)
    walk = run.log[run.log["stance_pair"] >= 0]
    claimed = walk[~walk["fallback"] & ~walk["solver_status"].isin(["model_infeasible"])]
    assert len(claimed) > 0
    for cls in ("friction", "unilateral", "workspace"):
        assert (claimed[f"h_w_min_{cls}"] >= -1e-4).all(), cls
