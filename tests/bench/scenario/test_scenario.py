"""Scenario files: the shipped ones, validation errors naming file and key, overrides, TOML round trip."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from bench.scenario import DEFAULTS, Scenario, dumps_toml, list_scenarios, load_scenario
from bench.store import fingerprint
from governors.tip import DEFAULT_WORKSPACE_PREVIEW_S
from plant.exceptions import InputError, ScenarioError, UnknownNameError
from plant.gait import GaitParams
from plant.params import GroundParams, HuskyParams, as_dict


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
        ("[report]\nnotes = \"one\"\n", "report.notes"),
        ("[report]\nnotes = [1]\n", "report.notes"),
        ("[report]\nunbound_note = 3\n", "report.unbound_note"),
        ("[scenario]\nbase = \"nosuch\"\n", "scenario.base"),
        ("[scenario]\nbase = \"missing.toml\"\n", "scenario.base"),
        ("[scenario]\nbase = \"bad.toml\"\n", "scenario.base"),
        ("[scenario]\nbase = 3\n", "scenario.base"),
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


# ------------------------------------------------------------------ inheritance
BEFORE = Path(__file__).resolve().parent / "data" / "scenarios_before_inheritance.json"
"""Every shipped scenario as the full files loaded before they inherited (values and table, saved as JSON)."""


def _resolved_values(sc: Scenario) -> dict:
    def plain(value):
        if dataclasses.is_dataclass(value):
            return as_dict(value)
        return value.tolist() if isinstance(value, np.ndarray) else value

    skip = {"data", "source", "bases", "report_notes", "unbound_note", "pyramid", "pyramid_faces", "plant_backend",
            # added after the snapshot: at their defaults (checked below)
            "mujoco", "initial_com_offset_m", "randomize", "loop"}
    values = {f.name: plain(getattr(sc, f.name)) for f in dataclasses.fields(sc) if f.name not in skip}
    # the stress additions (bench.scenario.events, plant.params): a scenario that does not use them holds their
    # defaults, which the files saved before them did not have
    assert values.pop("events") == () and not sc.sensing.active
    assert values.pop("model") == {"mass_kg": sc.husky.mass, "mu_s": sc.ground.mu_s, "friction": "nominal",
                                   "constraints": ("unilateral", "friction"), "force_max_N": math.inf,
                                   "workspace_preview_s": DEFAULT_WORKSPACE_PREVIEW_S}
    values.pop("sensing")
    assert values.pop("actuators") is None  # [actuators] (docs/plant.md 2d): absent, no limits
    assert values["ground"].pop("slope_deg") == 0.0 and values["ground"].pop("patches") == []
    # the turning additions (issue 21: plant.path, plant.gait): a straight line, the turning terms at their defaults
    assert not sc.path.steering and values.pop("path")["path"] == "line"
    assert [values["gait"].pop(k) for k in ("heading_placement", "heading_gain", "attitude_heading")] == [True, 1.0,
                                                                                                         True]
    return values


@pytest.mark.parametrize("name", ["paper", "slippery", "grippy", "short", "paper_placement"])
def test_the_shipped_scenarios_resolve_to_the_full_files_they_replaced(name):
    before = json.loads(BEFORE.read_text())[name]
    sc = load_scenario(name)
    assert _resolved_values(sc) == before["resolved"]
    assert sc.plant_backend == "hrom" and sc.pyramid == "outer" and sc.pyramid_faces == 4  # keys added since: defaults
    assert sc.loop == "auto"
    assert not np.any(sc.initial_com_offset_m) and not sc.randomize.active
    table = {section: keys for section, keys in sc.data.items() if section != "report"}
    if name == "short":  # it listed only what differed from the defaults; the defaults are the paper's values
        assert all(before["table"][section].items() <= table[section].items() for section in before["table"])
    else:  # the resolved table is the old file's, to the key order: the metadata's scenario text is unchanged
        assert table == before["table"] and list(table) == list(before["table"])
        assert all(list(table[s]) == list(before["table"][s]) for s in table)
    assert ("base" not in sc.data["scenario"]) and (sc.bases == ()) == (name == "paper")


def test_a_child_takes_its_base_and_overrides_key_by_key(tmp_path):
    (tmp_path / "parent.toml").write_text('[scenario]\nname = "parent"\ndescription = "the parent"\nbase = "paper"\n'
                                          '[ground]\nmu_s = 0.3\nk_gz = 9000.0\n'
                                          '[report]\nnotes = ["from the parent"]\n')
    (tmp_path / "child.toml").write_text('[scenario]\nbase = "parent.toml"\n[ground]\nmu_s = 0.4\n[run]\nn_steps = 3\n')
    sc = load_scenario(tmp_path / "child.toml")
    paper = load_scenario("paper")
    assert sc.name == "child" and sc.description == ""  # the [scenario] table is not inherited
    assert sc.ground.mu_s == 0.4 and sc.ground.k_gz == 9000.0 and sc.n_steps == 3  # child, parent, child
    assert sc.gait == paper.gait and sc.speed_mps == paper.speed_mps  # the rest: the paper's
    assert sc.report_notes == ("from the parent",) and sc.unbound_note == paper.unbound_note
    assert sc.bases == (str(tmp_path / "parent.toml"), paper.source)
    assert sc.data["scenario"] == {} and list(sc.data)[:2] == ["scenario", "robot"]
    over = sc.with_overrides({"ground.mu_s": 0.5})
    assert over.bases == sc.bases and over.ground.k_gz == 9000.0
    with pytest.raises(ScenarioError, match="scenario.base"):
        sc.with_overrides({"scenario.base": "grippy"})
    again = Scenario.from_dict({"scenario": {"base": "paper"}, "ground": {"mu_s": 0.1}})
    assert again.ground.mu_s == 0.1 and as_dict(again.husky) == as_dict(paper.husky) and again.name == "unnamed"


def test_a_bad_value_in_a_base_names_the_base(tmp_path):
    (tmp_path / "base.toml").write_text("[ground]\nmu_s = -1.0\n")
    (tmp_path / "child.toml").write_text('[scenario]\nbase = "base.toml"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "child.toml")
    assert info.value.key == "ground.mu_s" and str(tmp_path / "base.toml") in str(info.value)


@pytest.mark.parametrize("files", [
    {"a.toml": 'base = "a.toml"'},
    {"a.toml": 'base = "b.toml"', "b.toml": 'base = "a.toml"'},
    {"a.toml": 'base = "b.toml"', "b.toml": 'base = "c.toml"', "c.toml": 'base = "b.toml"'},
])
def test_a_cyclic_base_is_refused_naming_it(tmp_path, files):
    for name, line in files.items():
        (tmp_path / name).write_text(f"[scenario]\n{line}\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "a.toml")
    assert info.value.key == "scenario.base" and "lead back" in str(info.value)
    assert str(info.value.value).endswith(".toml")


def test_the_fingerprint_covers_the_base_file(tmp_path):
    """A result's fingerprint hashes the resolved scenario text, so editing the base alone makes it stale."""
    base = tmp_path / "base.toml"
    base.write_text("[ground]\nmu_s = 0.3\n")
    (tmp_path / "child.toml").write_text('[scenario]\nbase = "base.toml"\n[run]\nn_steps = 2\n')

    def digest():
        text = load_scenario(tmp_path / "child.toml").to_toml_text()
        return fingerprint.for_definition({"scenario_toml": text, "enforcers": {}}, files={}).scenario

    before = digest()
    assert digest() == before
    base.write_text("[ground]\nmu_s = 0.35\n")
    assert digest() != before


def test_defaults_are_declared_once():
    """A key the file leaves out takes the plant dataclass default or :data:`bench.scenario.DEFAULTS`."""
    sc = Scenario.from_dict({})
    assert as_dict(sc.husky) == as_dict(HuskyParams()) and sc.ground == GroundParams() and sc.gait == GaitParams()
    run, ctrl = DEFAULTS["run"], DEFAULTS["controller"]
    assert (sc.n_steps, sc.physics_dt_s, sc.control_period_steps) == (run["n_steps"], run["physics_dt_s"],
                                                                      run["control_period_steps"])
    np.testing.assert_array_equal(sc.K, np.hstack([np.diag(ctrl["kp"]), np.diag(ctrl["kd"])]))
    assert sc.initial_height_m == sc.target_height_m == HuskyParams().leg_length
    assert sc.speed_mps == DEFAULTS["target"]["speed_mps"] and sc.report_notes == () and sc.unbound_note == ""
    fields_without_default = [f.name for f in dataclasses.fields(Scenario) if f.default is dataclasses.MISSING
                              and f.default_factory is dataclasses.MISSING]
    assert "n_steps" in fields_without_default and "speed_mps" in fields_without_default
