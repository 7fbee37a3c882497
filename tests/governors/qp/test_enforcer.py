"""Tests of the force-distribution QP enforcer (governors/qp/).

Checks are against things derived independently of the module: the TIP split of
:mod:`governors.tip`, the unconstrained PD, an SLSQP solution of the same problem
written on the body acceleration, and infeasibility that follows from geometry.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.optimize import minimize

from governors import tip
from governors.base import Command, Observation
from governors.qp import QpEnforcer, available_solvers, distribution_rows, face_rows
from plant.exceptions import InputError, UnknownNameError
from plant.params import GRAVITY_MPS2

MASS_KG = 4.3
MU_S = 0.2
U_MIN_N = 2.0
K = np.hstack((np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])))
FEET_FR_HL = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
DIRECT = ["osqp", "daqp_direct", "quadprog_direct", "gi_numba"]
FAST_BACKENDS = DIRECT + ["daqp", "quadprog", "clarabel", "qpsolvers:osqp"]


def make_obs(x_p, x_r=None, feet=FEET_FR_HL, mu_s=MU_S, u_min=U_MIN_N, time_s=0.0) -> Observation:
    """A trotting observation: CoM at ~0.5 m over the (FR, HL) diagonal, the authors' gains."""
    x_r = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) if x_r is None else np.asarray(x_r, float)
    feet = np.asarray(feet, float)
    return Observation(
        time_s=time_s, x_p=np.asarray(x_p, float), x_r=x_r, x_r_rate=np.array([0.2, 0, 0, 0, 0, 0.0]),
        stance_pair=(0, 3), stance_feet=feet, K=K, mass=MASS_KG, mu_s=mu_s, u_min=u_min, dt=1e-3,
        schedule_times_s=np.array([0.25, 0.5]), schedule_pairs=((0, 3), (1, 2)),
        schedule_feet=np.stack([feet, feet * [1, -1, 1]]),
    )


