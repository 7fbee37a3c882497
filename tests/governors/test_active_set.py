"""Tests of the shared compiled dual active-set method (governors/active_set.py).

References: quadprog (Goldfarb-Idnani, the same method, independent implementation) on random
block-row QPs and the KKT conditions. The compiled QP kernel that inlines the method is held to its Python
function in tests/governors/qp/backends/test_gi_numba.py (a stale numba cache of this module fails there).
"""

from __future__ import annotations

import numpy as np
import pytest

from governors.active_set import GI_INFEASIBLE, GI_MAX_ITER_REACHED, GI_OK, dual_active_set, dual_active_set_core

quadprog = pytest.importorskip("quadprog")


def block_problem(rng: np.random.Generator, n_stage: int, n_rows: int, slack: float):
    """Random SPD ``H`` (3S x 3S), ``f``, rows ``J`` (S, R, 3), ``d`` (S, R), feasible: every row holds
    with a margin in ``[0, slack]`` at a random point (the unconstrained minimiser violates some)."""
    n = 3 * n_stage
    A = rng.normal(size=(n, n))
    H = A @ A.T + 0.5 * np.eye(n)
    f = rng.normal(size=n) * 3.0
    J = rng.normal(size=(n_stage, n_rows, 3))
    w0 = rng.normal(size=(n_stage, 3))
    d = -np.einsum("krj,kj->kr", J, w0) + slack * rng.random((n_stage, n_rows))
    return H, f, J, d


def dense_rows(J: np.ndarray) -> np.ndarray:
    """The rows of ``J`` as a dense (S R, 3S) matrix."""
    n_stage, n_rows, _ = J.shape
    C = np.zeros((n_stage * n_rows, 3 * n_stage))
    for k in range(n_stage):
        C[k * n_rows : (k + 1) * n_rows, 3 * k : 3 * k + 3] = J[k]
    return C


@pytest.mark.parametrize("n_stage,n_rows", [(1, 12), (4, 10), (10, 10)])
def test_matches_quadprog_and_kkt_on_random_block_problems(n_stage, n_rows):
    rng = np.random.default_rng(3 + n_stage)
    n_active = 0
    for trial in range(60):
        H, f, J, d = block_problem(rng, n_stage, n_rows, slack=0.05 + 0.02 * trial)
        C = dense_rows(J)
        x = np.empty(3 * n_stage)
        it = np.zeros(1, dtype=np.int64)
        code = dual_active_set(np.linalg.inv(H), f, J, d, x, 1e-10, 500, it)
        assert code == GI_OK
        x_ref = quadprog.solve_qp(H, -f, C.T, -d.reshape(-1), 0)[0]
        np.testing.assert_allclose(x, x_ref, atol=1e-8 * max(1.0, np.abs(x_ref).max()))
        h = C @ x + d.reshape(-1)
        assert h.min() >= -1e-8
        n_active += it[0] > 0
    assert n_active > 30


def test_unconstrained_start_is_the_minimiser_without_steps():
    rng = np.random.default_rng(0)
    H, f, J, d = block_problem(rng, 3, 10, slack=1.0)
    d = d + 1e6  # every row slack at the unconstrained minimiser
    x = np.empty(9)
    it = np.full(1, -1, dtype=np.int64)
    assert dual_active_set(np.linalg.inv(H), f, J, d, x, 1e-10, 50, it) == GI_OK
    assert it[0] == 0
    np.testing.assert_allclose(x, -np.linalg.solve(H, f), rtol=1e-12)


def test_infeasible_and_iteration_limit_are_reported():
    Hi = np.eye(3)
    f = np.zeros(3)
    J = np.array([[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]])  # w_0 >= 1 and w_0 <= -1
    d = np.array([[-1.0, -1.0]])
    x = np.empty(3)
    it = np.zeros(1, dtype=np.int64)
    assert dual_active_set(Hi, f, J, d, x, 1e-10, 50, it) == GI_INFEASIBLE
    rng = np.random.default_rng(8)
    H, f, J, d = block_problem(rng, 2, 10, slack=0.0)
    status, steps = dual_active_set_core(np.linalg.inv(H), f, J, d, np.empty(6), 1e-10, 1)
    assert status == GI_MAX_ITER_REACHED and steps == 2
