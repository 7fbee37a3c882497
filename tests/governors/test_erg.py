"""Tests of the ERG update law (governors/erg.py), its compiled kernel (governors/erg_fast.py) and the enforcers."""

from __future__ import annotations

import time

import numpy as np
import pytest
import scipy.linalg

from governors import erg, erg_fast, tip
from governors.base import Command, Observation
from plant.exceptions import InputError

MASS_KG = 4.3
MU_S = 0.2
U_MIN_N = 1.0
DT_S = 1e-4
GAINS = (erg.DEFAULT_ALPHA_R, erg.DEFAULT_ALPHA_T, erg.DEFAULT_ALPHA_N)
K_GAINS = np.array([[0, 0, 0, 5, 0, 0], [0, 15, 0, 0, 5, 0], [0, 0, 20, 0, 0, 0]], dtype=float)
FEET_A = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])  # FR, HL under a centred CoM
X_P = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0])

# Static problems (x_p, x_r offset, feet): the targets violate the pyramid; comments: violated rows.
STATIC_CASES = {
    "lateral": (X_P, np.array([0, 0.05, 0, 0, 0.3, 0]), FEET_A),  # rows 2, 7 (one direction, rank 1)
    "lateral+forward": (X_P, np.array([0, 0.05, 0, 0.3, 0.3, 0]), FEET_A),
    "vertex": (X_P, np.array([0, 0.05, -0.4, 0.3, 0.3, 0]), FEET_A),  # rows 0, 2, 5, 7
    "off-centre": (
        np.array([0.1, 0.03, 0.5, 0.2, 0.0, 0.0]),
        np.array([0.0, -0.04, -0.1, 0.4, 0.2, 0.0]),
        FEET_A,
    ),  # rows 0, 5 violated, only 5 active at the projection
}


def rows(x_p=X_P, feet=FEET_A):
    return tip.constraint_rows(x_p, feet, K_GAINS, MASS_KG, MU_S, U_MIN_N)


def static_case(name):
    x_p, offset, feet = STATIC_CASES[name]
    J_r, d_r = rows(x_p, feet)
    return x_p, x_p + offset, J_r, d_r


def projection(x_r, J_r, d_r):
    """P = I projection of x_r onto {J_r x + d_r >= 0}, by a QP solver (daqp, else quadprog)."""
    qpsolvers = pytest.importorskip("qpsolvers")
    solver = "daqp" if "daqp" in qpsolvers.available_solvers else "quadprog"
    x = qpsolvers.solve_qp(np.eye(6), -x_r, -J_r, d_r, solver=solver)
    assert x is not None
    return x


def run_static(x_r, x_w, J_r, d_r, steps, gains=GAINS):
    """Iterate the compiled update (checked against the reference below); returns the trajectory."""
    out = np.empty((steps, 6))
    for i in range(steps):
        x_w = erg_fast.erg_update_fast(x_r, x_w, J_r, d_r, DT_S, *gains)
        out[i] = x_w
    return out


# ------------------------------------------------------------------------------------------------
# Algorithm 1 branches (reference implementation)
# ------------------------------------------------------------------------------------------------


def test_target_feasible_gives_the_pure_pull_term() -> None:
    J_r, d_r = rows()
    x_r = X_P + np.array([0.0, 0.01, 0.01, 0.0, 0.02, 0.0])
    assert (J_r @ x_r + d_r).min() > 0.0
    for x_w in (X_P, x_r + np.array([0, 0.2, 0, 0, 1.0, 0])):  # a feasible and an infeasible start
        v_r, v_t, v_n = erg.erg_rates(x_r, x_w, J_r, d_r, *GAINS)
        np.testing.assert_allclose(v_r, GAINS[0] * (x_r - x_w))
        assert not v_t.any() and not v_n.any()


def test_feasible_applied_infeasible_target_adds_the_null_space_term() -> None:
    x_p, x_r, J_r, d_r = static_case("vertex")
    x_w = x_p.copy()
    h_r = J_r @ x_r + d_r
    v_r, v_t, v_n = erg.erg_rates(x_r, x_w, J_r, d_r, *GAINS)
    N = scipy.linalg.null_space(J_r[h_r < 0])  # independent basis of null(C_r)
    np.testing.assert_allclose(v_r, GAINS[0] * (x_r - x_w))
    np.testing.assert_allclose(v_t, GAINS[1] * N @ (N.T @ (x_r - x_w)), atol=1e-12)
    np.testing.assert_allclose(J_r[h_r < 0] @ v_t, 0.0, atol=1e-9)  # v_t moves along the violated rows
    assert not v_n.any()


def _infeasible_pair(sign: str):
    """x_r, x_w both infeasible with argmin h_w = k and h_r[k] >= h_w[k] ('+') or < ('-')."""
    x_p, x_r, J_r, d_r = static_case("lateral")
    k = int(np.argmin(J_r @ x_r + d_r))
    unit = J_r[k] / np.linalg.norm(J_r[k])
    h_k = float(J_r[k] @ x_r + d_r[k])
    shift = 2.0 * h_k / np.linalg.norm(J_r[k]) if sign == "+" else -0.5 * h_k / np.linalg.norm(J_r[k])
    x_w = x_r + shift * unit  # '+': twice as violated on row k, '-': half as violated
    return x_r, x_w, J_r, d_r


