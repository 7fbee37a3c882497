"""Tests of the CasADi MPC enforcer (governors/mpc/).

The references are computed independently here: the exact discretisation by a
matrix exponential, the unconstrained optimum by batch least squares in NumPy,
the infinite-horizon gain from the Riccati fixed point, the TIP rows by
:mod:`governors.tip`.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.linalg import expm, solve_discrete_are

from governors import tip
from governors.base import Observation
from governors.mpc import (
    MpcEnforcer,
    available_solvers,
    condensed_cost,
    double_integrator,
    grf_fast,
    riccati_cost_to_go,
    stage_geometry_fast,
    stage_geometry_reference,
    stage_rows_fast,
    stage_rows_reference,
    weights_from_gains,
)
from plant.exceptions import InputError, UnknownNameError

MASS_KG = 4.3
MU_S = 0.2
U_MIN_N = 2.0
K = np.hstack((np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])))
FEET_A = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])  # (FR, HL), front first
FEET_B = np.array([[0.25, 0.1, 0.0], [-0.15, -0.1, 0.0]])  # (FL, HR) planned touchdown
QP_SOLVERS = [s for s in ("osqp", "qpoases", "daqp", "proxqp", "gi_numba") if s in available_solvers()]


def make_obs(x_p, x_r=None, x_r_rate=None, time_s=0.1, switch_s=0.25, feet=FEET_A, u_min=U_MIN_N) -> Observation:
    """Trot observation: stance (FR, HL) until ``switch_s``, then (FL, HR) at FEET_B until 0.5 s."""
    x_r = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) if x_r is None else np.asarray(x_r, float)
    x_r_rate = np.array([0.2, 0, 0, 0, 0, 0.0]) if x_r_rate is None else np.asarray(x_r_rate, float)
    return Observation(
        time_s=time_s, x_p=np.asarray(x_p, float), x_r=x_r, x_r_rate=x_r_rate, stance_pair=(0, 3),
        stance_feet=np.asarray(feet, float), K=K, mass=MASS_KG, mu_s=MU_S, u_min=u_min, dt=1e-3,
        schedule_times_s=np.array([switch_s, switch_s + 0.25]), schedule_pairs=((0, 3), (1, 2)),
        schedule_feet=np.stack([np.asarray(feet, float), FEET_B]),
    )


def batch_lq(mpc: MpcEnforcer, obs: Observation) -> np.ndarray:
    """Unconstrained optimum (N, 3) of the MPC cost by batch least squares (independent of CasADi)."""
    N, dt = mpc.horizon, mpc.stage_dt_s
    A, B = mpc.A_d, mpc.B_d
    Phi = np.zeros((6 * N, 6))
    Gam = np.zeros((6 * N, 3 * N))
    Ak = np.eye(6)
    for k in range(N):  # rows of x_{k+1}
        Ak = A @ Ak
        Phi[6 * k : 6 * k + 6] = Ak
        for j in range(k + 1):
            Gam[6 * k : 6 * k + 6, 3 * j : 3 * j + 3] = np.linalg.matrix_power(A, k - j) @ B
    ref = np.concatenate([obs.x_r + (k + 1) * dt * obs.x_r_rate for k in range(N)])
    W = np.zeros((6 * N, 6 * N))
    for k in range(N):
        W[6 * k : 6 * k + 6, 6 * k : 6 * k + 6] = mpc.P if k == N - 1 else mpc.Q
    Rbar = np.kron(np.eye(N), mpc.R)
    H = Gam.T @ W @ Gam + Rbar
    g = Gam.T @ W @ (Phi @ obs.x_p - ref)
    return np.linalg.solve(H, -g).reshape(N, 3)


def stage_h(mpc: MpcEnforcer, obs: Observation, plan: np.ndarray) -> np.ndarray:
    """TIP rows (N, 10) of a plan at the MPC's stage geometry, by governors.tip."""
    p_com, feet = mpc.stage_geometry(obs)
    out = []
    for k in range(mpc.horizon):
        J_a, d_a = tip.acceleration_rows(p_com[k], feet[k], MASS_KG, MU_S, obs.u_min)
        out.append(J_a @ plan[k] + d_a)
    return np.array(out)


