"""The force-distribution QP: its variables, rows and the settings a backend needs.

Decision variables: the two stance GRF ``u = [u_1; u_2]`` (6,) [N]. The problem solved at every
control step is

.. code-block:: text

    minimise    1/2 |u_1 + u_2 - F_des|^2 + 1/2 eps |u|^2        (+ 1/2 w |D u|^2 if soft)
    subject to  D u = 0                                             (TIP distribution rows, if hard)
                mu_s u_iz -+ u_ix >= 0,  mu_s u_iz -+ u_iy >= 0      (friction pyramid, i = 1, 2)
                u_min <= u_iz <= u_max

with ``F_des = m (K (x_r - x_p) - g)`` the net contact force the body PD asks for (:func:`desired_force`),
``eps`` a small regulariser and ``D`` (3, 6) the rows 3-5 of the TIP distribution matrix of
:mod:`governors.tip` (divided by the support length so that every row has unit scale;
:func:`distribution_rows`). The commanded acceleration is ``a = (u_1 + u_2) / m + g``. With hard
distribution rows the QP's forces are exactly the TIP split of ``a``, so the model constraint at the
applied command ``h_w`` equals the QP's own constraint values (up to the solver tolerance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.exceptions import SingularSupportError
from plant.params import GRAVITY_MPS2

from .. import tip

N_VAR = 6
"""Decision variables: the two stance GRF."""
N_FACES = 2 * tip.FACES_PER_FOOT
"""Friction-pyramid face rows of the default pyramid (four per foot; :func:`face_rows` gives 2F for F faces)."""
N_DIST = 3
"""TIP distribution rows."""
BIG_BOUND = 1e30
""""Infinity" for DAQP's bounds (its ``DAQP_INF``)."""
INACCURATE_TOL_N = 1e-5
"""Largest constraint violation [N] with which an OSQP "solved inaccurate" answer is still used."""


@dataclass(frozen=True)
class QpSettings:
    """The options of :class:`governors.qp.QpEnforcer` a backend needs (validated by the enforcer).

    Attributes
    ----------
    soft : bool
        The distribution rows as a penalty ``1/2 w |D u|^2`` instead of equalities.
    regularization : float
        ``eps`` of ``1/2 eps |u|^2`` [-].
    weight : float
        The penalty weight ``w`` of soft rows [-].
    eps_abs, eps_rel : float
        OSQP's tolerances [-].
    max_iter : int
        OSQP's iteration limit.
    polish : bool
        OSQP's solution polishing.
    """

    soft: bool = False
    regularization: float = 1e-6
    weight: float = 1e3
    eps_abs: float = 1e-6
    eps_rel: float = 1e-6
    max_iter: int = 4000
    polish: bool = True


def face_rows(mu_s: float, faces: np.ndarray = tip.DEFAULT_FACES) -> np.ndarray:
    """Friction-pyramid face rows ``G`` (2F, 6): ``G u >= 0`` [-] (F faces per foot, 8 rows by default).

    Rows 0..F-1 foot 1, rows F..2F-1 foot 2, each foot's faces of :func:`governors.tip.foot_pyramid`
    without its normal-force row (by default ``[mu u_z - u_x, mu u_z + u_x, mu u_z - u_y, mu u_z + u_y]``).
    """
    rows = tip.foot_pyramid(mu_s, faces)[:-1]
    n = rows.shape[0]
    G = np.zeros((2 * n, N_VAR))
    G[0:n, 0:3] = rows
    G[n : 2 * n, 3:6] = rows
    return G


def distribution_rows(p_com: np.ndarray, feet: np.ndarray, out: np.ndarray) -> bool:
    """Write the TIP distribution rows ``D`` (3, 6) into ``out``; ``D u = 0`` [-].

    Rows: ``s.(u_1 - u_2)``, ``(d_1 u_1z - d_2 u_2z) / L``, ``(d_1 e.u_1 - d_2 e.u_2) / L``
    (rows 3-5 of :func:`governors.tip.distribution_matrix`, the last two divided by
    the support length ``L``; the geometry of :func:`governors.tip.support_line`). Only the entries
    that can be non-zero are written.

    Returns
    -------
    bool
        False (and ``out`` untouched) if the support is singular (feet closer than
        :data:`governors.tip.MIN_SUPPORT_LENGTH_M` horizontally).
    """
    try:
        length, sx, sy, d1, _ = tip.support_line(p_com, feet)
    except SingularSupportError:
        return False
    ex, ey = -sy, sx
    w1 = d1 / length
    w2 = 1.0 - w1
    out[0, 0], out[0, 1], out[0, 3], out[0, 4] = sx, sy, -sx, -sy
    out[1, 2], out[1, 5] = w1, -w2
    out[2, 0], out[2, 1], out[2, 3], out[2, 4] = w1 * ex, w1 * ey, -w2 * ex, -w2 * ey
    return True


def placeholder_distribution_rows() -> np.ndarray:
    """Distribution rows with every entry that can be non-zero non-zero: the sparsity pattern a
    backend is set up with when the first support is singular (the values are replaced per call)."""
    D = np.zeros((N_DIST, N_VAR))
    D[0, 0], D[0, 3] = 1.0, -1.0
    D[1, 2], D[1, 5] = 0.5, -0.5
    D[2, 1], D[2, 4] = 0.5, -0.5
    return D


def base_hessian(regularization: float) -> np.ndarray:
    """``S'S + eps I`` (6, 6) with ``S = [I, I]`` (``S u = u_1 + u_2``): the Hessian of the hard-row QP [-]."""
    S = np.hstack((np.eye(3), np.eye(3)))
    return S.T @ S + regularization * np.eye(N_VAR)


def desired_force(obs, out: np.ndarray) -> np.ndarray:
    """``F_des = m (K (x_r - x_p) - g)`` (3,) [N] into ``out``: the net contact force the body PD asks for."""
    np.dot(obs.K, obs.x_r - obs.x_p, out=out)
    out -= GRAVITY_MPS2
    out *= obs.mass
    return out
