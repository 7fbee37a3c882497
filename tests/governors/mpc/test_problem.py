"""The MPC's problem (governors/mpc/problem.py): the exact discretisation by a matrix exponential, the weights
against the LQ gains they stand for, the Riccati fixed point against the DARE, the condensed cost against batch
least squares."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_discrete_are

from governors.mpc import MpcEnforcer, condensed_cost, double_integrator, riccati_cost_to_go, weights_from_gains
from tests.support.mpc_observations import K, batch_lq, make_obs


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


def test_condensed_cost_is_the_batch_least_squares_cost():
    mpc = MpcEnforcer(horizon=6, stage_dt_s=0.02)
    obs = make_obs([0.01, 0.02, 0.49, 0.15, -0.1, 0.05])
    mpc.reset(obs)
    H, F0, F1, F2 = condensed_cost(mpc.A_d, mpc.B_d, mpc.Q, mpc.R, mpc.P, 6, 0.02)
    f = F0 @ obs.x_p - F1 @ obs.x_r - F2 @ obs.x_r_rate
    np.testing.assert_allclose(np.linalg.solve(H, -f).reshape(6, 3), batch_lq(mpc, obs), atol=1e-10)
