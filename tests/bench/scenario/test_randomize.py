"""The [randomize] table and initial.com_offset_m: validation, common random numbers, the offset's physics."""

from __future__ import annotations

import numpy as np
import pytest

import bench
from bench.loop.seam import initial_state
from bench.scenario import MAX_COM_OFFSET_M, load_scenario, randomize
from plant.exceptions import ScenarioError
from plant.hrom import HROM


def _short(**overrides):
    return load_scenario("short").with_overrides(overrides)


# ------------------------------------------------------------------ validation
@pytest.mark.parametrize("overrides, key", [
    ({"randomize.push_angle": 3.0}, "randomize.push_angle"),
    ({"randomize.com_offset_m": [0.0, -0.01, 0.0]}, "randomize.com_offset_m[1]"),
    ({"randomize.com_offset_m": [0.0, 0.01]}, "randomize.com_offset_m"),
    ({"randomize.com_offset_m": [0.0, "a", 0.0]}, "randomize.com_offset_m[1]"),
    ({"randomize.com_offset_m": [0.0, 0.2, 0.0]}, "randomize.com_offset_m[1]"),
    ({"initial.com_offset_m": [0.0, 0.0, 0.15]}, "initial.com_offset_m[2]"),
    ({"initial.com_offset_m": [0.0, 0.06, 0.0], "randomize.com_offset_m": [0.0, 0.05, 0.0]},
     "randomize.com_offset_m[1]"),
])
def test_bad_randomize_and_offset_values_are_scenario_errors_naming_the_key(overrides, key):
    with pytest.raises(ScenarioError, match=key.replace("[", r"\[").replace("]", r"\]")):
        _short(**overrides)


def test_the_default_randomises_nothing_and_a_width_activates_it():
    assert not _short().randomize.active and _short().randomize.describe() == []
    spec = _short(**{"randomize.com_offset_m": [0.0, 0.02, 0.0]}).randomize
    assert spec.active and spec.com_offset_m == (0.0, 0.02, 0.0) and "w = [0, 0.02, 0] m" in spec.describe()[0]
    assert MAX_COM_OFFSET_M == 0.1


# ------------------------------------------------------------------ the draws
def test_draws_are_common_random_numbers_of_seed_cell_and_trial():
    sc = _short(**{"randomize.com_offset_m": [0.01, 0.02, 0.0], "initial.com_offset_m": [0.0, 0.005, 0.0]})
    cell = randomize.cell_key({"ground.mu_s": 0.3})
    a = randomize.draw_trial(sc, 7, cell, 3)
    assert a == randomize.draw_trial(sc, 7, cell, 3)  # reproducible: no hidden state
    assert a != randomize.draw_trial(sc, 7, cell, 4)
    assert a != randomize.draw_trial(sc, 8, cell, 3)
    assert a != randomize.draw_trial(sc, 7, randomize.cell_key({"ground.mu_s": 0.4}), 3)
    offset = np.array(a["initial.com_offset_m"])
    assert offset[2] == 0.0  # a zero width draws nothing on that axis
    assert abs(offset[0]) <= 0.01 and abs(offset[1] - 0.005) <= 0.02
    # the documented derivation: PCG64 of SeedSequence([seed, hash(cell), trial], spawn_key=(stream,))
    sequence = np.random.SeedSequence(randomize.trial_entropy(7, cell, 3),
                                      spawn_key=(randomize.STREAMS["com_offset_m"],))
    unit = np.random.Generator(np.random.PCG64(sequence)).uniform(-1.0, 1.0, size=3)
    assert offset == pytest.approx(np.array([0.0, 0.005, 0.0]) + unit * [0.01, 0.02, 0.0], abs=0)


def test_draws_are_uniform_over_the_declared_widths():
    sc = _short(**{"randomize.com_offset_m": [0.0, 0.03, 0.0]})
    y = np.array([randomize.draw_trial(sc, 0, "c", k)["initial.com_offset_m"][1] for k in range(4000)])
    assert y.min() >= -0.03 and y.max() <= 0.03
    assert abs(y.mean()) < 4 * 0.03 / np.sqrt(3) / np.sqrt(len(y))  # 4 standard errors of the mean
    assert y.std() == pytest.approx(0.03 / np.sqrt(3), rel=0.05)  # U(-w, w) has std w / sqrt(3)