@pytest.fixture(scope="module")
def built():
    """One built enforcer per QP solver (building costs ~0.1 s each)."""
    out = {}
    for name in QP_SOLVERS:
        mpc = MpcEnforcer(solver=name)
        mpc.reset(make_obs([0, 0, 0.5, 0.2, 0, 0]))
        out[name] = mpc
    return out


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
    [{"horizon": 0}, {"horizon": 2.5}, {"stage_dt_s": -0.01}, {"resolve_every": 0}, {"input_weight": 0.0},
     {"state_weight": [1, 2, 3]}, {"state_weight": [-1, 0, 0, 0, 0, 0]}, {"solver_options": "fast"},
     {"call_mode": "dict"}],
)
def test_bad_options_raise_input_error_naming_the_field(options):
    with pytest.raises(InputError) as err:
        MpcEnforcer(**options)
    assert list(options)[0] in str(err.value)


def test_options_are_keyword_only():
    with pytest.raises(TypeError):
        MpcEnforcer(10)  # type: ignore[misc]
    assert MpcEnforcer().name == "mpc"


# ------------------------------------------------------------------ model pieces


def test_double_integrator_is_the_exact_discretisation():
    dt = 0.013
    Ac = np.zeros((9, 9))
    Ac[0:3, 3:6] = np.eye(3)
    Ac[3:6, 6:9] = np.eye(3)
    E = expm(Ac * dt)
    A, B = double_integrator(dt)
    np.testing.assert_allclose(A, E[0:6, 0:6], atol=1e-14)
    np.testing.assert_allclose(B, E[0:6, 6:9], atol=1e-14)


def test_weights_reproduce_the_pd_where_an_lq_cost_can():
    Q, R = weights_from_gains(K, 2.0, 1.0)
    q = np.diag(Q)
    r = R[0, 0]
    # continuous LQ of a double integrator: k_p = sqrt(q_p/r), k_d = sqrt(q_v/r + 2 k_p)
    k_p = np.sqrt(q[0:3] / r)
    k_d = np.sqrt(q[3:6] / r + 2 * k_p)
    np.testing.assert_allclose(k_p, [0.0, 15.0, 20.0])
    np.testing.assert_allclose(k_d, [5.0, np.sqrt(30.0), np.sqrt(40.0)])


def test_riccati_fixed_point_solves_the_dare():
    A, B = double_integrator(0.01)
    Q, R = weights_from_gains(K, 1.0, 0.01)
    P = riccati_cost_to_go(A, B, Q, R)
    res = Q + A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) - P
    assert np.abs(res).max() <= 1e-9 * np.abs(P).max()
    # with every mode weighted the DARE has a unique stabilising solution: the same P
    Q2 = Q + 0.5 * np.eye(6) * 0.01
    np.testing.assert_allclose(riccati_cost_to_go(A, B, Q2, R), solve_discrete_are(A, B, Q2, R), rtol=1e-7)


def test_fast_stage_rows_and_split_match_the_numpy_reference():
    rng = np.random.default_rng(7)
    n = 12
    p = np.column_stack((rng.uniform(-0.1, 0.1, (n, 2)), 0.5 + rng.uniform(-0.05, 0.05, n)))
    feet = np.stack([FEET_A + rng.normal(0, 0.03, (2, 3)) for _ in range(n)])
    J = np.empty((n, 10, 3))
    d = np.empty((n, 10))
    assert stage_rows_fast(p, feet, MASS_KG, 0.3, 1.5, tip.DEFAULT_FACES, J, d, np.eye(3))
    J_ref, d_ref = stage_rows_reference(p, feet, MASS_KG, 0.3, 1.5)
    np.testing.assert_allclose(J, J_ref, atol=1e-12)
    np.testing.assert_allclose(d, d_ref, atol=1e-12)
    out = np.empty((2, 3))
    a = np.array([0.3, -1.2, 0.7])
    assert grf_fast(p[0], feet[0], a, MASS_KG, out)
    np.testing.assert_allclose(out, tip.grf_from_acceleration(p[0], feet[0], a, MASS_KG), atol=1e-12)
    feet[3, 1] = feet[3, 0]
    assert not stage_rows_fast(p, feet, MASS_KG, 0.3, 1.5, tip.DEFAULT_FACES, J, d, np.eye(3))


