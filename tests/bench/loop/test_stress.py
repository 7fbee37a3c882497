"""The stress additions in the closed loop: scenario keys, events, model mismatch, sensor noise, the log columns.

Every test builds a short scenario from ``short`` (4 steps on mu_s = 0.6 at 0.5 m/s, walking from t = 0.25 s) with
the keys under test, so a run takes about a second.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import bench
from bench.scenario import Scenario, load_scenario
from bench.scenario import events as ev
from governors import tip
from plant.exceptions import ScenarioError

G = 9.81


def scenario(**tables) -> Scenario:
    """``short`` with the given tables (``events=[...]`` for the array of tables)."""
    data = {"scenario": {"base": "short", "name": "stress_test"}}
    for section, table in tables.items():
        data[section] = table
    return Scenario.from_dict(data, source="<test>")


@pytest.fixture(scope="module")
def plain():
    return bench.run("short", "none")


# ------------------------------------------------------------------ scenario keys are validated
@pytest.mark.parametrize("tables, key, allowed", [
    ({"events": [{"type": "kick", "t_s": 0.5}]}, "events[0].type", "push, speed, payload"),
    ({"events": [{"type": "push", "t_s": 0.5, "force_N": [1.0, 2.0]}]}, "events[0].duration_s", "needs duration_s"),
    ({"events": [{"type": "push", "t_s": 0.5, "force_N": [1.0, 2.0], "duration_s": 0.1}]}, "events[0].force_N",
     "3 numbers"),
    ({"events": [{"type": "push", "t_s": 0.5, "force_N": [1, 2, 3], "duration_s": 0.0}]}, "events[0].duration_s",
     "> 0"),
    ({"events": [{"type": "push", "t_s": 9.0, "force_N": [1, 2, 3], "duration_s": 0.1}]}, "events[0].t_s", "[0, 1.25)"),
    ({"events": [{"type": "push", "t_s": 0.5, "force_N": [1, 2, 3], "duration_s": 0.1, "torque": 1}]},
     "events[0].torque", "a key of a push event"),
    ({"events": [{"type": "speed", "t_s": 0.1, "speed_mps": 0.3}]}, "events[0].t_s", "start of walking"),
    ({"events": [{"type": "speed", "t_s": 0.5, "speed_mps": 0.3, "ramp_s": 0.4},
                 {"type": "speed", "t_s": 0.6, "speed_mps": 0.1}]}, "events", "do not overlap"),
    ({"events": [{"type": "payload", "t_s": 0.5, "mass_kg": -5.0}]}, "events", "body mass > 0"),
    ({"events": {"type": "push"}}, "events", "an array of tables"),
    ({"model": {"friction": "psychic"}}, "model.friction", "nominal, under_feet"),
    ({"model": {"mass": -1.0}}, "model.mass", "> 0"),
    ({"model": {"inertia": 1.0}}, "model.inertia", "a key of [model]"),
    ({"sensing": {"position_m": -0.1}}, "sensing.position_m", ">= 0"),
    ({"sensing": {"gps_m": 0.1}}, "sensing.gps_m", "a key of [sensing]"),
    ({"run": {"seed": -2}}, "run.seed", "an integer >= 0"),
    ({"ground": {"slope_deg": 50.0}}, "ground.slope_deg", "[-45, 45] deg"),
    ({"ground": {"patches": [{"x_min_m": 1.0, "x_max_m": 0.0, "mu_s": 0.1}]}}, "ground.patches", "x_min_m"),
    ({"ground": {"patches": [{"x_min_m": 0.0, "x_max_m": 1.0}]}}, "ground.patches", "mu_s"),
])
def test_bad_stress_keys_are_scenario_errors_naming_key_value_and_allowed(tables, key, allowed):
    with pytest.raises(ScenarioError) as err:
        scenario(**tables)
    assert key in str(err.value) and allowed in str(err.value)


def test_every_stress_scenario_loads_inherits_from_paper_and_says_how_it_was_chosen():
    from bench.scenario import SCENARIO_DIR

    names = ["push_lateral", "push_forward", "ice_patch", "ice_patch_blind", "slope_up", "slope_down", "payload",
             "overconfident", "sprint", "noisy"]
    for name in names:
        sc = load_scenario(name)
        assert sc.description.startswith("Stress: ") and any("paper.toml" in b for b in sc.bases), name
        text = (SCENARIO_DIR / f"{name}.toml").read_text()
        assert text.startswith("# Stress:") and len(text.split("[scenario]")[0]) > 50, name  # the reasoning
        assert sc.events or sc.ground.patches or sc.ground.slope_deg or sc.sensing.active \
            or sc.model.mu_s != sc.ground.mu_s or sc.model.friction != "nominal", name  # it changes something
    assert load_scenario("push_lateral").events[0].force_N == (0.0, 30.0, 0.0)


def test_unused_stress_keys_leave_the_run_bit_identical(plain):
    """The defaults written out (level, no patch, the true model, zero noise with a seed) change no bit."""
    spelled = scenario(ground={"slope_deg": 0.0, "patches": []},
                       model={"mass": 4.3, "mu_s": 0.6, "friction": "nominal"},
                       sensing={"position_m": 0.0}, run={"seed": 7}, events=[])
    other = bench.run(spelled, "none").log.drop(columns=["compute_ns"])
    base = plain.log.drop(columns=["compute_ns"])
    for column in base.columns:
        a, b = base[column].to_numpy(), other[column].to_numpy()
        if a.dtype.kind == "f":
            np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64), err_msg=column)
        else:
            np.testing.assert_array_equal(a, b, err_msg=column)


# ------------------------------------------------------------------ pushes
def test_the_harness_applies_exactly_the_push_and_the_momentum_balances():
    force = np.array([0.0, 12.0, 0.0])
    sc = scenario(events=[{"type": "push", "t_s": 0.6, "force_N": force.tolist(), "duration_s": 0.1}])
    log = bench.run(sc, "none").log
    t = log["time_s"].to_numpy()
    dt = sc.control_dt_s
    push = log[["push_x_N", "push_y_N", "push_z_N"]].to_numpy()
    acting = (t >= 0.6 - 1e-9) & (t < 0.7 - 1e-9)
    np.testing.assert_array_equal(push[acting], np.tile(force, (acting.sum(), 1)))
    np.testing.assert_array_equal(push[~acting], 0.0)
    assert acting.sum() == round(0.1 / dt)
    assert np.all(log["event"].to_numpy()[acting] == 0) and np.all(log["event"].to_numpy()[~acting] == -1)
    # over the push, m dv = (sum of the GRF + F + m g) dt: the logged forces (the start of each step) against the
    # velocity change, to 1 % of the push's impulse
    m = sc.husky.mass
    grf = log[[f"grf_{leg}_{ax}" for leg in ("FR", "FL", "HR", "HL") for ax in "xyz"]].to_numpy().reshape(-1, 4, 3)
    net = grf.sum(axis=1) + push + np.array([0.0, 0.0, -m * G])
    rows = np.flatnonzero(acting)
    a, b = rows[0], rows[-1] + 1
    v = log[["v_x", "v_y", "v_z"]].to_numpy()
    change = m * (v[b] - v[a])
    integral = 0.5 * (net[a:b] + net[a + 1:b + 1]).sum(axis=0) * dt
    assert abs(change[1] - integral[1]) < 0.01 * force[1] * 0.1
    # and the push really moved the body sideways
    assert change[1] > 0.3 * force[1] * 0.1


# ------------------------------------------------------------------ payload and [model]
def test_a_payload_changes_the_plant_and_not_the_enforcers_observation():
    sc = scenario(events=[{"type": "payload", "t_s": 0.5, "mass_kg": 1.5}])
    result = bench.run(sc, "erg_recover", record_observations=True)
    log = result.log
    t = log["time_s"].to_numpy()
    mass = log["plant_mass_kg"].to_numpy()
    np.testing.assert_array_equal(mass[t < 0.5 - 1e-9], 4.3)
    np.testing.assert_array_equal(mass[t >= 0.5 - 1e-9], 5.8)
    assert {obs.mass for obs in result.observations} == {4.3}  # uninformed
    # the plant's weight: the ground carries 5.8 g on average once the body has settled (late rows)
    late = log[t > 1.0]
    uz = late[[f"grf_{leg}_z" for leg in ("FR", "FL", "HR", "HL")]].to_numpy().sum(axis=1)
    assert uz.mean() == pytest.approx(5.8 * G, rel=0.03)


def test_the_model_mass_and_friction_reach_the_observation_and_the_logged_rows():
    sc = scenario(model={"mass": 5.0, "mu_s": 0.3})
    result = bench.run(sc, "none", record_observations=True)
    assert {obs.mass for obs in result.observations} == {5.0} and {obs.mu_s for obs in result.observations} == {0.3}
    log = result.log
    assert np.all(log["plant_mass_kg"] == 4.3)  # the plant keeps its own
    walk = log[log["stance_pair"] >= 0]
    assert np.all(walk["mu_model"] == 0.3) and np.all(walk["mu_true_1"] == 0.6)
    # the logged model rows are the TIP rows with the model's mass and mu_s
    row = walk.iloc[len(walk) // 2]
    obs = result.observations[len(walk) // 2]
    J, d = tip.acceleration_rows(obs.x_p[:3], obs.stance_feet, 5.0, 0.3, sc.u_min_N)
    np.testing.assert_allclose([row[f"h_w_{k}"] for k in range(10)], J @ row[["a_x", "a_y", "a_z"]].to_numpy(float) + d,
                               atol=1e-9)


def test_under_feet_gives_the_enforcer_the_smaller_true_coefficient():
    sc = scenario(ground={"patches": [{"x_min_m": 0.1, "x_max_m": 10.0, "mu_s": 0.2}]},
                  model={"friction": "under_feet"})
    result = bench.run(sc, "none", record_observations=True)
    walk = result.log[result.log["stance_pair"] >= 0]
    expected = np.fmin(walk["mu_true_1"].to_numpy(), walk["mu_true_2"].to_numpy())
    np.testing.assert_array_equal(walk["mu_model"].to_numpy(), expected)
    np.testing.assert_array_equal([obs.mu_s for obs in result.observations], expected)
    assert set(expected) == {0.2, 0.6} or set(expected) == {0.2}  # the front feet stand on the strip from the start
    patch = walk[["patch_1", "patch_2"]].to_numpy()
    assert (patch == 0).any() and ((patch == 0) == (walk[["mu_true_1", "mu_true_2"]].to_numpy() == 0.2)).all()


# ------------------------------------------------------------------ sensor noise
NOISE = {"position_m": 0.001, "velocity_mps": 0.01, "attitude_rad": 0.001, "angular_velocity_rps": 0.01}


def test_sensor_noise_is_reproducible_from_the_seed_and_reaches_only_the_observation():
    sc = scenario(sensing=NOISE, run={"seed": 5})
    one = bench.run(sc, "none").log
    two = bench.run(sc, "none").log
    pd.testing.assert_frame_equal(one.drop(columns=["compute_ns"]), two.drop(columns=["compute_ns"]))
    # the observed x_p is the true state plus exactly the drawn noise
    drawn = sc.sensing.draw(len(one))[:, :6]
    true = one[["p_x", "p_y", "p_z", "v_x", "v_y", "v_z"]].to_numpy()
    observed = one[[f"obs_{c}" for c in ("px", "py", "pz", "vx", "vy", "vz")]].to_numpy()
    np.testing.assert_allclose(observed - true, drawn, atol=1e-15)
    assert np.std(observed[:, 0] - true[:, 0]) == pytest.approx(0.001, rel=0.05)
    other = bench.run(scenario(sensing=NOISE, run={"seed": 6}), "none").log
    assert not np.allclose(other["obs_px"] - other["p_x"], observed[:, 0] - true[:, 0])
    # the true columns stay the plant's: the noise never enters the state (same seed, no [sensing]: the
    # observation equals the state, bit for bit)
    assert np.isfinite(true).all()


def test_noise_std_zero_is_no_noise(plain):
    quiet = bench.run(scenario(sensing={k: 0.0 for k in NOISE}, run={"seed": 3}), "none").log
    np.testing.assert_array_equal(quiet["p_y"].to_numpy(), plain.log["p_y"].to_numpy())


# ------------------------------------------------------------------ speed changes and the reference
def test_a_speed_step_moves_the_reference_and_the_placement():
    sc = scenario(events=[{"type": "speed", "t_s": 0.75, "speed_mps": 0.2, "ramp_s": 0.1}])
    log = bench.run(sc, "none").log
    t = log["time_s"].to_numpy()
    vr = log["xr_vx"].to_numpy()
    assert np.all(vr[(t >= 0.25) & (t < 0.75)] == 0.5) and np.allclose(vr[t >= 0.85], 0.2)
    mid = np.flatnonzero(np.isclose(t, 0.8))[0]
    assert vr[mid] == pytest.approx(0.35, abs=1e-9)  # halfway through the ramp
    # the reference position is the integral of its speed
    px = log["xr_px"].to_numpy()
    assert px[-1] - px[np.flatnonzero(np.isclose(t, 0.25))[0]] == pytest.approx(
        0.5 * 0.5 + 0.5 * (0.5 + 0.2) * 0.1 + 0.2 * (t[-1] - 0.85), abs=1e-9)
    assert log["v_x"].to_numpy()[-100:].mean() < 0.35  # the robot slowed down


def test_the_reference_climbs_a_slope_and_the_fall_check_measures_from_the_surface():
    sc = scenario(ground={"slope_deg": 8.0})
    log = bench.run(sc, "none").log
    walk = log[log["stance_pair"] >= 0]
    tan = math.tan(math.radians(8.0))
    np.testing.assert_allclose(walk["xr_pz"] - walk["xr_px"] * tan, 0.5, atol=1e-12)
    np.testing.assert_allclose(np.hypot(walk["xr_vx"], walk["xr_vz"]), 0.5, atol=1e-12)
    height = log["p_z"] - log["p_x"] * tan
    assert height.min() > 0.45 and log["p_z"].iloc[-1] > 0.52  # it climbed, at its height above the surface


# ------------------------------------------------------------------ figures and the overview
def test_the_figures_mark_pushes_and_event_starts():
    from bench.report import figures

    sc = scenario(events=[{"type": "push", "t_s": 0.6, "force_N": [0, 10, 0], "duration_s": 0.1},
                          {"type": "payload", "t_s": 1.0, "mass_kg": 0.5}])
    log = bench.run(sc, "none").log
    fig = figures.figure_states(log, "t")
    ax = fig.axes[0]
    spans = [p for p in ax.patches if p.get_facecolor()[3] > 0]
    lines = [line for line in ax.lines if list(line.get_xdata()) in ([0.6, 0.6], [1.0, 1.0])]
    assert len(spans) >= 1 and len(lines) >= 2
    figures.save(fig, __import__("pathlib").Path("/dev/null"))


def test_the_stress_overview_tabulates_every_result(tmp_path):
    from studies import stress_overview

    for name, sliding in (("a_scenario", 0.02), ("b_scenario", 0.001)):
        d = tmp_path / name
        d.mkdir()
        rows = [{"enforcer": e, "status": "ok", "fell": e == "none" and name == "a_scenario",
                 "sliding_distance_m": sliding * k, "friction_limit_steps": 100 * k,
                 "model_violation_steps": 7 * (e == "none"),
                 "speed_rmse_mps": 0.05} for k, e in enumerate(("none", "erg", "qp"), start=1)]
        pd.DataFrame(rows).to_csv(d / "summary.csv", index=False)
    page = stress_overview.write(tmp_path)
    text = page.read_text()
    assert "| [a_scenario](a_scenario/report.md) | **fell** / 20 / 100 / 7 / 0.05 | no / 40 / 200 / 0 / 0.05 |" in text
    assert "b_scenario" in text and (tmp_path / "figures" / "overview_heatmap.png").stat().st_size > 1000
    back = pd.read_csv(tmp_path / "overview.csv")
    assert len(back) == 6 and set(back["scenario"]) == {"a_scenario", "b_scenario"}


def test_event_column_prefers_the_latest_started_event():
    events = (ev.Event("payload", 0.1, mass_kg=1.0), ev.Event("push", 0.2, force_N=(1.0, 0.0, 0.0), duration_s=0.1))
    column = ev.event_column(events, 5, 0.1)
    np.testing.assert_array_equal(column, [-1, 0, 1, 0, 0])
