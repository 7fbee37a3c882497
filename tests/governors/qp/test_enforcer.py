"""Tests of the force-distribution QP enforcer (governors/qp/).

Checks are against things derived independently of the module: the TIP split of
:mod:`governors.tip`, the unconstrained PD, and infeasibility that follows from geometry. Each backend's
own tests (its solution, status and warm start) are in tests/governors/qp/backends/, the problem's pieces
in tests/governors/qp/test_problem.py.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from governors import tip
from governors.base import Observation
from governors.qp import QpEnforcer, available_solvers, distribution_rows
from plant.exceptions import InputError, UnknownNameError
from plant.params import GRAVITY_MPS2
from tests.support.qp_observations import FEET_FR_HL, MASS_KG, MU_S, U_MIN_N, K, make_obs, random_observations, solve

DIRECT = ["osqp", "daqp_direct", "quadprog_direct", "gi_numba"]
FAST_BACKENDS = DIRECT + ["daqp", "quadprog", "clarabel", "qpsolvers:osqp"]


def model_h(obs: Observation, a: np.ndarray) -> np.ndarray:
    """TIP model constraint values (10,) [N] of the applied acceleration (what the log calls h_w)."""
    J_a, d_a = tip.acceleration_rows(obs.x_p[0:3], obs.stance_feet, obs.mass, obs.mu_s, obs.u_min)
    return J_a @ a + d_a


# ------------------------------------------------------------------ names and options


def test_available_solvers_lists_direct_backends_and_qpsolvers():
    names = available_solvers()
    for name in DIRECT + ["daqp", "quadprog", "qpsolvers:osqp"]:
        assert name in names
    assert "osqp" in names and names.count("osqp") == 1


def test_unknown_solver_lists_what_exists():
    with pytest.raises(UnknownNameError) as err:
        QpEnforcer(solver="gurobi_but_not_installed")
    assert "osqp" in str(err.value) and "daqp_direct" in str(err.value)
    assert err.value.available == available_solvers()


@pytest.mark.parametrize(
    "options",
    [{"regularization": 0.0}, {"u_max": -1.0}, {"distribution_weight": float("nan")}, {"max_iter": 0},
     {"eps_abs": -1e-3}, {"soft_distribution": "yes"}, {"polish": 1}],
)
def test_bad_options_raise_input_error_naming_the_field(options):
    with pytest.raises(InputError) as err:
        QpEnforcer(**options)
    assert list(options)[0] in str(err.value)


def test_options_are_keyword_only():
    with pytest.raises(TypeError):
        QpEnforcer("osqp")  # type: ignore[misc]
    assert QpEnforcer().name == "qp"


# ------------------------------------------------------------------ solutions


@pytest.mark.parametrize("solver", FAST_BACKENDS)
def test_unconstrained_step_is_the_pd_and_the_tip_split(solver):
    obs = make_obs([0.0, 0.01, 0.5, 0.15, 0.02, 0.0])
    a_pd = K @ (obs.x_r - obs.x_p)
    assert model_h(obs, a_pd).min() > 1.0  # really unconstrained
    cmd = solve(solver, obs)
    assert cmd.status == "solved" and not cmd.fallback
    # regularisation 1e-6 shrinks the net force by ~1e-6 relative: ~4e-5 m/s^2 on 42 N
    np.testing.assert_allclose(cmd.a, a_pd, atol=2e-4)
    np.testing.assert_allclose(cmd.grf, tip.grf_from_acceleration(obs.x_p[0:3], obs.stance_feet, cmd.a, MASS_KG),
                               atol=1e-5)


@pytest.mark.parametrize("solver", DIRECT)
def test_constraints_hold_to_solver_tolerance_and_a_is_force_balance(solver):
    obs_list = random_observations(150, seed=3)
    n_active = 0
    enforcer = QpEnforcer(solver=solver)
    enforcer.reset(obs_list[0])
    for obs in obs_list:
        cmd = enforcer.command(obs)
        assert not cmd.fallback, cmd.status
        u = cmd.grf.reshape(6)
        C, c = tip.friction_rows(MU_S, U_MIN_N)
        assert (C @ u + c).min() >= -1e-6
        assert u[2] <= 200.0 + 1e-6 and u[5] <= 200.0 + 1e-6
        D = np.zeros((3, 6))
        distribution_rows(obs.x_p, obs.stance_feet, D)
        assert np.abs(D @ u).max() <= 1e-6
        np.testing.assert_allclose(cmd.a, (u[0:3] + u[3:6]) / MASS_KG + GRAVITY_MPS2, atol=1e-12)
        assert model_h(obs, cmd.a).min() >= -1e-5  # h_w of the applied command
        n_active += model_h(obs, K @ (obs.x_r - obs.x_p)).min() < 0.0
    assert n_active > 40  # the set really exercises the constraints


@pytest.mark.parametrize("solver", ["osqp", "daqp_direct", "quadprog_direct", "daqp"])
def test_soft_distribution_matches_backends_and_tends_to_hard(solver):
    obs = make_obs([0.0, 0.15, 0.5, -0.3, 0.2, 0.3])
    hard = solve("quadprog_direct", obs)
    previous = np.inf
    for w in (1e1, 1e3, 1e5):
        soft = solve(solver, obs, soft_distribution=True, distribution_weight=w)
        ref = solve("quadprog_direct", obs, soft_distribution=True, distribution_weight=w)
        np.testing.assert_allclose(soft.grf, ref.grf, atol=1e-4)
        D = np.zeros((3, 6))
        distribution_rows(obs.x_p, obs.stance_feet, D)
        gap = np.abs(soft.grf - hard.grf).max()
        assert gap < previous
        previous = gap
    assert previous < 1e-2


# ------------------------------------------------------------------ failure and fallback


def near_foot_2_obs(u_min: float = 5.0) -> Observation:
    """CoM 2% of the support length from foot 2: the lever rule puts 49 u_1z on foot 2.

    With u_1z >= u_min = 5 N that is u_2z >= 245 N > u_max = 200 N: infeasible, though u_min < u_max
    (with u_min = 3 N, 147 N: feasible, but ill-conditioned).
    """
    p = FEET_FR_HL[1] + 0.02 * (FEET_FR_HL[0] - FEET_FR_HL[1])
    return make_obs([p[0], p[1], 0.5, 0.0, 0.0, 0.0], u_min=u_min)


@pytest.mark.parametrize("solver", FAST_BACKENDS)
def test_infeasible_problem_is_detected_flagged_and_falls_back(solver):
    good = make_obs([0.0, 0.01, 0.5, 0.15, 0.02, 0.0], u_min=5.0)
    bad = near_foot_2_obs()
    if solver not in ("daqp", "osqp", "qpsolvers:osqp"):
        # u_min = 3 N is feasible but ill-conditioned (multiplier ~5e3): OSQP (ADMM) stops at its
        # iteration limit (flagged fallback), and qpsolvers 4.13's daqp wrapper gives the equality rows
        # a lower bound of -1e30, after which DAQP reports it infeasible (daqp_direct solves it)
        assert solve(solver, near_foot_2_obs(u_min=3.0)).fallback is False
    enforcer = QpEnforcer(solver=solver)
    enforcer.reset(bad)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        first = enforcer.command(bad)
        assert first.fallback and "fallback" in first.status
        np.testing.assert_allclose(first.a, K @ (bad.x_r - bad.x_p))  # no good command yet: the PD
        ok = enforcer.command(good)
        assert not ok.fallback
        again = enforcer.command(bad)
    assert again.fallback and "last good" in again.status
    np.testing.assert_allclose(again.a, ok.a)


@pytest.mark.parametrize("solver", DIRECT)
def test_com_beyond_a_foot_is_infeasible(solver):
    # CoM projects beyond foot 1 along the support line: the lever rule needs u_2z < 0 < u_min
    obs = make_obs([0.3, -0.15, 0.5, 0.0, 0.0, 0.0])
    cmd = solve(solver, obs)
    assert cmd.fallback
    assert "infeasible" in cmd.status


def test_singular_support_falls_back_without_raising():
    feet = np.array([[0.1, 0.0, 0.0], [0.1, 0.0, 0.0]])
    obs = make_obs([0.0, 0.0, 0.5, 0.0, 0.0, 0.0], feet=feet)
    cmd = solve("osqp", obs)
    assert cmd.fallback and cmd.status.startswith("singular_support")


@pytest.mark.parametrize("solver", DIRECT)
def test_u_min_above_u_max_falls_back_with_reason(solver):
    obs = make_obs([0.0, 0.01, 0.5, 0.15, 0.02, 0.0], u_min=60.0)
    cmd = solve(solver, obs, u_max=50.0)
    assert cmd.fallback and "u_min" in cmd.status and "infeasible" in cmd.status


def test_reset_forgets_last_good_command():
    enforcer = QpEnforcer()
    good = make_obs([0.0, 0.01, 0.5, 0.15, 0.02, 0.0], u_min=5.0)
    bad = near_foot_2_obs()
    enforcer.reset(good)
    assert not enforcer.command(good).fallback
    enforcer.reset(bad)
    cmd = enforcer.command(bad)
    assert "unconstrained PD" in cmd.status


def test_friction_change_between_calls_resets_the_rows():
    obs = make_obs([0.0, 0.15, 0.5, -0.3, 0.2, 0.3])
    enforcer = QpEnforcer()
    enforcer.reset(obs)
    enforcer.command(obs)
    slippery = make_obs([0.0, 0.15, 0.5, -0.3, 0.2, 0.3], mu_s=0.1)
    cmd = enforcer.command(slippery)
    assert model_h(slippery, cmd.a).min() >= -1e-5
    np.testing.assert_allclose(cmd.grf, solve("quadprog_direct", slippery).grf, atol=1e-4)


# ------------------------------------------------------------------ timing and closed loop


def test_direct_calls_are_cheap_median():
    """Robust: the median call of the direct backends stays far below a millisecond (noisy machine)."""
    import time

    obs_list = random_observations(300, seed=5)
    for solver in DIRECT:
        enforcer = QpEnforcer(solver=solver)
        enforcer.reset(obs_list[0])
        times = []
        for obs in obs_list:
            t0 = time.perf_counter_ns()
            enforcer.command(obs)
            times.append(time.perf_counter_ns() - t0)
        assert np.median(times) < 500_000, solver


def test_closed_loop_smoke_keeps_the_model_constraint():
    """Short trot on mu_s = 0.1: the target violates the model rows by > 3 N, the applied command does not."""
    loop_run = pytest.importorskip("bench.loop.run")
    result = loop_run.run("short", "qp", **{"ground.mu_s": 0.1})
    log = result.log
    walking = log["stance_pair"] >= 0
    assert not result.summary["fell"]
    assert log["h_r_min"][walking].min() < -1.0  # the constraints really bind
    assert log["h_w_min"][walking].min() >= -1e-4  # solver tolerance
    assert int(log["fallback"].sum()) == 0


@pytest.mark.parametrize("solver", FAST_BACKENDS)
def test_non_finite_input_falls_back_and_leaves_the_solver_usable(solver):
    good = make_obs([0.0, 0.15, 0.5, -0.3, 0.2, 0.3])
    enforcer = QpEnforcer(solver=solver)
    enforcer.reset(good)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        before = enforcer.command(good)
        bad = enforcer.command(make_obs([np.nan, 0.0, 0.5, 0.0, 0.0, 0.0]))
        after = enforcer.command(good)
    assert bad.fallback and bad.status.startswith("non_finite_input")
    assert not after.fallback
    np.testing.assert_allclose(after.a, before.a, atol=1e-6)


def test_reset_checks_observation_shapes():
    obs = make_obs([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    bad = Observation(**{**{f: getattr(obs, f) for f in obs.__slots__}, "stance_feet": np.zeros((3, 3))})
    with pytest.raises(InputError) as err:
        QpEnforcer(solver="gi_numba").reset(bad)
    assert "stance_feet" in str(err.value)