def test_fast_stage_geometry_matches_the_reference():
    rng = np.random.default_rng(9)
    for _ in range(30):
        x_p = rng.normal(0, 0.3, 6)
        t = rng.uniform(0.0, 0.6)
        times = np.sort(rng.uniform(0.0, 0.8, 3))
        sched_feet = rng.normal(0, 0.2, (3, 2, 3))
        stance = rng.normal(0, 0.2, (2, 3))
        p_ref, f_ref = stage_geometry_reference(x_p, t, 0.013, 12, times, sched_feet, stance)
        p_com, feet = np.empty((12, 3)), np.empty((12, 2, 3))
        stage_geometry_fast(x_p, t, 0.013, times, sched_feet, stance, p_com, feet)
        np.testing.assert_allclose(p_com, p_ref, atol=1e-15)
        np.testing.assert_array_equal(feet, f_ref)


def test_condensed_cost_is_the_batch_least_squares_cost():
    mpc = MpcEnforcer(horizon=6, stage_dt_s=0.02)
    obs = make_obs([0.01, 0.02, 0.49, 0.15, -0.1, 0.05])
    mpc.reset(obs)
    H, F0, F1, F2 = condensed_cost(mpc.A_d, mpc.B_d, mpc.Q, mpc.R, mpc.P, 6, 0.02)
    f = F0 @ obs.x_p - F1 @ obs.x_r - F2 @ obs.x_r_rate
    np.testing.assert_allclose(np.linalg.solve(H, -f).reshape(6, 3), batch_lq(mpc, obs), atol=1e-10)


def test_compiled_mpc_matches_daqp_on_constrained_states(built):
    gi, ref = built["gi_numba"], built["daqp"] if "daqp" in built else built["osqp"]
    rng = np.random.default_rng(12)
    n_active = 0
    for i in range(60):
        x_p = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) + rng.normal(0, [0.02, 0.06, 0.02, 0.3, 0.4, 0.3])
        obs = make_obs(x_p, time_s=0.2 + 0.002 * i)
        gi.reset(obs)
        ref.reset(obs)
        a, b = gi.command(obs), ref.command(obs)
        assert a.fallback == b.fallback
        if not a.fallback:
            np.testing.assert_allclose(gi._plan, ref._plan, atol=1e-7)
            n_active += a.iterations > 0
    assert n_active > 20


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


def test_positional_call_matches_buffer_call():
    obs = make_obs([0.0, 0.12, 0.5, -0.2, 0.3, 0.3], time_s=0.22)
    a = {}
    for mode in ("buffer", "positional"):
        mpc = MpcEnforcer(solver="daqp" if "daqp" in available_solvers() else "osqp", call_mode=mode)
        mpc.reset(obs)
        a[mode] = mpc.command(obs).a
    np.testing.assert_allclose(a["buffer"], a["positional"], atol=1e-12)


@pytest.mark.skipif("ipopt" not in available_solvers(), reason="ipopt plugin not available")
def test_ipopt_agrees_with_the_qp_plugins(built):
    obs = make_obs([0.0, 0.12, 0.5, -0.2, 0.3, 0.3], time_s=0.22)
    mpc = MpcEnforcer(solver="ipopt")
    mpc.reset(obs)
    ref = built["osqp"]
    ref.reset(obs)
    np.testing.assert_allclose(mpc.command(obs).a, ref.command(obs).a, atol=1e-4)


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
    harness = pytest.importorskip("bench.loop.run")
    result = harness.run("short", "mpc", **{"ground.mu_s": 0.1})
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
