"""The force-distribution QP's pieces (governors/qp/problem.py) against the TIP rows of governors/tip.py."""

from __future__ import annotations

import numpy as np

from governors import tip
from governors.qp import distribution_rows, face_rows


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
