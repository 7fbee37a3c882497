"""The closed loop end to end (bench.loop.run): log schema and contents, enforcer slot, observations, falls,
overrides, metrics."""

from __future__ import annotations

import numpy as np
import pytest

import bench
from bench.analysis import metrics
from bench.analysis.schema import COLUMN_NAMES, check_log
from governors import tip
from governors.base import Command
from governors.none import NoEnforcer
from plant.exceptions import InputError, ScenarioError


class Recorder(NoEnforcer):
    """``none`` that remembers its calls."""

    name = "recorder"

    def __init__(self):
        self.resets = []
        self.calls = 0

    def reset(self, obs):
        self.resets.append(obs)

    def command(self, obs):
        self.calls += 1
        return super().command(obs)


class Kicker:
    """Commands an absurd sideways acceleration: the robot must fall."""

    name = "kicker"

    def reset(self, obs):
        pass

    def command(self, obs):
        return Command(a=np.array([0.0, 60.0, 0.0]), status="kick", iterations=3, solver_time_us=1.5)


@pytest.fixture(scope="module")
def short_run():
    rec = Recorder()
    return bench.run("short", rec, record_observations=True), rec


def test_log_has_the_schema_and_one_row_per_control_step(short_run):
    result, _ = short_run
    log = result.log
    check_log(log)
    assert tuple(log.columns) == COLUMN_NAMES
    sc = result.scenario
    assert len(log) == round(sc.duration_s / sc.control_dt_s)
    np.testing.assert_allclose(np.diff(log["time_s"]), sc.control_dt_s, atol=1e-12)
    assert set(result.summary) == set(metrics.SUMMARY_KEYS)
    assert result.enforcer_name == "recorder"
    assert result.wall_time_s > 0


def test_standing_then_alternating_pairs_at_the_step_times(short_run):
    result, _ = short_run
    log = result.log
    sc = result.scenario
    T, stand = sc.gait.step_time_s, sc.gait.stand_time_s
    standing = log["time_s"] < stand - 1e-9
    assert (log.loc[standing, "stance_pair"] == -1).all()
    assert (log.loc[standing, "compute_ns"] == 0).all()
    walk = log[~standing]
    expected = (np.floor((walk["time_s"] - stand) / T + 1e-9).astype(int) % 2).to_numpy()
    np.testing.assert_array_equal(walk["stance_pair"].to_numpy(), expected)
    assert (walk["compute_ns"] > 0).all()
    # the switches happen exactly at stand + k T
    switch_times = walk["time_s"][walk["stance_pair"].diff().fillna(1) != 0].to_numpy()
    np.testing.assert_allclose(switch_times, stand + T * np.arange(sc.n_steps), atol=1e-9)


def test_enforcer_called_only_while_walking_and_reset_once(short_run):
    result, rec = short_run
    walk_rows = int((result.log["stance_pair"] >= 0).sum())
    assert rec.calls == walk_rows == len(result.observations)
    assert len(rec.resets) == 1
    assert rec.resets[0].time_s == pytest.approx(result.scenario.gait.stand_time_s)


