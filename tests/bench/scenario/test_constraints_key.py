"""``[model] constraints`` and ``[model] force_max_N`` (bench/scenario/events.py ``parse_model``): the row classes
the enforcers enforce and the force bound the model believes; a bad value names its field."""

from __future__ import annotations

import math

import pytest

from bench.scenario import Scenario, load_scenario
from plant.exceptions import ScenarioError

BOUND = ["unilateral", "friction", "force_bound"]


def _with(model: dict) -> Scenario:
    return Scenario.from_dict({"scenario": {"base": "short", "name": "rows_test"}, "model": model}, source="<test>")


def test_the_default_is_the_papers_rows():
    model = load_scenario("paper").model
    assert model.constraints == ("unilateral", "friction") and model.force_max_N == math.inf
    assert not model.force_bound


def test_the_force_bound_on():
    model = _with({"constraints": BOUND, "force_max_N": 30}).model
    assert model.force_bound and model.force_max_N == 30.0
    assert model.constraints == ("unilateral", "friction", "force_bound")
    assert _with({"constraints": ["force_bound", "friction", "unilateral"], "force_max_N": 30.0}).model.force_bound


def test_a_bound_without_the_class_is_checked_and_off():
    assert _with({"force_max_N": 30.0}).model.force_max_N == math.inf
    with pytest.raises(ScenarioError, match="model.force_max_N"):
        _with({"force_max_N": -3.0})


def test_the_workspace_rows_on_with_the_plants_ranges():
    ranges = {"leg_length_m": [0.17, 0.65], "hip_frontal_rad": [-0.15, 0.1], "hip_sagittal_rad": [-0.38, 0.41]}
    sc = Scenario.from_dict({"scenario": {"base": "short", "name": "rows_test"}, "actuators": ranges,
                             "model": {"constraints": ["workspace", "unilateral", "friction"],
                                       "workspace_preview_s": 0.05}}, source="<test>")
    assert sc.model.workspace and sc.model.workspace_preview_s == 0.05
    assert sc.model.constraints == ("unilateral", "friction", "workspace")
    with pytest.raises(ScenarioError, match="actuators.hip_frontal_rad"):
        Scenario.from_dict({"scenario": {"base": "short", "name": "rows_test"},
                            "actuators": {**ranges, "hip_frontal_rad": [-0.15, math.inf]},
                            "model": {"constraints": ["unilateral", "friction", "workspace"]}}, source="<test>")


@pytest.mark.parametrize("model, field, words", [
    ({"constraints": ["friction"]}, "model.constraints", "unilateral"),
    ({"constraints": ["unilateral"]}, "model.constraints", "friction"),
    ({"constraints": []}, "model.constraints", "unilateral and friction"),
    ({"constraints": ["unilateral", "friction", "workspace"]}, "actuators", "finite leg_length_m"),
    ({"workspace_preview_s": 0.0}, "model.workspace_preview_s", "> 0"),
    ({"workspace_preview_s": math.inf}, "model.workspace_preview_s", "finite"),
    ({"workspace_preview_s": "long"}, "model.workspace_preview_s", "finite"),
    ({"constraints": ["unilateral", "friction", "torque"]}, "model.constraints", "force_bound"),
    ({"constraints": ["unilateral", "friction", "friction"]}, "model.constraints", "each once"),
    ({"constraints": "unilateral"}, "model.constraints", "a list"),
    ({"constraints": BOUND}, "model.force_max_N", "required"),
    ({"constraints": BOUND, "force_max_N": 0.0}, "model.force_max_N", "> 0"),
    ({"constraints": BOUND, "force_max_N": "big"}, "model.force_max_N", "finite"),
    ({"constraints": BOUND, "force_max_N": math.nan}, "model.force_max_N", "finite"),
])
def test_bad_values_name_the_field(model, field, words):
    with pytest.raises(ScenarioError, match=field) as err:
        _with(model)
    assert words in str(err.value)


def test_the_mujoco_plant_refuses_the_workspace_rows_either_way():
    """The workspace rows need [actuators]; the MuJoCo plant refuses [actuators]: both refusals name the table."""
    ranges = {"leg_length_m": [0.17, 0.65], "hip_frontal_rad": [-0.15, 0.1], "hip_sagittal_rad": [-0.38, 0.41]}
    for extra in ({}, {"actuators": ranges}):
        with pytest.raises(ScenarioError, match="actuators"):
            Scenario.from_dict({"scenario": {"base": "short", "name": "rows_test"}, "plant": {"backend": "mujoco"},
                                "model": {"constraints": ["unilateral", "friction", "workspace"]}, **extra},
                               source="<test>")