@pytest.mark.parametrize("sign", ["+", "-"])
def test_both_infeasible_gives_the_normal_term_that_raises_the_worst_row(sign: str) -> None:
    x_r, x_w, J_r, d_r = _infeasible_pair(sign)
    h_r, h_w = J_r @ x_r + d_r, J_r @ x_w + d_r
    k = int(np.argmin(h_w))
    assert h_w.min() < 0 and h_r.min() < 0
    assert (h_r[k] >= h_w[k]) == (sign == "+")
    v_r, v_t, v_n = erg.erg_rates(x_r, x_w, J_r, d_r, *GAINS)
    assert not v_r.any() and not v_t.any()
    r = J_r[k] / np.linalg.norm(J_r[k])
    expected = (1.0 if sign == "+" else -1.0) * GAINS[2] * r * (r @ (x_r - x_w))
    np.testing.assert_allclose(v_n, expected, atol=1e-12)
    assert J_r[k] @ v_n > 0.0  # either sign moves x_w toward the boundary of row k


def test_update_is_pure_and_is_one_euler_step() -> None:
    x_p, x_r, J_r, d_r = static_case("vertex")
    args = [x_r.copy(), x_p.copy(), J_r.copy(), d_r.copy()]
    x_next = erg.erg_update(*args, DT_S, *GAINS)
    for before, after in zip((x_r, x_p, J_r, d_r), args):
        np.testing.assert_array_equal(before, after)
    np.testing.assert_allclose(x_next, x_p + DT_S * sum(erg.erg_rates(x_r, x_p, J_r, d_r, *GAINS)))


def test_the_literal_blind_spot_is_real() -> None:
    """From x_w = x_r + 1e-6 with x_r infeasible, Algorithm 1 barely moves x_w (every term ~ x_r - x_w)."""
    x_p, x_r, J_r, d_r = static_case("lateral")
    x_w0 = x_r + 1e-6
    assert (J_r @ x_w0 + d_r).min() < -0.5
    x_w = run_static(x_r, x_w0, J_r, d_r, steps=20000)[-1]  # 2 s
    assert np.abs(x_w - x_w0).max() < 1e-5
    assert (J_r @ x_w + d_r).min() < -0.5


# ------------------------------------------------------------------------------------------------
# Static problems: feasibility, convergence to the P = I projection, V decreasing
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", list(STATIC_CASES))
def test_static_problem_stays_feasible_and_converges_to_the_projection(case: str) -> None:
    x_p, x_r, J_r, d_r = static_case(case)
    assert (J_r @ x_p + d_r).min() > 0 and (J_r @ x_r + d_r).min() < 0
    traj = run_static(x_r, x_p, J_r, d_r, steps=10000)  # 1 s
    h_min = (traj @ J_r.T + d_r).min(axis=1)
    # "numerically feasible": the ERG chatters across the boundary by at most one Euler step out,
    # |dt J_k v| <= dt (alpha_r + alpha_t) |J_k| |x_r - x_w| with the largest gap |x_r - x_p|
    step_bound = DT_S * (GAINS[0] + GAINS[1]) * np.linalg.norm(J_r, axis=1).max() * np.linalg.norm(x_r - x_p)
    assert h_min.min() >= -step_bound
    x_proj = projection(x_r, J_r, d_r)
    gap = np.linalg.norm(x_r - x_proj)
    # last state within the chatter band dt alpha_n |x_r - x_proj| (2 % of the gap) of the QP projection,
    # the mean of the last 0.2 s within 1 % (measured: 0.3-0.6 %; the band sits inside the boundary)
    assert np.linalg.norm(traj[-1] - x_proj) <= DT_S * GAINS[2] * gap + 1e-9
    assert np.linalg.norm(traj[-2000:].mean(axis=0) - x_proj) <= 0.01 * gap
    # and it gets there within a fraction of a gait phase (0.25 s): 5 % of the gap after 0.1 s
    assert np.linalg.norm(traj[999] - x_proj) <= 0.05 * gap


@pytest.mark.parametrize("seed", range(10))
def test_lyapunov_function_never_increases_while_the_target_is_feasible(seed: int) -> None:
    rng = np.random.default_rng(seed)
    J_r, d_r = rows()
    while True:
        x_r = X_P + rng.normal(0.0, 0.02, 6)
        if (J_r @ x_r + d_r).min() >= 0:
            break
    x_w = x_r + rng.normal(0.0, 0.3, 6)  # feasible or not
    V = [float(np.sum((x_r - x_w) ** 2))]
    for _ in range(300):
        x_w = erg.erg_update(x_r, x_w, J_r, d_r, DT_S, *GAINS)
        V.append(float(np.sum((x_r - x_w) ** 2)))
    assert np.all(np.diff(V) <= 1e-15 * V[0])
    assert V[-1] < V[0]


