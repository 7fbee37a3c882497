"""Tests of the CasADi MPC enforcer (governors/mpc/).

The references are computed independently (tests/support/mpc_observations.py): the unconstrained optimum
by batch least squares in NumPy, the infinite-horizon gain from the Riccati fixed point, the TIP rows by
:mod:`governors.tip`. The model's pieces are tested in tests/governors/mpc/test_problem.py and
test_stages.py, each backend's own solution, status and warm start in tests/governors/mpc/backends/.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from governors import tip
from governors.base import Observation
from governors.mpc import (
    MAX_HORIZON,
    MpcEnforcer,
    available_solvers,
    check_horizon,
    stage_geometry_reference,
)
from plant.exceptions import InputError, UnknownNameError
from tests.support.mpc_observations import (
    FEET_A,
    FEET_B,
    MASS_KG,
    MU_S,
    QP_SOLVERS,
    U_MIN_N,
    K,
    batch_lq,
    make_obs,
    stage_h,
)

# ------------------------------------------------------------------ names, options


def test_available_solvers_include_qp_plugins_and_ipopt():
    names = available_solvers()
    assert "osqp" in names
    assert set(names) <= {"osqp", "qpoases", "daqp", "proxqp", "highs", "ipopt", "gi_numba"}


def test_unknown_solver_lists_available():
    with pytest.raises(UnknownNameError) as err:
        MpcEnforcer(solver="not_a_solver")
    assert "osqp" in str(err.value)


@pytest.mark.parametrize(
    "options",
    [{"horizon": 0}, {"horizon": 2.5}, {"horizon": MAX_HORIZON + 1}, {"horizon": 100000}, {"stage_dt_s": -0.01},
     {"resolve_every": 0}, {"input_weight": 0.0},
     {"state_weight": [1, 2, 3]}, {"state_weight": [-1, 0, 0, 0, 0, 0]}, {"solver_options": "fast"},
     {"call_mode": "dict"}],
)
def test_bad_options_raise_input_error_naming_the_field(options):
    with pytest.raises(InputError) as err:
        MpcEnforcer(**options)
    assert list(options)[0] in str(err.value)


def test_the_largest_horizon_is_accepted_and_one_more_is_refused_before_anything_is_allocated():
    """MAX_HORIZON is derived from the measured build cost (its docstring); N = 100000 took 10 min and 3 GB."""
    assert MpcEnforcer(horizon=MAX_HORIZON, solver="gi_numba").horizon == MAX_HORIZON  # construction only: no build
    with pytest.raises(InputError, match=rf"^MpcEnforcer.horizon = 100000 .*an integer from 1 to {MAX_HORIZON}"):
        MpcEnforcer(horizon=100000)
    assert check_horizon(7, field="--horizons") == 7
    with pytest.raises(InputError, match="^--horizons = 201"):
        check_horizon(201, field="--horizons")


def test_options_are_keyword_only():
    with pytest.raises(TypeError):
        MpcEnforcer(10)  # type: ignore[misc]
    assert MpcEnforcer().name == "mpc"


# ------------------------------------------------------------------ model pieces


def test_stage_geometry_follows_the_schedule_and_constant_velocity():
    mpc = MpcEnforcer()
    obs = make_obs([0.01, 0.02, 0.5, 0.2, -0.1, 0.05], time_s=0.2145, switch_s=0.25)
    p_com, feet = mpc.stage_geometry(obs)
    for k in range(10):
        t_k = 0.2145 + 0.01 * k
        np.testing.assert_allclose(p_com[k], obs.x_p[0:3] + 0.01 * k * obs.x_p[3:6])
        np.testing.assert_array_equal(feet[k], FEET_A if t_k < 0.25 else FEET_B)
    assert (feet[3] == FEET_A).all() and (feet[4] == FEET_B).all()  # 0.2445 | 0.2545


# ------------------------------------------------------------------ solutions


def test_unconstrained_first_input_is_the_lq_solution(built):
    obs = make_obs([0.0, 0.004, 0.5, 0.19, 0.01, 0.005])
    for name, mpc in built.items():
        mpc.reset(obs)
        cmd = mpc.command(obs)
        plan = batch_lq(mpc, obs)
        assert stage_h(mpc, obs, plan).min() > 0.5, "constraints must be inactive in this case"
        assert not cmd.fallback and cmd.status == "ok", (name, cmd.status)
        np.testing.assert_allclose(cmd.a, plan[0], atol=2e-5, err_msg=name)


def test_unconstrained_mpc_is_the_infinite_horizon_lqr(built):
    """With the Riccati terminal cost and a reference the model can follow, a_0 = -K_inf (x_p - x_r)."""
    mpc = built["osqp"]
    obs = make_obs([0.01, 0.004, 0.5, 0.19, 0.01, 0.005], x_r_rate=[0.2, 0, 0, 0, 0, 0])
    A, B, P, R = mpc.A_d, mpc.B_d, mpc.P, mpc.R
    K_inf = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    mpc.reset(obs)
    np.testing.assert_allclose(mpc.command(obs).a, -K_inf @ (obs.x_p - obs.x_r), atol=2e-5)
    # and the LQR is close to the authors' PD on the axes an LQ cost can reproduce (x damping 5/s)
    assert abs(K_inf[0, 3] - 5.0) < 0.3 and abs(K_inf[1, 1] - 15.0) < 1.5


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_active_constraints_hold_at_the_first_stage(built, solver):
    mpc = built[solver]
    rng = np.random.default_rng(2)
    n_active = 0
    for i in range(25):
        x_p = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) + rng.normal(0, [0.02, 0.06, 0.02, 0.3, 0.4, 0.3])
        obs = make_obs(x_p, time_s=0.2 + 0.002 * i)
        mpc.reset(obs)
        cmd = mpc.command(obs)
        assert not cmd.fallback, cmd.status
        J_a, d_a = tip.acceleration_rows(x_p[0:3], FEET_A, MASS_KG, MU_S, U_MIN_N)
        assert (J_a @ cmd.a + d_a).min() >= -1e-5, solver  # h_w of the applied command, exact stage-0 rows
        plan = mpc._plan
        assert stage_h(mpc, obs, plan).min() >= -1e-5
        n_active += stage_h(mpc, obs, batch_lq(mpc, obs)).min() < -1e-3
    assert n_active >= 8  # the unconstrained optimum violates the rows in many of these cases


def test_solvers_agree_when_constrained(built):
    obs = make_obs([0.0, 0.12, 0.5, -0.2, 0.3, 0.3], time_s=0.22)
    answers = {}
    for name, mpc in built.items():
        mpc.reset(obs)
        answers[name] = mpc.command(obs).a
    for name, a in answers.items():
        np.testing.assert_allclose(a, answers["osqp"], atol=1e-4, err_msg=name)


# ------------------------------------------------------------------ hold, warm start, fallback


def test_resolve_every_holds_the_plan_by_stage():
    mpc = MpcEnforcer(resolve_every=15)
    t0 = 0.1
    obs = make_obs([0.0, 0.05, 0.5, 0.1, 0.1, 0.0], time_s=t0)
    mpc.reset(obs)
    first = mpc.command(obs)
    plan = mpc._plan.copy()
    for i in range(1, 15):
        t = t0 + 1e-3 * i
        cmd = mpc.command(make_obs([0.0, 0.05, 0.5, 0.1, 0.1, 0.0], time_s=t))
        assert cmd.status == "held"
        np.testing.assert_array_equal(cmd.a, plan[i // 10])  # stage the elapsed i ms fall in (0.01 s stages)
    assert mpc.command(make_obs([0.0, 0.05, 0.5, 0.1, 0.1, 0.0], time_s=t0 + 0.015)).status == "ok"
    assert first.status == "ok"


def test_solver_failure_falls_back_and_is_flagged():
    obs = make_obs([0.0, 0.05, 0.5, 0.1, 0.1, 0.0])
    # iteration limit of one: OSQP cannot converge
    mpc = MpcEnforcer(solver="osqp", solver_options={"osqp": {"max_iter": 1}})
    mpc.reset(obs)
    cmd = mpc.command(obs)
    assert cmd.fallback and "fallback: unconstrained PD" in cmd.status
    np.testing.assert_allclose(cmd.a, K @ (obs.x_r - obs.x_p))


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_infeasible_stage_falls_back_to_the_previous_plan_then_last_good(built, solver):
    mpc = built[solver]
    good = make_obs([0.0, 0.01, 0.5, 0.2, 0.0, 0.0], time_s=0.1)
    # CoM beyond foot 1 along the support line: the lever rule needs u_2z < 0 < u_min
    bad_x = [0.3, -0.15, 0.5, 0.0, 0.0, 0.0]
    mpc.reset(good)
    ok = mpc.command(good)
    assert not ok.fallback
    held = mpc.command(make_obs(bad_x, time_s=0.125))
    assert held.fallback and "previous plan" in held.status
    np.testing.assert_array_equal(held.a, mpc._plan[2])
    late = mpc.command(make_obs(bad_x, time_s=0.5))
    assert late.fallback and "last good" in late.status
    np.testing.assert_array_equal(late.a, ok.a)
    mpc.reset(good)
    first = mpc.command(make_obs(bad_x, time_s=0.1))
    assert first.fallback and "unconstrained PD" in first.status


def test_singular_support_falls_back_without_raising():
    feet = np.array([[0.1, 0.0, 0.0], [0.1, 0.0, 0.0]])
    mpc = MpcEnforcer()
    obs = make_obs([0.0, 0.0, 0.5, 0.0, 0.0, 0.0], feet=feet)
    mpc.reset(obs)
    cmd = mpc.command(obs)
    assert cmd.fallback and cmd.status.startswith("singular_support")


def test_median_call_is_below_a_few_milliseconds(built):
    """Robust timing check only (noisy shared machine): the median call of the OSQP MPC."""
    mpc = built["osqp"]
    rng = np.random.default_rng(4)
    obs_list = [make_obs(np.array([0, 0, 0.5, 0.2, 0, 0]) + rng.normal(0, [0.01, 0.03, 0.01, 0.1, 0.1, 0.1]),
                         time_s=0.1 + 1e-3 * i) for i in range(200)]
    mpc.reset(obs_list[0])
    times = []
    for obs in obs_list:
        t0 = time.perf_counter_ns()
        mpc.command(obs)
        times.append(time.perf_counter_ns() - t0)
    assert np.median(times) < 3e6


def test_closed_loop_smoke_keeps_the_model_constraint():
    """Short trot on mu_s = 0.1: the target violates the model rows by > 3 N, the applied command does not."""
    loop_run = pytest.importorskip("bench.loop.run")
    result = loop_run.run("short", "mpc", **{"ground.mu_s": 0.1})
    log = result.log
    walking = log["stance_pair"] >= 0
    assert not result.summary["fell"]
    assert log["h_r_min"][walking].min() < -1.0
    assert log["h_w_min"][walking].min() >= -1e-4
    assert int(log["fallback"].sum()) == 0


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_non_finite_input_falls_back_and_leaves_the_solver_usable(built, solver, capfd):
    mpc = built[solver]
    good = make_obs([0.0, 0.12, 0.5, -0.2, 0.3, 0.3], time_s=0.22)
    mpc.reset(good)
    before = mpc.command(good)
    mpc.reset(good)
    bad = mpc.command(make_obs([np.nan, 0.0, 0.5, 0.0, 0.0, 0.0], time_s=0.22))
    after = mpc.command(good)
    assert bad.fallback and bad.status.startswith("non_finite_input")
    assert not after.fallback
    np.testing.assert_allclose(after.a, before.a, atol=1e-5)
    assert "Ill-posed" not in capfd.readouterr().out


def test_reset_rejects_a_schedule_that_does_not_match_its_feet():
    obs = make_obs([0.0, 0.0, 0.5, 0.2, 0.0, 0.0])
    bad = Observation(**{**{f: getattr(obs, f) for f in obs.__slots__}, "schedule_feet": obs.schedule_feet[:1]})
    with pytest.raises(InputError) as err:
        MpcEnforcer().reset(bad)
    assert "schedule_feet" in str(err.value)


def test_empty_schedule_uses_the_current_stance_feet():
    obs = make_obs([0.0, 0.0, 0.5, 0.2, 0.0, 0.0])
    empty = Observation(**{**{f: getattr(obs, f) for f in obs.__slots__},
                           "schedule_times_s": np.zeros(0), "schedule_feet": np.zeros((0, 2, 3))})
    mpc = MpcEnforcer()
    mpc.reset(empty)
    _, feet = mpc.stage_geometry(empty)
    assert (feet == FEET_A).all()
    _, feet_ref = stage_geometry_reference(empty.x_p, empty.time_s, 0.01, 10, empty.schedule_times_s,
                                           empty.schedule_feet, empty.stance_feet)
    np.testing.assert_array_equal(feet, feet_ref)
    assert not mpc.command(empty).fallback