def random_observations(n: int, seed: int, spread: float = 1.0) -> list[Observation]:
    """Plant states scattered around a 0.2 m/s trot; ``spread`` scales the errors (1: often constrained)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x_p = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) + spread * rng.normal(0, [0.02, 0.06, 0.02, 0.2, 0.3, 0.3])
        x_p[0:2] += rng.uniform(-0.05, 0.05, 2)
        out.append(make_obs(x_p))
    return out


def model_h(obs: Observation, a: np.ndarray) -> np.ndarray:
    """TIP model constraint values (10,) [N] of the applied acceleration (what the log calls h_w)."""
    J_a, d_a = tip.acceleration_rows(obs.x_p[0:3], obs.stance_feet, obs.mass, obs.mu_s, obs.u_min)
    return J_a @ a + d_a


def solve(solver: str, obs: Observation, **options) -> Command:
    enforcer = QpEnforcer(solver=solver, **options)
    enforcer.reset(obs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return enforcer.command(obs)


def reference_solution(obs: Observation, u_max: float = 200.0) -> np.ndarray:
    """Independent solution on the body acceleration: min |m(a - g) - F_des|^2 s.t. tip rows >= 0, u_z <= u_max."""
    F_des = obs.mass * (obs.K @ (obs.x_r - obs.x_p) - GRAVITY_MPS2)
    J_a, d_a = tip.acceleration_rows(obs.x_p[0:3], obs.stance_feet, obs.mass, obs.mu_s, obs.u_min)
    M = tip.force_split(obs.x_p[0:3], obs.stance_feet)
    uz = M[[2, 5]] * obs.mass
    cons = [
        {"type": "ineq", "fun": lambda a: J_a @ a + d_a, "jac": lambda a: J_a},
        {"type": "ineq", "fun": lambda a: u_max - uz @ (a - GRAVITY_MPS2), "jac": lambda a: -uz},
    ]
    a_des = F_des / obs.mass + GRAVITY_MPS2  # same minimiser, objective in (m/s^2)^2
    obj = lambda a: 0.5 * np.sum((a - a_des) ** 2)  # noqa: E731
    jac = lambda a: a - a_des  # noqa: E731
    res = minimize(obj, np.zeros(3), jac=jac, constraints=cons, method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
    assert res.success, res.message
    return res.x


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


# ------------------------------------------------------------------ problem pieces


def test_face_rows_match_tip_friction_rows():
    C, c = tip.friction_rows(0.3, 1.5)
    G = face_rows(0.3)
    np.testing.assert_array_equal(G, C[[0, 1, 2, 3, 5, 6, 7, 8]])


def test_distribution_rows_are_tip_rows_scaled():
    p = np.array([0.03, -0.02, 0.5])
    feet = np.array([[0.21, -0.12, 0.0], [-0.18, 0.09, 0.01]])
    D = np.zeros((3, 6))
    assert distribution_rows(p, feet, D)
    A = tip.distribution_matrix(p, feet)
    L = np.hypot(*(feet[0, :2] - feet[1, :2]))
    np.testing.assert_allclose(D, A[3:6] / np.array([[1.0], [L], [L]]), atol=1e-14)
    # the TIP split satisfies them for any net force
    u = tip.force_split(p, feet) @ np.array([1.0, -2.0, 40.0])
    np.testing.assert_allclose(D @ u, 0.0, atol=1e-12)
    assert not distribution_rows(p, np.array([[0.1, 0.1, 0.0], [0.1, 0.1, 0.0]]), D)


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


def test_osqp_matches_other_backends_and_an_independent_solution_to_1e4_newton():
    obs_list = random_observations(60, seed=11)
    others = ["daqp_direct", "quadprog_direct", "clarabel"]
    enforcers = {name: QpEnforcer(solver=name) for name in ["osqp"] + others}
    for e in enforcers.values():
        e.reset(obs_list[0])
    worst = {name: 0.0 for name in others + ["slsqp"]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for obs in obs_list:
            ref = enforcers["osqp"].command(obs).grf
            for name in others:
                worst[name] = max(worst[name], np.abs(enforcers[name].command(obs).grf - ref).max())
            a_ref = reference_solution(obs)
            u_ref = tip.grf_from_acceleration(obs.x_p[0:3], obs.stance_feet, a_ref, MASS_KG)
            worst["slsqp"] = max(worst["slsqp"], np.abs(u_ref - ref).max())
    for name, err in worst.items():
        assert err <= 1e-4, (name, err)


def test_compiled_dual_active_set_matches_quadprog_to_1e9_newton():
    """gi_numba (3-variable Goldfarb-Idnani in numba) against quadprog's implementation of the same method."""
    obs_list = random_observations(400, seed=21, spread=1.5)
    gi, ref = QpEnforcer(solver="gi_numba"), QpEnforcer(solver="quadprog_direct")
    gi.reset(obs_list[0])
    ref.reset(obs_list[0])
    n_active = 0
    for obs in obs_list:
        a, b = gi.command(obs), ref.command(obs)
        assert a.fallback == b.fallback
        if not a.fallback:
            np.testing.assert_allclose(a.grf, b.grf, atol=1e-9)
            np.testing.assert_allclose(a.a, b.a, atol=1e-10)
            n_active += a.iterations > 0
    assert n_active > 100


def test_compiled_dual_active_set_has_no_soft_mode():
    with pytest.raises(InputError) as err:
        QpEnforcer(solver="gi_numba", soft_distribution=True)
    assert "soft_distribution" in str(err.value)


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


def test_osqp_reports_its_own_solve_time_and_iterations():
    cmd = solve("osqp", make_obs([0.0, 0.15, 0.5, -0.3, 0.2, 0.3]))
    assert cmd.iterations >= 1
    assert 0.0 < cmd.solver_time_us < 1e5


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
    harness = pytest.importorskip("bench.loop.run")
    result = harness.run("short", "qp", **{"ground.mu_s": 0.1})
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