def test_cell_key_is_canonical():
    assert randomize.cell_key({"target.speed_mps": 0.3, "ground.mu_s": 0.1}) == "ground.mu_s=0.1;target.speed_mps=0.3"
    assert randomize.cell_key({"run.n_steps": 4}) == "run.n_steps=4"
    assert randomize.draw_trial(_short(), 0, "c", 0) == {}


# ------------------------------------------------------------------ the offset in the loop
def test_initial_offset_moves_the_body_and_leaves_the_feet_and_anchors():
    offset = np.array([0.02, -0.03, 0.01])
    sc = _short(**{"initial.com_offset_m": offset.tolist()})
    plant = HROM(sc.husky, sc.ground, backend="fast")
    x = initial_state(plant, sc)
    x0 = initial_state(plant, _short())
    assert np.array_equal(x0, plant.standing_state(sc.initial_height_m, preload=sc.preload))  # zero offset: untouched
    assert x[33:36] - x0[33:36] == pytest.approx(offset, abs=1e-15)
    assert plant.foot_positions(x) == pytest.approx(plant.foot_positions(x0), abs=1e-12)
    assert np.array_equal(x[42:54], x0[42:54])  # anchors and odometers
    assert not np.array_equal(x[0:12], x0[0:12])  # the legs lean


def test_the_offset_is_the_controllers_first_error_and_zero_is_bit_identical():
    dy = 0.03
    sc = _short(**{"initial.com_offset_m": [0.0, dy, 0.0], "run.n_steps": 1})
    log = bench.run(sc, "none").log
    kp_y = sc.K[1, 1]
    # standing phase, first row: a = K (x_stand - x_p) with zero velocity: a_y = -kp_y dy
    assert log["a_y"].iloc[0] == pytest.approx(-kp_y * dy, rel=1e-12)
    assert log["p_y"].iloc[0] == pytest.approx(dy, abs=1e-15)
    plain = bench.run(_short(**{"run.n_steps": 1}), "none").log
    zero = bench.run(_short(**{"run.n_steps": 1, "initial.com_offset_m": [0.0, 0.0, 0.0]}), "none").log
    cols = [c for c in plain.columns if c != "compute_ns"]
    assert plain[cols].equals(zero[cols])


# ------------------------------------------------------------------ indexed overrides
def test_one_element_of_a_list_key_can_be_overridden():
    sc = _short(**{"initial.com_offset_m[1]": 0.02, "controller.kp[2]": 25.0})
    assert list(sc.initial_com_offset_m) == [0.0, 0.02, 0.0]  # from the default list
    assert sc.K[2, 2] == 25.0 and sc.K[1, 1] == load_scenario("short").K[1, 1]
    assert sc.data["controller"]["kp"][2] == 25.0
    hips = _short(**{"robot.hip_offsets[0][1]": -0.12}).husky.hip_offsets
    assert hips[0, 1] == -0.12 and hips[1, 1] == 0.1
    assert _short(**{"initial.com_offset_m[1]": 0.02}).to_toml_text() == _short(
        **{"initial.com_offset_m": [0.0, 0.02, 0.0]}).to_toml_text()


@pytest.mark.parametrize("key, value, needle", [
    ("initial.com_offset_m[3]", 0.1, "a list of 3"),
    ("initial.nope[0]", 0.1, "not a scenario key"),
    ("ground.mu_s[0]", 0.1, "not a list"),
    ("initial.com_offset_m[1]", [0.1], "one number"),
    ("initial.com_offset_m[1]", 0.5, r"initial.com_offset_m\[1\]"),  # the table's own validation
    ("initial.com_offset_m[x]", 0.1, "SECTION.KEY"),
])
def test_bad_indexed_overrides_are_scenario_errors_naming_the_key(key, value, needle):
    with pytest.raises(ScenarioError, match=needle):
        _short(**{key: value})