def test_observations_are_complete_and_consistent(short_run):
    result, _ = short_run
    sc = result.scenario
    obs_list = result.observations
    log = result.log[result.log["stance_pair"] >= 0]
    for k in (0, 1, len(obs_list) // 2, len(obs_list) - 1):
        obs = obs_list[k]
        row = log.iloc[k]
        assert obs.time_s == pytest.approx(row["time_s"])
        np.testing.assert_allclose(obs.x_p, row[["p_x", "p_y", "p_z", "v_x", "v_y", "v_z"]].to_numpy(float))
        np.testing.assert_allclose(obs.x_r, row[["xr_px", "xr_py", "xr_pz", "xr_vx", "xr_vy", "xr_vz"]].to_numpy(float))
        assert obs.x_r[3] == sc.speed_mps
        np.testing.assert_array_equal(obs.x_r_rate, [sc.speed_mps, 0, 0, 0, 0, 0])
        assert obs.stance_pair == ((0, 3), (1, 2))[int(row["stance_pair"])]
        assert obs.stance_feet.shape == (2, 3)
        assert np.all(np.abs(obs.stance_feet[:, 2]) < 0.01)  # on the ground
        np.testing.assert_array_equal(obs.K, sc.K)
        assert (obs.mass, obs.mu_s, obs.u_min, obs.dt) == (sc.husky.mass, sc.ground.mu_s, sc.u_min_N, sc.control_dt_s)
        n = len(obs.schedule_times_s)
        assert n >= 3 and obs.schedule_feet.shape == (n, 2, 3) and len(obs.schedule_pairs) == n
        assert np.all(np.diff(obs.schedule_times_s) > 0) and obs.schedule_times_s[0] > obs.time_s
        assert obs.schedule_pairs[0] == obs.stance_pair and obs.schedule_pairs[1] != obs.stance_pair
        np.testing.assert_array_equal(obs.schedule_feet[0], obs.stance_feet)
    # earlier observations are not overwritten by later steps
    assert obs_list[0].time_s < obs_list[-1].time_s
    assert not np.shares_memory(obs_list[0].x_p, obs_list[1].x_p)


def test_planned_touchdown_points_are_where_the_feet_land(short_run):
    result, _ = short_run
    obs_list = result.observations
    sc = result.scenario
    per_phase = round(sc.gait.step_time_s / sc.control_dt_s)
    for phase in range(sc.n_steps - 1):
        late = obs_list[phase * per_phase + per_phase - 2]  # just before touchdown
        landed = obs_list[(phase + 1) * per_phase]  # first step of the next phase
        np.testing.assert_allclose(late.schedule_feet[1], landed.stance_feet, atol=5e-3)
        # already at the first step of a phase the plan is close, once the speed has settled
        if phase >= 2:
            first = obs_list[phase * per_phase]
            np.testing.assert_allclose(first.schedule_feet[1], landed.stance_feet, atol=0.02)


def test_model_constraint_columns_match_governors_tip(short_run):
    result, _ = short_run
    sc = result.scenario
    log = result.log
    walk = log[log["stance_pair"] >= 0]
    for k in (0, 7, len(walk) // 3, len(walk) - 1):
        row = walk.iloc[k]
        obs = result.observations[k]
        a = row[["a_x", "a_y", "a_z"]].to_numpy(float)
        J_a, d_a = tip.acceleration_rows(obs.x_p[0:3], obs.stance_feet, sc.husky.mass, sc.ground.mu_s, sc.u_min_N)
        np.testing.assert_allclose(row[[f"h_w_{i}" for i in range(10)]].to_numpy(float), J_a @ a + d_a,
                                   rtol=1e-9, atol=1e-9)
        h_r = tip.constraint_values(obs.x_p, obs.x_r, obs.stance_feet, sc.K, sc.husky.mass, sc.ground.mu_s, sc.u_min_N)
        np.testing.assert_allclose(row[[f"h_r_{i}" for i in range(10)]].to_numpy(float), h_r, rtol=1e-9, atol=1e-9)
    # none applies the target: h_w == h_r, and its a is K (x_r - x_p)
    np.testing.assert_allclose(walk["h_w_min"], walk["h_r_min"], atol=1e-9)
    np.testing.assert_allclose(walk[["xw_px", "xw_vx"]].to_numpy(), walk[["xr_px", "xr_vx"]].to_numpy())
    assert log.loc[log["stance_pair"] < 0, "h_w_min"].isna().all()


def test_actual_grf_columns_and_friction_metrics(short_run):
    result, _ = short_run
    log = result.log
    walk = log[log["stance_pair"] >= 0]
    mu = result.scenario.ground.mu_s
    pair0 = walk[walk["stance_pair"] == 0]
    u = pair0[["grf_FR_x", "grf_FR_y", "grf_FR_z"]].to_numpy()
    tang = np.maximum(np.abs(u[:, 0]), np.abs(u[:, 1]))
    loaded = u[:, 2] > 0
    np.testing.assert_allclose(pair0["friction_ratio_1"].to_numpy()[loaded], tang[loaded] / u[loaded, 2])
    np.testing.assert_allclose(pair0["violation_1_N"], np.maximum(0, np.maximum(tang - mu * u[:, 2], 1.0 - u[:, 2])))
    # swing feet carry no load in mid-swing
    mid = pair0[((pair0["time_s"] - 0.25) % 0.25 > 0.05) & ((pair0["time_s"] - 0.25) % 0.25 < 0.2)]
    assert (mid[["grf_FL_z", "grf_HR_z"]].to_numpy() == 0).all()
    # the feet carry the weight on average
    total = walk[[f"grf_{leg}_z" for leg in ("FR", "FL", "HR", "HL")]].sum(axis=1).mean()
    assert total == pytest.approx(result.scenario.husky.weight_N, rel=0.05)


def test_a_run_that_goes_unstable_stops_and_is_marked_fell():
    result = bench.run("short", Kicker())
    s = result.summary
    assert s["fell"] is True and s["fell_reason"] and np.isfinite(s["fell_time_s"])
    assert len(result.log) < round(result.scenario.duration_s / result.scenario.control_dt_s)
    check_log(result.log)
    walk = result.log[result.log["stance_pair"] >= 0]
    assert (walk["solver_status"] == "kick").all() and (walk["solver_iterations"] == 3).all()
    assert walk["xw_px"].isna().all()  # this enforcer reports no applied reference
    assert s["solver_internal_median_us"] == pytest.approx(1.5)


def test_overrides_and_names():
    result = bench.run("short", "none", **{"ground.mu_s": 0.5, "run.n_steps": 2})
    assert result.scenario.ground.mu_s == 0.5 and result.scenario.n_steps == 2
    assert result.enforcer_name == "none"
    with pytest.raises(ScenarioError):
        bench.run("short", "none", **{"ground.mu": 0.5})
    with pytest.raises(InputError):
        bench.run("short", "no-such-enforcer")
    with pytest.raises(InputError):
        bench.run("short", object())


def test_run_takes_the_command_lines_solver_labels():
    """``bench.run("short", "qp:gi_numba")`` is the CLI's ``--enforcer qp:gi_numba``: ``qp`` with that solver."""
    by_label = bench.run("short", "qp:gi_numba", **{"run.n_steps": 1})
    by_option = bench.run("short", "qp", enforcer_options={"solver": "gi_numba"}, **{"run.n_steps": 1})
    assert by_label.enforcer_name == "qp:gi_numba" and by_option.enforcer_name == "qp"
    timing = ["compute_ns", "solver_time_us"]
    assert by_label.log.drop(columns=timing).equals(by_option.log.drop(columns=timing))
    with pytest.raises(InputError, match="solver"):
        bench.run("short", "qp:no_such_solver")
    with pytest.raises(InputError, match="qp.solver"):
        bench.run("short", "qp:gi_numba", enforcer_options={"solver": "osqp"})


def test_control_period_multiple_of_the_physics_step():
    result = bench.run("short", "none", **{"run.control_period_steps": 5, "run.n_steps": 2})
    sc = result.scenario
    assert sc.control_dt_s == pytest.approx(5e-4)
    assert len(result.log) == round(sc.duration_s / 5e-4)
    assert result.summary["fell"] is False
    with pytest.raises(ScenarioError, match="control period"):
        bench.run("short", "none", **{"run.control_period_steps": 7})


def test_metrics_on_a_synthetic_log(short_run):
    result, _ = short_run
    log = result.log.copy()
    walk = log["stance_pair"] >= 0
    log.loc[walk, "h_w_min"] = 5.0
    idx = np.flatnonzero(walk)[:3]
    log.loc[log.index[idx], "h_w_min"] = [-2.0, -1e-5, -0.5]
    log.loc[walk, "violation_1_N"] = 0.0
    log.loc[walk, "violation_2_N"] = 0.0
    log.loc[log.index[idx[:2]], "violation_2_N"] = [0.3, 0.7]
    log.loc[walk, "compute_ns"] = 1000
    log.loc[log.index[idx[0]], "compute_ns"] = 9000
    log.loc[walk, "fallback"] = False
    log.loc[log.index[idx[1]], "fallback"] = True
    s = metrics.summarize(log, result.scenario, False, wall_time_s=2.0, physics_steps=20000)
    assert s["model_violation_steps"] == 2 and s["model_violation_max_N"] == pytest.approx(2.0)
    assert s["actual_violation_steps"] == 2 and s["actual_violation_max_N"] == pytest.approx(0.7)
    assert s["compute_median_us"] == pytest.approx(1.0) and s["compute_max_us"] == pytest.approx(9.0)
    assert s["fallbacks"] == 1
    assert s["loop_steps_per_s"] == pytest.approx(10000.0)
    assert s["realtime_factor"] == pytest.approx(20000 * result.scenario.physics_dt_s / 2.0)
    w = log[walk]
    assert s["distance_m"] == pytest.approx(w["p_x"].iloc[-1] - w["p_x"].iloc[0])
    assert s["speed_rmse_mps"] == pytest.approx(np.sqrt(np.mean((w["v_x"] - w["xr_vx"]) ** 2)))
    assert np.isnan(s["fell_time_s"]) and s["fell_reason"] == ""