def test_lyapunov_function_decreases_on_feasible_steps_of_an_infeasible_target() -> None:
    x_p, x_r, J_r, d_r = static_case("vertex")
    x_w = x_p.copy()
    for _ in range(3000):
        feasible = (J_r @ x_w + d_r).min() >= 0
        x_next = erg.erg_update(x_r, x_w, J_r, d_r, DT_S, *GAINS)
        if feasible:
            assert np.sum((x_r - x_next) ** 2) <= np.sum((x_r - x_w) ** 2)
        x_w = x_next


# ------------------------------------------------------------------------------------------------
# Compiled kernel against the reference
# ------------------------------------------------------------------------------------------------


def _random_states(seed: int, n: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x_p = np.concatenate(([rng.uniform(-0.15, 0.15), rng.uniform(-0.08, 0.08), rng.uniform(0.4, 0.6)],
                              rng.normal(0, 0.3, 3)))
        feet = FEET_A + rng.normal(0, 0.02, (2, 3))
        J_r, d_r = rows(x_p, feet)
        x_r = x_p + rng.normal(0, 0.08, 6)
        x_w = x_p + rng.normal(0, 0.08, 6)
        yield x_r, x_w, J_r, d_r


def test_compiled_update_matches_the_reference_in_every_branch() -> None:
    branches = set()
    for x_r, x_w, J_r, d_r in _random_states(7, 400):
        h_r, h_w = J_r @ x_r + d_r, J_r @ x_w + d_r
        k = int(np.argmin(h_w))
        if h_r.min() >= 0:
            branches.add("target feasible")
        elif h_w.min() >= 0:
            branches.add("null-space")
        else:
            branches.add("normal +" if h_r[k] >= h_w[k] else "normal -")
        ref = erg.erg_update(x_r, x_w, J_r, d_r, DT_S, *GAINS)
        fast = erg_fast.erg_update_fast(x_r, x_w, J_r, d_r, DT_S, *GAINS)
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-14)
    assert branches == {"target feasible", "null-space", "normal +", "normal -"}


def test_gram_schmidt_projector_matches_svd_on_rank_deficient_rows() -> None:
    """Four or more violated rows are dependent (J_r = J_a K has rank 3): both bases must agree."""
    x_p, x_r, J_r, d_r = static_case("vertex")
    h_r = J_r @ x_r + d_r
    assert np.count_nonzero(h_r < 0) == 4 and np.linalg.matrix_rank(J_r[h_r < 0]) < 4
    ref = erg.erg_update(x_r, x_p, J_r, d_r, DT_S, *GAINS)
    fast = erg_fast.erg_update_fast(x_r, x_p, J_r, d_r, DT_S, *GAINS)
    np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-14)
    # and the SVD projector is the orthogonal projector onto null(C_r)
    P = erg.null_space_projector(J_r[h_r < 0])
    np.testing.assert_allclose(P @ P, P, atol=1e-12)
    np.testing.assert_allclose(J_r[h_r < 0] @ P, 0.0, atol=1e-9)
    assert round(np.trace(P)) == 6 - np.linalg.matrix_rank(J_r[h_r < 0])


# ------------------------------------------------------------------------------------------------
# Feasibility restoration (erg_recover)
# ------------------------------------------------------------------------------------------------


