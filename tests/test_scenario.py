"""Scenario files: the shipped ones, validation errors naming file and key, overrides, TOML round trip."""

from __future__ import annotations

import numpy as np
import pytest

from bench.scenario import Scenario, dumps_toml, list_scenarios, load_scenario
from plant.exceptions import InputError, ScenarioError, UnknownNameError


def test_shipped_scenarios_load():
    names = list_scenarios()
    assert {"paper", "grippy", "short"} <= set(names)
    for name in names:
        sc = load_scenario(name)
        assert sc.name == name
        assert sc.K.shape == (3, 6)


def test_paper_is_the_papers_experiment():
    sc = load_scenario("paper")
    assert sc.ground.mu_s == 0.2
    assert sc.ground.mu_c == pytest.approx(0.18)
    assert sc.speed_mps == 0.2
    assert sc.n_steps == 20
    assert sc.gait.step_time_s == 0.25
    assert sc.gait.swing_apex_m == 0.2
    assert sc.husky.mass == 4.3
    assert sc.physics_dt_s == 1e-4 and sc.control_period_steps == 1
    np.testing.assert_array_equal(sc.K[:, :3], np.diag([0.0, 15.0, 20.0]))
    np.testing.assert_array_equal(sc.K[:, 3:], np.diag([5.0, 5.0, 0.0]))
    assert sc.duration_s == pytest.approx(sc.gait.stand_time_s + 5.0)


def test_grippy_is_the_authors_code_setting():
    sc = load_scenario("grippy")
    assert sc.ground.mu_s == 0.6 and sc.speed_mps == 0.5 and sc.n_steps == 20


def test_load_by_path_and_passthrough(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('[ground]\nmu_s = 0.4\n[run]\nn_steps = 3\n')
    sc = load_scenario(path)
    assert sc.name == "mine" and sc.ground.mu_s == 0.4 and sc.n_steps == 3
    assert load_scenario(sc) is sc
    assert load_scenario(str(path)).ground.mu_s == 0.4


def _write(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, key",
    [
        ("[grounds]\nmu_s = 0.2\n", "grounds"),
        ("[ground]\nmu = 0.2\n", "ground.mu"),
        ("[ground]\nmu_s = 0.0\n", "ground.mu_s"),
        ("[ground]\nmu_s = -0.3\n", "ground.mu_s"),
        ("[ground]\nmu_s = 0.3\nmu_c = 0.5\n", "ground.mu_c"),
        ("[robot]\nmass = -4.3\n", "robot.mass"),
        ("[robot]\ninertia = [0.1, 0.1]\n", "robot.inertia"),
        ("[gait]\nstep_time_s = 0.0\n", "gait.step_time_s"),
        ("[gait]\nattitude_control = 1\n", "gait.attitude_control"),
        ("[gait]\nstep_time_s = 0.25005\n", "gait.step_time_s"),
        ("[gait]\nstand_time_s = 0.0\n", "gait.stand_time_s"),
        ("[controller]\nkp = [1.0, 2.0]\n", "controller.kp"),
        ("[controller]\nkd = [1.0, -2.0, 0.0]\n", "controller.kd[1]"),
        ("[controller]\nu_min_N = true\n", "controller.u_min_N"),
        ("[target]\nspeed_mps = \"fast\"\n", "target.speed_mps"),
        ("[run]\nn_steps = 0\n", "run.n_steps"),
        ("[run]\nn_steps = 2.5\n", "run.n_steps"),
        ("[run]\nphysics_dt_s = 0.0\n", "run.physics_dt_s"),
        ("[run]\ncontrol_period_steps = 0\n", "run.control_period_steps"),
        ("[run]\nmin_height_m = 0.6\nmax_height_m = 0.5\n", "run.max_height_m"),
        ("[run]\nmax_tilt_deg = 95.0\n", "run.max_tilt_deg"),
        ("[initial]\npreload = \"yes\"\n", "initial.preload"),
        ("[scenario]\nname = \"\"\n", "scenario.name"),
        ("[ground\nmu_s = 0.2\n", "<syntax>"),
    ],
)
def test_bad_files_raise_scenario_error_naming_file_and_key(tmp_path, text, key):
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert err.key == key
    assert str(path) in str(err)
    assert key in str(err)
    assert isinstance(err, ValueError)


def test_unknown_name_lists_the_available_ones():
    with pytest.raises(UnknownNameError) as info:
        load_scenario("papr")
    assert "paper" in str(info.value) and "grippy" in str(info.value)


def test_missing_file_and_bad_type():
    with pytest.raises(ScenarioError):
        load_scenario("/nonexistent/dir/x.toml")
    with pytest.raises(InputError):
        load_scenario(42)


def test_overrides_apply_and_validate():
    sc = load_scenario("paper")
    over = sc.with_overrides({"ground.mu_s": 0.3, "run.n_steps": 4, "gait.attitude_control": False})
    assert over.ground.mu_s == 0.3 and over.ground.mu_c == pytest.approx(0.27)
    assert over.n_steps == 4 and over.gait.attitude_control is False
    assert sc.ground.mu_s == 0.2  # the original is unchanged
    assert sc.with_overrides({}) is sc
    with pytest.raises(ScenarioError, match="ground.mu_z"):
        sc.with_overrides({"ground.mu_z": 0.3})
    with pytest.raises(ScenarioError, match="mu_s"):
        sc.with_overrides({"mu_s": 0.3})
    with pytest.raises(ScenarioError, match="ground.mu_s"):
        sc.with_overrides({"ground.mu_s": -1.0})


def test_toml_text_round_trip():
    for name in ("paper", "grippy"):
        sc = load_scenario(name).with_overrides({"target.speed_mps": 0.3})
        text = sc.to_toml_text()
        import tomllib

        again = Scenario.from_dict(tomllib.loads(text))
        assert again.data == sc.data
        assert again.speed_mps == 0.3
        np.testing.assert_array_equal(again.K, sc.K)
        assert sc.toml_text == text


def test_dumps_toml_rejects_unsupported_values():
    with pytest.raises(InputError):
        dumps_toml({"a": {"b": {1, 2}}})
