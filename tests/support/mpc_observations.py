"""Observations and problems of the MPC (governors/mpc/) with independently computed answers.

Trotting observations (stance (FR, HL), then (FL, HR) at planned touchdown points), the unconstrained optimum
by batch least squares, the TIP rows of a plan by :mod:`governors.tip`; and, for the backends, a model built
for the authors' gains and the condensed problem written out in the standard form of :mod:`tests.support.kkt`
from a simulation of the cost (not from :mod:`governors.mpc.problem`'s condensing).
"""

from __future__ import annotations

import numpy as np

from governors import tip
from governors.base import Observation
from governors.mpc import MpcEnforcer, available_solvers
from governors.mpc.problem import MpcModel, double_integrator, riccati_cost_to_go, weights_from_gains
from governors.mpc.stages import stage_rows_reference
from tests.support.kkt import StandardQp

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


# ------------------------------------------------------------------ the backends' problem, written out
HORIZON = 6
"""Stages of the backends' test model."""
STAGE_DT_S = 0.01
"""Stage period of the backends' test model [s]."""


def mpc_model(horizon: int = HORIZON, stage_dt_s: float = STAGE_DT_S) -> MpcModel:
    """The model :class:`governors.mpc.MpcEnforcer` builds for the authors' gains :data:`K` (input weight 1,
    the Riccati terminal cost, the paper's four-face pyramid)."""
    A, B = double_integrator(stage_dt_s)
    Q, R = weights_from_gains(K, 1.0, stage_dt_s)
    return MpcModel(horizon, stage_dt_s, A, B, Q, R, riccati_cost_to_go(A, B, Q, R), tip.n_rows(tip.DEFAULT_FACES))


def constant_stance_rows(model: MpcModel, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """Stage rows ``(J (N, R, 3), d (N, R))`` for ``obs``'s stance feet held over the horizon, linearised at the
    constant-velocity prediction of the CoM (:func:`governors.mpc.stages.stage_rows_reference`)."""
    N, dt = model.horizon, model.stage_dt_s
    p_com = np.array([obs.x_p[0:3] + k * dt * obs.x_p[3:6] for k in range(N)])
    return stage_rows_reference(p_com, np.broadcast_to(obs.stance_feet, (N, 2, 3)), obs.mass, obs.mu_s, obs.u_min)


def plan_cost(model: MpcModel, obs: Observation, w: np.ndarray) -> float:
    """Half the MPC cost of the inputs ``w`` (3N,) [m/s^2] from ``obs``, by simulating the model:
    ``1/2 (sum_k |a_k|_R^2 + |x_{k+1} - r_{k+1}|_Q^2)``, ``P`` for the last stage, ``r_k = x_r + k dt x_r_rate``."""
    x = np.asarray(obs.x_p, float).copy()
    cost = 0.0
    for k in range(model.horizon):
        a = w[3 * k : 3 * k + 3]
        x = model.A_d @ x + model.B_d @ a
        e = x - (obs.x_r + (k + 1) * model.stage_dt_s * obs.x_r_rate)
        cost += a @ model.R @ a + e @ (model.P if k == model.horizon - 1 else model.Q) @ e
    return 0.5 * cost


def condensed_qp(model: MpcModel, obs: Observation, J: np.ndarray, d: np.ndarray) -> StandardQp:
    """The condensed MPC on ``w = a_0..a_{N-1}`` (3N,) in standard form: the Hessian and the gradient at 0 of
    :func:`plan_cost` (exact for a quadratic: ``H_ij = c(e_i + e_j) - c(e_i) - c(e_j) + c(0)``,
    ``g_i = (c(e_i) - c(-e_i)) / 2``), the rows ``J[k] a_k + d[k] >= 0``."""
    n = 3 * model.horizon
    unit = np.eye(n)
    c0 = plan_cost(model, obs, np.zeros(n))
    c_plus = np.array([plan_cost(model, obs, unit[i]) for i in range(n)])
    c_minus = np.array([plan_cost(model, obs, -unit[i]) for i in range(n)])
    H = np.array([[plan_cost(model, obs, unit[i] + unit[j]) - c_plus[i] - c_plus[j] + c0 for j in range(n)]
                  for i in range(n)])
    n_rows = J.shape[1]
    C = np.zeros((model.horizon * n_rows, n))
    for k in range(model.horizon):
        C[k * n_rows : (k + 1) * n_rows, 3 * k : 3 * k + 3] = J[k]
    return StandardQp(P=0.5 * (H + H.T), q=0.5 * (c_plus - c_minus), A_eq=np.zeros((0, n)), b_eq=np.zeros(0),
                      A_in=C, b_in=-d.reshape(-1))
