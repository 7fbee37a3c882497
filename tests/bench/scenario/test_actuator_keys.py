"""The optional ``[actuators]`` table (docs/plant.md 2d): None without it, the plant dataclass's checks naming the key,
infinities from TOML, inheritance and overrides, and MuJoCo's refusal."""

from __future__ import annotations

import math
import tomllib

import pytest

from bench.scenario import Scenario, load_scenario
from bench.scenario.keys import SECTIONS
from plant.exceptions import InputError, ScenarioError
from plant.params import ActuatorParams


def _scenario(actuators: dict, **tables) -> Scenario:
    return Scenario.from_dict({"scenario": {"base": "short"}, "actuators": actuators, **tables})


def test_without_the_table_there_are_no_limits_and_every_field_is_a_key():
    assert load_scenario("short").actuators is None
    assert SECTIONS["actuators"] == tuple(ActuatorParams.__dataclass_fields__)


def test_the_table_makes_the_params_with_toml_infinities():
    text = """
[scenario]
base = "short"
[actuators]
leg_force_max_N = 30.0
leg_length_m = [0.3, inf]
hip_frontal_rad = [-inf, 0.2]
leg_rate_max_mps = inf
"""
    sc = Scenario.from_dict(tomllib.loads(text))
    act = sc.actuators
    assert act == ActuatorParams(leg_force_max_N=30.0, leg_length_m=(0.3, math.inf), hip_frontal_rad=(-math.inf, 0.2))
    assert act.enabled and "inf" in sc.to_toml_text()
    assert Scenario.from_dict(tomllib.loads(sc.to_toml_text())).actuators == act  # written back and read again
    assert _scenario({}).actuators == ActuatorParams() and not _scenario({}).actuators.enabled


def test_an_override_adds_the_table():
    sc = load_scenario("short").with_overrides({"actuators.leg_force_max_N": 12.0})
    assert sc.actuators == ActuatorParams(leg_force_max_N=12.0)


@pytest.mark.parametrize("table, key, value", [
    ({"leg_force_max_N": -1.0}, "actuators.leg_force_max_N", -1.0),
    ({"leg_force_max_N": 0}, "actuators.leg_force_max_N", 0),
    ({"hip_rate_max_radps": "fast"}, "actuators.hip_rate_max_radps", "fast"),
    ({"leg_accel_max_mps2": False}, "actuators.leg_accel_max_mps2", False),
    ({"leg_length_m": [0.6, 0.3]}, "actuators.leg_length_m", [0.6, 0.3]),
    ({"hip_sagittal_rad": [0.1]}, "actuators.hip_sagittal_rad", [0.1]),
    ({"hip_frontal_rad": "wide"}, "actuators.hip_frontal_rad", "wide"),
])
def test_a_bad_value_names_the_key_the_value_and_the_range(table, key, value):
    with pytest.raises(ScenarioError) as info:
        _scenario(table)
    assert isinstance(info.value, InputError) and info.value.key == key, str(info.value)
    assert info.value.value == value and "allowed" in str(info.value)


def test_an_unknown_key_is_refused():
    with pytest.raises(ScenarioError) as info:
        _scenario({"torque_max_Nm": 3.0})
    assert info.value.key == "actuators.torque_max_Nm"


def test_the_mujoco_plant_takes_the_table():  # docs/mujoco.md section 8 (it was refused before)
    sc = _scenario({"leg_force_max_N": 30.0}, plant={"backend": "mujoco"})
    assert sc.plant_backend == "mujoco" and sc.actuators.leg_force_max_N == 30.0 and sc.actuators.enabled
    assert _scenario_without(plant={"backend": "mujoco"}).actuators is None


def _scenario_without(**tables) -> Scenario:
    return Scenario.from_dict({"scenario": {"base": "short"}, **tables})
