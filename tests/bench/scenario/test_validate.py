"""Validating a scenario table: an error inside an array of tables names the indexed field and its value."""

from __future__ import annotations

import pytest

from bench.scenario import Scenario
from plant.exceptions import ScenarioError

PATCH = {"x_min_m": 0.5, "x_max_m": 1.0, "mu_s": 0.1}


def _refusal(ground: dict) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict({"scenario": {"base": "paper"}, "ground": ground})
    return info.value


@pytest.mark.parametrize("patches, key, value", [
    ([PATCH, {**PATCH, "x_min_m": 2.0, "x_max_m": 3.0, "mu_s": -0.1}], "ground.patches[1].mu_s", -0.1),
    ([{**PATCH, "mu_c": 0.5}], "ground.patches[0].mu_c", 0.5),
    ([{**PATCH, "x_max_m": 0.2}], "ground.patches[0].x_max_m", 0.2),
    ([PATCH, 7], "ground.patches[1]", 7),
])
def test_a_bad_patch_field_is_named_with_its_index_and_its_value(patches, key, value):
    error = _refusal({"patches": patches})
    assert error.key == key, str(error)
    assert error.value == value
    assert f"{key} = {value!r} is not allowed" in str(error)


def test_an_unknown_key_of_a_patch_names_that_patch():
    error = _refusal({"patches": [PATCH, {**PATCH, "x_min_m": 2.0, "x_max_m": 3.0, "mu_k": 0.1}]})
    assert error.key == "ground.patches[1]" and "unknown: ['mu_k']" in str(error)


def test_overlapping_patches_name_the_later_patch_as_written_in_the_file():
    error = _refusal({"patches": [{**PATCH, "x_min_m": 2.0, "x_max_m": 3.0}, PATCH, {**PATCH, "x_min_m": 2.5,
                                                                                     "x_max_m": 4.0}]})
    assert error.key == "ground.patches[2].x_min_m" and error.value == 2.5, str(error)
    assert "does not overlap patches[0]" in str(error)


def test_a_plain_ground_key_still_names_the_key_and_the_files_value():
    error = _refusal({"mu_s": -1.0})
    assert error.key == "ground.mu_s" and error.value == -1.0


def test_a_push_on_the_mujoco_plant_names_its_entry():
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict({"scenario": {"base": "paper"}, "plant": {"backend": "mujoco"},
                            "events": [{"type": "speed", "t_s": 2.0, "speed_mps": 0.1},
                                       {"type": "push", "t_s": 2.0, "force_N": [0, 5, 0], "duration_s": 0.1}]})
    assert info.value.key == "events[1].type" and info.value.value == "push", str(info.value)


@pytest.mark.parametrize("target", [
    {"path": "circle", "radius_m": 1.0},
    {"speed_mps": 0.0, "yaw_rate_dps": 30.0},
    {"path": "line", "lateral_speed_mps": 0.1},
    {"path": "waypoints", "waypoints_m": [[0.0, 0.0], [1.0, 0.5], [2.0, 0.0]]},
])
def test_a_steering_path_builds_on_the_mujoco_plant(target):
    """Issue 21 phase 2: the MuJoCo plant runs the same controller, so a path that steers is no longer refused."""
    sc = Scenario.from_dict({"scenario": {"base": "turn"}, "plant": {"backend": "mujoco"}, "target": target})
    assert sc.plant_backend == "mujoco" and sc.path.steering


def test_a_steering_path_on_a_slope_is_still_refused_naming_the_path_key():
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict({"scenario": {"base": "turn"}, "ground": {"slope_deg": 5.0}})
    assert info.value.key == "target.path" and info.value.value == "circle", str(info.value)
