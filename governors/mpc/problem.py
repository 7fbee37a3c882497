"""The MPC's problem: the TIP point-mass model, its weights, the terminal cost, the condensed cost.

Model: the CoM as a double integrator, ``x = [p, v]`` (6,), input the body
acceleration ``a`` (3,), discretised exactly at the stage period ``dt``:
``x_{k+1} = A_d x_k + B_d a_k`` with ``A_d = [[I, dt I], [0, I]]``,
``B_d = [[dt^2/2 I], [dt I]]``.

Problem (condensed: the decision variables are the inputs ``a_0..a_{N-1}``, 3N):

.. code-block:: text

    minimise   sum_{k=1}^{N-1} |x_k - r_k|_Q^2 + |x_N - r_N|_P^2 + sum_{k=0}^{N-1} |a_k|_R^2
    s.t.       J_a(k) a_k + d_a(k) >= 0,   k = 0..N-1    (the TIP rows of governors.tip, 10 per stage)

* ``r_k = x_r + k dt x_r_rate``: the target reference over the horizon.
* Weights derived from ``K`` (:func:`weights_from_gains`; per axis, ``R = rho``):
  ``Q_p = rho K_p^2``, ``Q_v = rho max(K_d^2 - 2 K_p, 0)``, multiplied by ``dt`` (stage sums
  approximate the continuous cost). For a continuous double integrator this ``(Q, R)`` is the LQ
  cost whose optimal gains are ``K_p`` and ``sqrt(Q_v / rho + 2 K_p)``: the authors' ``K_d`` where
  ``K_d^2 >= 2 K_p`` (x axis: exactly their PD), ``sqrt(2 K_p)`` otherwise (y: 5.48 for their 5; z:
  6.32 for their 0, i.e. the MPC adds vertical damping the PD does not have; no quadratic cost
  reproduces an undamped PD).
* ``P``: the fixed point of the Riccati recursion for ``(A_d, B_d, Q, R)`` (the infinite-horizon
  cost-to-go, :func:`riccati_cost_to_go`), so that without active constraints the MPC is the
  infinite-horizon discrete LQR whatever ``N``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MpcModel:
    """The model and weights an MPC backend is built for (once per distinct ``K``).

    Attributes
    ----------
    horizon : int
        Stages ``N``.
    stage_dt_s : float
        Stage period [s].
    A_d, B_d : ndarray (6, 6), (6, 3)
        The discretised double integrator (:func:`double_integrator`).
    Q, R, P : ndarray (6, 6), (3, 3), (6, 6)
        Stage, input and terminal weights.
    n_rows : int
        TIP rows per stage (10 for the paper's four-face pyramid; ``governors.tip.n_rows`` of the run's faces).
    """

    horizon: int
    stage_dt_s: float
    A_d: np.ndarray
    B_d: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray
    n_rows: int = 10


def double_integrator(dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation ``(A_d (6, 6), B_d (6, 3))`` of ``p' = v, v' = a`` at period ``dt_s`` [s]."""
    I3 = np.eye(3)
    A = np.block([[I3, dt_s * I3], [np.zeros((3, 3)), I3]])
    B = np.vstack((0.5 * dt_s * dt_s * I3, dt_s * I3))
    return A, B


def weights_from_gains(K: np.ndarray, input_weight: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Stage weights ``(Q (6, 6), R (3, 3))`` derived from the PD gains ``K`` (module docstring)."""
    K_p = np.diag(K[:, 0:3]).astype(float)
    K_d = np.diag(K[:, 3:6]).astype(float)
    q_p = input_weight * K_p**2
    q_v = input_weight * np.maximum(K_d**2 - 2.0 * K_p, 0.0)
    return np.diag(np.concatenate((q_p, q_v))) * dt_s, input_weight * dt_s * np.eye(3)


def riccati_cost_to_go(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
                       tol: float = 1e-13, max_doublings: int = 80) -> np.ndarray:
    """Limit ``P`` of the Riccati recursion ``P <- Q + A'PA - A'PB (R + B'PB)^-1 B'PA`` from ``P = 0``.

    Computed by the structured doubling algorithm (each step doubles the number of recursion
    steps, so ``2^80`` steps at most). The recursion's limit (rather than
    ``scipy.linalg.solve_discrete_are``) also covers a ``Q`` that does not weight a marginally
    stable mode (the x position under the authors' ``K_p,x = 0``): the cost-to-go is then zero
    along that mode. Where the DARE has a stabilising solution the two agree.
    """
    n = A.shape[0]
    identity = np.eye(n)
    A_k = A.copy()
    G_k = B @ np.linalg.solve(R, B.T)
    H_k = Q.copy()
    for _ in range(max_doublings):
        W = np.linalg.inv(identity + G_k @ H_k)
        A_next = A_k @ W @ A_k
        G_next = G_k + A_k @ W @ G_k @ A_k.T
        H_next = H_k + A_k.T @ H_k @ W @ A_k
        H_next = 0.5 * (H_next + H_next.T)
        done = np.max(np.abs(H_next - H_k)) <= tol * max(1.0, np.max(np.abs(H_next)))
        A_k, G_k, H_k = A_next, 0.5 * (G_next + G_next.T), H_next
        if done:
            break
    return H_k


def condensed_cost(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, P: np.ndarray, N: int, dt_s: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Condensed MPC cost ``1/2 w'Hw + f'w`` with ``f = F0 x_p - F1 x_r - F2 x_r_rate``.

    ``x_{k+1} = Phi_k x_p + Gam_k w``, stage weights ``Q`` (k < N), ``P`` (k = N), input weight ``R``,
    reference ``r_{k+1} = x_r + (k+1) dt x_r_rate``. Returns ``(H, F0, F1, F2)`` (3N x 3N, 3N x 6 each).
    """
    nx, nu = B.shape
    Phi = np.zeros((nx * N, nx))
    Gam = np.zeros((nx * N, nu * N))
    W = np.zeros((nx * N, nx * N))
    E1 = np.zeros((nx * N, nx))
    E2 = np.zeros((nx * N, nx))
    Ak = np.eye(nx)
    for k in range(N):
        Ak = A @ Ak
        Phi[nx * k : nx * (k + 1)] = Ak
        for j in range(k + 1):
            Gam[nx * k : nx * (k + 1), nu * j : nu * (j + 1)] = np.linalg.matrix_power(A, k - j) @ B
        W[nx * k : nx * (k + 1), nx * k : nx * (k + 1)] = P if k == N - 1 else Q
        E1[nx * k : nx * (k + 1)] = np.eye(nx)
        E2[nx * k : nx * (k + 1)] = (k + 1) * dt_s * np.eye(nx)
    GtW = Gam.T @ W
    H = GtW @ Gam + np.kron(np.eye(N), R)
    return 0.5 * (H + H.T), GtW @ Phi, GtW @ E1, GtW @ E2


def condensed_problem(model: MpcModel) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(Hi, F0, F1, F2)``: the inverse condensed Hessian (3N, 3N) and the linear-term maps (3N, 6) of
    :func:`condensed_cost`, C-contiguous (what the ``gi_numba`` backend builds once
    per ``K`` and the compiled step of :mod:`governors.mpc.step_fast` reads)."""
    H, F0, F1, F2 = condensed_cost(model.A_d, model.B_d, model.Q, model.R, model.P, model.horizon, model.stage_dt_s)
    return (np.ascontiguousarray(np.linalg.inv(H)), np.ascontiguousarray(F0), np.ascontiguousarray(F1),
            np.ascontiguousarray(F2))