def _recovery_problems(seed: int, n: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        p_com = np.array([rng.uniform(-0.15, 0.15), rng.uniform(-0.07, 0.07), rng.uniform(0.4, 0.6)])
        x_p = np.concatenate((p_com, rng.normal(0, 0.3, 3)))
        feet = FEET_A + rng.normal(0, 0.02, (2, 3))
        J_r, d_r = rows(x_p, feet)
        a_c = erg.interior_acceleration(p_com, feet, MASS_KG, U_MIN_N)
        assert a_c is not None
        x_c = x_p + np.linalg.pinv(K_GAINS) @ a_c
        x_w = x_p + rng.normal(0, 0.5, 6)
        yield x_p, x_w, J_r, d_r, x_c, feet


@pytest.mark.parametrize("seed", range(5))
def test_recovery_restores_feasibility_in_one_call(seed: int) -> None:
    recovered = 0
    for x_p, x_w, J_r, d_r, x_c, _ in _recovery_problems(seed, 40):
        assert (J_r @ x_c + d_r).min() > 0  # the interior point is strictly inside
        x_new, status = erg.recover_feasibility(x_w, J_r, d_r, x_c)
        h = J_r @ x_new + d_r
        if (J_r @ x_w + d_r).min() >= 0:
            assert status == erg.STATUS_OK and np.array_equal(x_new, x_w)
        else:
            recovered += 1
            assert status == erg.STATUS_RECOVERED
            assert h.min() >= 0.0
    assert recovered > 20


@pytest.mark.parametrize("seed", range(10))
def test_min_norm_step_is_the_pseudo_inverse_solution(seed: int) -> None:
    rng = np.random.default_rng(70 + seed)
    C = rng.normal(size=(3, 6))
    t = rng.normal(size=3)
    delta = erg.min_norm_step(C, t)
    np.testing.assert_allclose(C @ delta, t, atol=1e-12)
    np.testing.assert_allclose(delta, np.linalg.pinv(C) @ t, atol=1e-12)  # smallest such step
    # a duplicated (consistent) row changes nothing; the compiled version agrees
    C2, t2 = np.vstack((C, C[1])), np.append(t, t[1])
    np.testing.assert_allclose(erg.min_norm_step(C2, t2), delta, atol=1e-12)
    J = np.zeros((10, 6))
    J[[1, 4, 6, 8]] = C2
    select = np.zeros(10)
    select[[1, 4, 6, 8]] = 1.0
    target = np.zeros(10)
    target[[1, 4, 6, 8]] = t2
    out = np.empty(6)
    erg_fast.min_norm_step_into(J, select, target, np.empty((6, 6)), np.empty((6, 6)), np.empty(6), np.empty(6), out)
    np.testing.assert_allclose(out, delta, atol=1e-12)


@pytest.mark.parametrize("case", list(STATIC_CASES))
def test_variant_stays_feasible_and_converges_onto_the_projection(case: str) -> None:
    """Algorithm 1 + the normal min-norm correction: no chatter, fixed point = the QP projection."""
    x_p, x_r, J_r, d_r = static_case(case)
    a_c = erg.interior_acceleration(x_p[0:3], FEET_A, MASS_KG, U_MIN_N)
    x_c = x_p + np.linalg.pinv(K_GAINS) @ a_c
    x_w = x_p.copy()
    for _ in range(5000):  # 0.5 s
        x_w = erg.erg_update(x_r, x_w, J_r, d_r, DT_S, *GAINS)
        x_w, _ = erg.recover_feasibility(x_w, J_r, d_r, x_c)
        assert (J_r @ x_w + d_r).min() >= 0.0
    x_proj = projection(x_r, J_r, d_r)
    assert np.linalg.norm(x_w - x_proj) <= 1e-6 * np.linalg.norm(x_r - x_proj)


def test_compiled_recovery_matches_the_reference() -> None:
    for x_p, x_w, J_r, d_r, x_c, feet in _recovery_problems(11, 60):
        ref, status = erg.recover_feasibility(x_w, J_r, d_r, x_c)
        x = x_w.copy()
        scratch = dict(h=np.empty(10), x_c=np.empty(6), active=np.empty(10), Q=np.empty((6, 6)), R=np.empty((6, 6)),
                       t=np.empty(6), y=np.empty(6), delta=np.empty(6))
        code, passes = erg_fast.recover_into(x, J_r, d_r, x_p, K_GAINS, feet, MASS_KG, U_MIN_N, *scratch.values())
        assert code == status
        assert 0 <= passes <= erg.RECOVER_PASSES + 1
        np.testing.assert_allclose(x, ref, rtol=1e-9, atol=1e-11)


def test_recovery_of_a_small_overshoot_is_a_normal_projection() -> None:
    """One row slightly violated: the correction is along that row only, so the tangential part is kept."""
    x_p, x_r, J_r, d_r = static_case("lateral")
    x_proj = projection(x_r, J_r, d_r)
    k = int(np.argmin(J_r @ x_proj + d_r))
    x_w = x_proj - 1e-4 * J_r[k] / np.linalg.norm(J_r[k]) + 1e-3 * np.array([1, 0, 0, 0, 0, 1.0])
    x_new, status = erg.recover_feasibility(x_w, J_r, d_r, None)
    assert status == erg.STATUS_RECOVERED
    delta = x_new - x_w
    np.testing.assert_allclose(delta - (delta @ J_r[k]) / (J_r[k] @ J_r[k]) * J_r[k], 0.0, atol=1e-15)
    assert (J_r @ x_new + d_r).min() == pytest.approx(erg.RECOVER_MARGIN_N, abs=1e-10)


def test_recovery_reports_a_model_without_a_feasible_point() -> None:
    x_p = np.array([0.5, 0.0, 0.5, 0.0, 0.0, 0.0])  # CoM beyond foot 1: no force split satisfies u_z >= u_min
    J_r, d_r = rows(x_p)
    assert erg.interior_acceleration(x_p[0:3], FEET_A, MASS_KG, U_MIN_N) is None
    _, status = erg.recover_feasibility(x_p, J_r, d_r, None)
    assert status == erg.STATUS_MODEL_INFEASIBLE


# ------------------------------------------------------------------------------------------------
# Enforcers
# ------------------------------------------------------------------------------------------------


def observation(x_p=X_P, x_r=None, feet=FEET_A, time_s=0.0, mu_s=MU_S, u_min=U_MIN_N, dt=DT_S) -> Observation:
    x_r = X_P if x_r is None else x_r
    return Observation(
        time_s=time_s, x_p=np.asarray(x_p, float), x_r=np.asarray(x_r, float), x_r_rate=np.zeros(6),
        stance_pair=(0, 3), stance_feet=np.asarray(feet, float), K=K_GAINS, mass=MASS_KG, mu_s=mu_s,
        u_min=u_min, dt=dt, schedule_times_s=np.array([0.25]), schedule_pairs=((0, 3),),
        schedule_feet=np.asarray(feet, float)[None],
    )


@pytest.mark.parametrize("cls", [erg.ErgEnforcer, erg.ErgRecoverEnforcer])
@pytest.mark.parametrize("fast", [True, False])
def test_start_at_the_target_if_feasible_else_at_the_plant(cls, fast) -> None:
    enforcer = cls(fast=fast)
    feasible = X_P + np.array([0, 0.01, 0, 0, 0.02, 0])
    enforcer.reset(observation(x_r=feasible))
    np.testing.assert_array_equal(enforcer.x_w, feasible)
    _, infeasible, _, _ = static_case("lateral")
    enforcer.reset(observation(x_r=infeasible))
    np.testing.assert_array_equal(enforcer.x_w, X_P)
    cmd = enforcer.command(observation(x_r=infeasible))
    assert isinstance(cmd, Command) and cmd.status in ("ok", "recovered")
    assert enforcer.last_h_w.min() >= -1e-3  # started feasible, one step from x_p
    np.testing.assert_allclose(cmd.a, K_GAINS @ (cmd.x_w - X_P), atol=1e-12)
    np.testing.assert_allclose(cmd.grf, tip.grf(X_P, cmd.x_w, FEET_A, K_GAINS, MASS_KG), atol=1e-10)
    np.testing.assert_allclose(enforcer.last_h_w,
                               tip.constraint_values(X_P, cmd.x_w, FEET_A, K_GAINS, MASS_KG, MU_S, U_MIN_N), atol=1e-10)
    np.testing.assert_allclose(enforcer.last_h_r,
                               tip.constraint_values(X_P, infeasible, FEET_A, K_GAINS, MASS_KG, MU_S, U_MIN_N),
                               atol=1e-10)


FEET_B = np.array([[0.06, 0.1, 0.0], [-0.34, -0.1, 0.0]])  # FL, HR with the CoM near FL: HR carries 22 %


def strong_push(t: float) -> np.ndarray:
    """A lateral target push the pyramid cannot carry most of the time."""
    return np.array([0.0, 0.05 * np.sin(20 * t), 0.0, 0.0, 0.5, 0.0])


def steady_push(t: float) -> np.ndarray:
    """A forward + lateral push feasible on FEET_A, infeasible on FEET_B (the light foot slides)."""
    return np.array([0.0, 0.0, 0.0, 0.3, 0.25, 0.0])


def walking_observations(n_steps: int = 6000, switch_every: int = 2500, push=strong_push):
    """A plant drifting forward at 0.2 m/s, target ``x_p + push(t)``, stance feet jumping A <-> B."""
    for i in range(n_steps):
        t = i * DT_S
        x_p = X_P + np.array([0.2 * t, 0.0, 0.0, 0.0, 0.0, 0.0])
        feet = (FEET_A if (i // switch_every) % 2 == 0 else FEET_B) + np.array([0.2 * t, 0, 0])
        yield observation(x_p=x_p, x_r=x_p + push(t), feet=feet, time_s=t)


@pytest.mark.parametrize("cls", [erg.ErgEnforcer, erg.ErgRecoverEnforcer])
def test_compiled_enforcer_matches_the_reference_path(cls) -> None:
    fast, ref = cls(fast=True), cls(fast=False)
    observations = list(walking_observations(3000, switch_every=1000))
    fast.reset(observations[0])
    ref.reset(observations[0])
    statuses = set()
    for obs in observations:
        a, b = fast.command(obs), ref.command(obs)
        np.testing.assert_allclose(a.a, b.a, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(a.x_w, b.x_w, rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(a.grf, b.grf, rtol=1e-9, atol=1e-8)
        np.testing.assert_allclose(fast.last_h_w, ref.last_h_w, rtol=1e-9, atol=1e-8)
        np.testing.assert_allclose(fast.last_h_r, ref.last_h_r, rtol=1e-9, atol=1e-8)
        assert a.status == b.status and a.fallback == b.fallback
        statuses.add(a.status)
    if cls is erg.ErgRecoverEnforcer:
        assert statuses == {"ok", "recovered"}


def test_literal_erg_stays_infeasible_after_a_switch_and_the_variant_recovers_in_one_call() -> None:
    literal, variant = erg.ErgEnforcer(), erg.ErgRecoverEnforcer()
    h_literal, h_variant, after_switch = [], [], []
    for i, obs in enumerate(walking_observations(6000, switch_every=2500, push=steady_push)):
        if i == 0:
            literal.reset(obs)
            variant.reset(obs)
        literal.command(obs)
        cmd = variant.command(obs)
        h_literal.append(literal.last_h_w.min())
        h_variant.append(variant.last_h_w.min())
        if i == 2500:
            after_switch.append(cmd.status)
    h_literal, h_variant = np.array(h_literal), np.array(h_variant)
    # before the first switch the target is feasible: both converge to it and stay feasible
    assert h_literal[:2500].min() >= 0.0
    assert h_literal[2499] == h_variant[2499]
    # after the switch the literal ERG stays infeasible for a long time (here: more than 0.1 s)
    assert np.count_nonzero(h_literal[2500:] < -0.05) > 1000
    # the variant is feasible at every step, the switch step included (bound: one call)
    assert after_switch == ["recovered"]
    assert h_variant.min() >= 0.0


def test_variant_equals_literal_while_the_literal_update_is_feasible() -> None:
    literal, variant = erg.ErgEnforcer(), erg.ErgRecoverEnforcer()
    first = True
    for obs in walking_observations(2000):
        obs = observation(x_p=obs.x_p, x_r=obs.x_p + np.array([0, 0.01, 0, 0.02, 0.03, 0]), feet=obs.stance_feet)
        if first:
            literal.reset(obs)
            variant.reset(obs)
            start = obs.x_p.copy()
            first = False
        a, b = literal.command(obs), variant.command(obs)
        assert b.status == "ok"
        np.testing.assert_array_equal(a.a, b.a)
        np.testing.assert_array_equal(a.x_w, b.x_w)
    assert not np.array_equal(literal.x_w, start)


@pytest.mark.parametrize("cls", [erg.ErgEnforcer, erg.ErgRecoverEnforcer])
@pytest.mark.parametrize("fast", [True, False])
def test_singular_support_holds_x_w_and_falls_back_without_raising(cls, fast) -> None:
    enforcer = cls(fast=fast)
    enforcer.reset(observation())
    x_w = enforcer.x_w
    bad = observation(feet=np.array([[0.1, 0.1, 0.0], [0.1, 0.1, 0.0]]))
    cmd = enforcer.command(bad)
    assert cmd.fallback and cmd.status == "singular_support"
    np.testing.assert_array_equal(enforcer.x_w, x_w)
    np.testing.assert_allclose(cmd.a, K_GAINS @ (x_w - X_P))
    assert np.isnan(enforcer.last_h_w).all()


def test_model_without_a_feasible_point_is_reported_not_raised() -> None:
    enforcer = erg.ErgRecoverEnforcer()
    enforcer.reset(observation())
    cmd = enforcer.command(observation(x_p=np.array([0.5, 0, 0.5, 0, 0, 0]), x_r=np.array([0.5, 0, 0.5, 0, 0, 0])))
    assert cmd.status == "model_infeasible" and not cmd.fallback


@pytest.mark.parametrize("iterations, solver_time_us, fallback", [(0, float("nan"), False), (7, 1.5, True)])
def test_fast_command_constructor_builds_an_equal_command(iterations, solver_time_us, fallback) -> None:
    from governors.base import command_factory

    make = command_factory()
    a, x_w, grf = np.ones(3), np.arange(6.0), np.zeros((2, 3))
    fast = make(a, x_w, grf, "ok", iterations, solver_time_us, fallback)
    normal = Command(a, x_w, grf, "ok", iterations, solver_time_us, fallback)
    assert type(fast) is Command
    for field in Command.__slots__:
        x, y = getattr(fast, field), getattr(normal, field)
        if isinstance(x, np.ndarray):
            assert x is y
        elif isinstance(x, float) and np.isnan(x):
            assert np.isnan(y)
        else:
            assert x == y
    with pytest.raises(AttributeError):
        fast.status = "changed"  # still frozen


@pytest.mark.parametrize(
    ("option", "value"),
    [("alpha_r", 0.0), ("alpha_r", -1.0), ("alpha_t", -1.0), ("alpha_n", float("nan")), ("fast", "yes")],
)
def test_bad_options_are_rejected_with_the_field_name(option, value) -> None:
    with pytest.raises(InputError, match=option):
        erg.ErgEnforcer(**{option: value})


def test_reset_rejects_a_period_that_makes_euler_overshoot_and_bad_observations() -> None:
    enforcer = erg.ErgEnforcer()
    with pytest.raises(InputError, match="dt"):
        enforcer.reset(observation(dt=0.01))
    with pytest.raises(InputError, match="x_p"):
        enforcer.reset(observation(x_p=np.zeros(5)))
    with pytest.raises(InputError, match="mu_s"):
        enforcer.reset(observation(mu_s=0.0))


# ------------------------------------------------------------------------------------------------
# Speed (robust ratios in the default run; the absolute budget is a slow test)
# ------------------------------------------------------------------------------------------------


def _median_call_ns(enforcer, observations, repeats: int) -> float:
    enforcer.reset(observations[0])
    samples = np.empty(repeats * len(observations), dtype=np.int64)
    clock = time.perf_counter_ns
    i = 0
    for _ in range(repeats):
        for obs in observations:
            t0 = clock()
            enforcer.command(obs)
            samples[i] = clock() - t0
            i += 1
    return float(np.median(samples))


def test_compiled_enforcer_is_much_faster_than_the_reference() -> None:
    observations = list(walking_observations(200, switch_every=100))
    fast = _median_call_ns(erg.ErgRecoverEnforcer(), observations, 10)
    ref = _median_call_ns(erg.ErgRecoverEnforcer(fast=False), observations, 1)
    assert fast * 5 < ref, (fast, ref)


def test_compiled_enforcer_costs_about_a_pass_through_call() -> None:
    """Medians of 5 alternating measurements: erg_recover within 1.5x of `none` (measured 1.14-1.17x here)."""
    from governors.none import NoEnforcer

    observations = list(walking_observations(1000, switch_every=250))
    ratios = []
    for _ in range(5):
        ratios.append(
            _median_call_ns(erg.ErgRecoverEnforcer(), observations, 2) / _median_call_ns(NoEnforcer(), observations, 2)
        )
    assert float(np.median(ratios)) < 1.5, ratios


@pytest.mark.slow
@pytest.mark.parametrize("cls", [erg.ErgEnforcer, erg.ErgRecoverEnforcer])
def test_enforcer_call_meets_the_3_microsecond_budget(cls) -> None:
    observations = list(walking_observations(5000, switch_every=1250))
    median_ns = min(_median_call_ns(cls(), observations, 4) for _ in range(3))
    assert median_ns <= 3000.0, median_ns


def test_kernel_refuses_undersized_buffers() -> None:
    obs = observation()
    with pytest.raises(ValueError, match="OUT_SIZE"):
        erg_fast.command_kernel()(obs.x_p, obs.x_r, obs.stance_feet, obs.K, obs.friction_faces,
                                  erg_fast.new_work(1.0, 1.0, 1.0, False), np.empty(35), np.empty((2, 3)), MASS_KG,
                                  MU_S, U_MIN_N, DT_S)


def test_closed_loop_on_a_slippery_short_walk() -> None:
    """Short scenario on mu_s = 0.05: both ERGs keep the plant's friction violations rare (needs bench.loop.run)."""
    pytest.importorskip("bench.loop.run", reason="bench.loop.run (the closed loop) is not there yet")
    import bench

    results = {name: bench.run("short", name, **{"ground.mu_s": 0.05}) for name in ("none", "erg", "erg_recover")}
    walking = {name: r.log[r.log["stance_pair"] >= 0] for name, r in results.items()}
    actual = {
        name: int(np.count_nonzero(np.maximum(log["violation_1_N"], log["violation_2_N"]) > 0))
        for name, log in walking.items()
    }
    for name, r in results.items():
        assert not r.summary["fell"], name
    assert actual["none"] > 1000  # measured 4014 of 10000 steps
    assert actual["erg"] < 100 and actual["erg_recover"] < 100  # measured 17 and 13
    assert walking["erg_recover"]["h_w_min"].min() >= 0.0  # measured 1e-9 N (the recovery margin)
    assert walking["erg"]["h_w_min"].min() >= -0.1  # measured -0.046 N: Algorithm 1 chatters
    assert (walking["erg_recover"]["solver_status"] == "recovered").any()


@pytest.mark.parametrize("cls", [erg.ErgEnforcer, erg.ErgRecoverEnforcer])
def test_enforcer_pickles_and_copies_with_its_state(cls) -> None:
    import copy
    import pickle

    observations = list(walking_observations(300, switch_every=100))
    enforcer = cls(alpha_r=80.0)
    enforcer.reset(observations[0])
    for obs in observations[:150]:
        enforcer.command(obs)
    for twin in (pickle.loads(pickle.dumps(enforcer)), copy.deepcopy(enforcer)):
        assert type(twin) is cls and twin.alpha_r == 80.0
        np.testing.assert_array_equal(twin.x_w, enforcer.x_w)
    twin = copy.deepcopy(enforcer)
    for obs in observations[150:]:
        np.testing.assert_array_equal(twin.command(obs).a, enforcer.command(obs).a)


def test_kernel_buffers_follow_their_one_declaration() -> None:
    """work / out offsets are derived from erg_constants' layouts, and the docstring states their sizes."""
    from governors import erg_constants as c

    rows = [c.ERG_WORK.field_size(name) for name in c.ERG_WORK.names]
    assert c.WORK_SHAPE == (sum(rows), c.WORK_WIDTH)
    assert c.OUT_SIZE == sum(c.ERG_OUT.field_size(name) for name in c.ERG_OUT.names)
    starts = [c.ERG_WORK.offset(name) for name in c.ERG_WORK.names]
    assert starts == list(np.cumsum([0] + rows[:-1]))
    assert c.ERG_OUT.slice("h_r") == slice(c.ERG_OUT.end("grf"), c.ERG_OUT.end("grf") + tip.MAX_ROWS)
    assert erg_fast.WORK_SHAPE == c.WORK_SHAPE and erg_fast.OUT_SIZE == c.OUT_SIZE
    assert f"= {c.WORK_SHAPE}" in erg_fast.__doc__ and f"= {c.OUT_SIZE}" in erg_fast.__doc__
    work = erg_fast.new_work(1.0, 2.0, 3.0, True)
    assert work.shape == c.WORK_SHAPE
    np.testing.assert_array_equal(work[c.ERG_WORK.offset("gains"), 0:4], [1.0, 2.0, 3.0, 1.0])


def test_the_kernel_returns_the_named_status_codes() -> None:
    """Singular support and invalid input give the codes of erg_constants (names, not bare numbers)."""
    from governors import erg_constants as c

    obs = observation()
    work = erg_fast.new_work(100.0, 100.0, 200.0, False)
    out, grf = np.empty(erg_fast.OUT_SIZE), np.empty((2, 3))
    args = (obs.K, obs.friction_faces, work, out, grf, obs.mass, obs.mu_s, obs.u_min, obs.dt)
    assert erg_fast.command_kernel()(obs.x_p, obs.x_r, obs.stance_feet, *args) == c.STATUS_OK
    feet = np.array([obs.stance_feet[0], obs.stance_feet[0]])
    assert erg_fast.command_kernel()(obs.x_p, obs.x_r, feet, *args) == c.STATUS_SINGULAR_SUPPORT
    x_nan = obs.x_p.copy()
    x_nan[0] = np.nan
    assert erg_fast.command_kernel()(x_nan, obs.x_r, obs.stance_feet, *args) == c.STATUS_NON_FINITE_INPUT
    assert c.STATUS_NAMES[c.STATUS_SINGULAR_SUPPORT] == "singular_support"


def test_the_kernel_has_one_signature_and_refuses_other_types_without_compiling() -> None:
    """command_kernel compiles one signature (read-only C inputs: writable and read-only arrays both take it); another
    ndim, a strided view, a list or None raise TypeError at once (no new compile), and the enforcer turns that into
    the same command on contiguous copies or a flagged fallback."""
    import dataclasses

    kernel = erg_fast.command_kernel()
    obs = observation()
    work = erg_fast.new_work(100.0, 100.0, 200.0, False)
    out, grf = np.empty(erg_fast.OUT_SIZE), np.empty((2, 3))
    rest = (obs.x_r, obs.stance_feet, obs.K, obs.friction_faces, work, out, grf, obs.mass, obs.mu_s, obs.u_min, obs.dt)
    x_p_ro = obs.x_p.copy()
    x_p_ro.setflags(write=False)
    for good in (obs.x_p, x_p_ro):
        kernel(good, *rest)
    strided = np.repeat(obs.x_p, 2)[::2]
    for bad in (obs.x_p.reshape(6, 1), strided, list(obs.x_p), None):
        with pytest.raises(TypeError):
            kernel(bad, *rest)
    assert kernel.signatures == [erg_fast.signature().args]
    enforcer, twin = erg.ErgEnforcer(), erg.ErgEnforcer()
    enforcer.reset(obs)
    twin.reset(obs)
    np.testing.assert_array_equal(enforcer.command(dataclasses.replace(obs, x_p=strided)).a, twin.command(obs).a)
    assert enforcer.command(dataclasses.replace(obs, x_r=None)).fallback
    assert kernel.signatures == [erg_fast.signature().args]


def test_the_erg_and_its_kernel_share_constants_not_each_other() -> None:
    """No erg <-> erg_fast import (the old cycle): both import erg_constants; erg_fast nothing of erg.
    (tests/contracts/test_layers.py checks the whole import graph, governors included, for cycles.)"""
    import ast
    from pathlib import Path

    def relative_imports(module) -> set[str]:
        tree = ast.parse(Path(module.__file__).read_text())
        return {node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.level}

    assert "erg_constants" in relative_imports(erg) and "erg_constants" in relative_imports(erg_fast)
    assert "erg" not in relative_imports(erg_fast)
    import governors.erg_constants as constants

    assert erg.RANK_RTOL is constants.RANK_RTOL and erg.STATUS_NAMES is constants.STATUS_NAMES


def test_compiled_recovery_counts_its_passes() -> None:
    """0 passes for a feasible point, 1 for a one-row overshoot (a single min-norm step lands it)."""
    from governors import erg_constants as c

    x_p, x_r, J_r, d_r = static_case("lateral")
    x_proj = projection(x_r, J_r, d_r)
    k = int(np.argmin(J_r @ x_proj + d_r))
    scratch = [np.empty(10), np.empty(6), np.empty(10), np.empty((6, 6)), np.empty((6, 6)), np.empty(6),
               np.empty(6), np.empty(6)]
    inside = x_proj + 1e-3 * J_r[k] / np.linalg.norm(J_r[k])
    x = inside.copy()
    assert erg_fast.recover_into(x, J_r, d_r, x_p, K_GAINS, FEET_A, MASS_KG, U_MIN_N, *scratch) == (c.STATUS_OK, 0)
    x = x_proj - 1e-4 * J_r[k] / np.linalg.norm(J_r[k])
    status, passes = erg_fast.recover_into(x, J_r, d_r, x_p, K_GAINS, FEET_A, MASS_KG, U_MIN_N, *scratch)
    assert (status, passes) == (c.STATUS_RECOVERED, 1)
    assert (J_r @ x + d_r).min() >= 0.0
