"""``gi_numba``: the hard-row QP in its 3 net-force variables, rows, solve and split in one compiled call.

The hard-distribution QP has only 3 degrees of freedom: ``D u = 0`` <=> ``u = M F`` with ``M`` the TIP
force split (6, 3) and ``F = u_1 + u_2`` the net force. In ``F`` the problem is

.. code-block:: text

    minimise 1/2 F' H F - F_des' F,  H = I + eps M'M      subject to  n_i' F >= b_i,  i = 0..11

(8 pyramid faces, 2 rows ``u_iz >= u_min``, 2 rows ``-u_iz >= -u_max``), the same minimiser as the
6-variable problem. :func:`gi_kernel` builds the split and the rows with :mod:`governors.tip_fast`
and calls the Goldfarb-Idnani dual active-set method of :mod:`governors.active_set` (the method
quadprog implements; here a single block of 12 rows on 3 variables), all in one numba call.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from plant.exceptions import InputError

from ... import fallback
from ...active_set import GI_OK, dual_active_set_core
from ...base import Observation
from ...tip import FACES_PER_FOOT, GRAVITY_Z_MPS2
from ...solution import Solution
from ...tip_fast import apply_split_into, foot_rows_into, lever_shares, split_matrix_into, support_line, surface_split_into
from ..problem import N_FACES, QpSettings
from .base import QpBackend

GI_MAX_ITER = 50
"""Iteration limit of the dual active set."""
GI_TOL_N = 1e-10
"""Constraint violation below which a row counts as satisfied [N]."""
GI_SINGULAR = 3
"""Status code of a singular support, beside the codes of :mod:`governors.active_set`."""
N_GI_ROWS = N_FACES + 4
"""Rows of the 3-variable problem: the faces, then ``u_z >= u_min`` of both feet, then ``-u_z >= -u_max``."""

OUT_U, OUT_F, OUT_ITER, OUT_A = 0, 6, 9, 10
"""Offsets in the kernel's ``out`` (13,): ``u`` (6) [N], ``F`` (3) [N], iterations, ``a`` (3) [m/s^2]."""
OUT_SIZE = 13
_U = slice(OUT_U, OUT_U + 6)
_A = slice(OUT_A, OUT_A + 3)

_G_Z = GRAVITY_Z_MPS2
_SOLVED = fallback.SOLVED


def gi_kernel(x_p, x_r, K, feet, mass, mu_s, u_min, u_max, eps, T, out):  # pragma: no cover - compiled
    """Solve the hard-distribution QP; ``out[0:6]`` = u, ``out[6:9]`` = F, ``out[9]`` = iterations,
    ``out[10:13]`` = a. ``T`` (3, 3): the surface frame the pyramids and the normal-force bounds are aligned
    with (rows ``t_1, t_2, n``; the identity on level ground).

    Returns a status code (``GI_OK``, ``GI_MAX_ITER_REACHED``, ``GI_INFEASIBLE``, :data:`GI_SINGULAR`).
    """
    ok, length, sx, sy, d1, d2 = support_line(x_p, feet)
    if not ok:
        return GI_SINGULAR
    w1, w2 = lever_shares(length, d1, d2)
    M = np.empty((6, 3))
    split_matrix_into(sx, sy, w1, w2, M)
    # linear term f = -F_des, F_des = m (K (x_r - x_p) - g) the desired net force
    f = np.empty(3)
    for i in range(3):
        acc = 0.0
        for j in range(6):
            acc += K[i, j] * (x_r[j] - x_p[j])
        f[i] = -(mass * acc)
    f[2] += mass * _G_Z
    # H = I + eps M'M and its inverse (3 x 3, by cofactors)
    H = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(6):
                acc += M[k, i] * M[k, j]
            H[i, j] = eps * acc + (1.0 if i == j else 0.0)
    Hi = np.empty((3, 3))
    c00 = H[1, 1] * H[2, 2] - H[1, 2] * H[2, 1]
    c01 = H[1, 2] * H[2, 0] - H[1, 0] * H[2, 2]
    c02 = H[1, 0] * H[2, 1] - H[1, 1] * H[2, 0]
    det = H[0, 0] * c00 + H[0, 1] * c01 + H[0, 2] * c02
    Hi[0, 0] = c00 / det
    Hi[1, 0] = c01 / det
    Hi[2, 0] = c02 / det
    Hi[0, 1] = (H[0, 2] * H[2, 1] - H[0, 1] * H[2, 2]) / det
    Hi[1, 1] = (H[0, 0] * H[2, 2] - H[0, 2] * H[2, 0]) / det
    Hi[2, 1] = (H[0, 1] * H[2, 0] - H[0, 0] * H[2, 1]) / det
    Hi[0, 2] = (H[0, 1] * H[1, 2] - H[0, 2] * H[1, 1]) / det
    Hi[1, 2] = (H[0, 2] * H[1, 0] - H[0, 0] * H[1, 2]) / det
    Hi[2, 2] = (H[0, 0] * H[1, 1] - H[0, 1] * H[1, 0]) / det
    # rows n_i' F - b_i >= 0 as one block J[0] F + d[0] >= 0: the TIP rows on the net force
    # (tip_fast with mass 1, no gravity), faces first, then the normal-force bounds of u_i = M_i F
    J = np.empty((1, N_GI_ROWS, 3))
    d = np.empty((1, N_GI_ROWS))
    R = M
    if T[2, 2] != 1.0:  # on a slope: the rows from the split in the surface frame (H is the same: T'T = I)
        R = M.copy()
        surface_split_into(T, R)
    for i in range(2):
        foot_rows_into(R, i, 1.0, 0.0, mu_s, u_min, J[0], d[0], FACES_PER_FOOT * i, N_FACES + i)
        for j in range(3):
            J[0, N_FACES + 2 + i, j] = -R[3 * i + 2, j]
        d[0, N_FACES + 2 + i] = u_max
    # min 1/2 F'HF + f'F subject to the rows
    x = np.empty(3)
    status, iters = dual_active_set_core(Hi, f, J, d, x, GI_TOL_N, GI_MAX_ITER)
    apply_split_into(M, x[0], x[1], x[2], out[OUT_U : OUT_U + 6])
    for i in range(3):
        out[OUT_F + i] = x[i]
    out[OUT_ITER] = iters
    out[OUT_A] = x[0] / mass
    out[OUT_A + 1] = x[1] / mass
    out[OUT_A + 2] = x[2] / mass + _G_Z  # a = F/m + g
    return status


gi_solve = nb.njit(cache=True, nogil=True)(gi_kernel)
"""The compiled :func:`gi_kernel` (its Python function stays callable: the tests compare the two)."""


class GiNumbaBackend(QpBackend):
    """The 3-variable hard-row QP by the compiled dual active set (no soft mode).

    Raises
    ------
    InputError
        If ``settings.soft`` (this backend solves the hard-row problem only).
    """

    name = "gi_numba"

    def __init__(self, settings: QpSettings) -> None:
        if settings.soft:
            raise InputError("QpEnforcer.soft_distribution", settings.soft,
                             "False with solver 'gi_numba' (it solves the 3-variable hard-row problem)")
        super().__init__(settings)
        self._out = np.zeros(OUT_SIZE)
        self._kernel = gi_solve

    def setup(self, mu_s, u_min, u_max, D) -> None:
        super().setup(mu_s, u_min, u_max, D)
        # compile (or load) now, not in the first timed call
        self._kernel(np.zeros(6), np.zeros(6), np.zeros((3, 6)), np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]]),
                     1.0, 0.5, 0.0, 100.0, self.settings.regularization, self.frame, self._out)

    def solve(self, obs: Observation) -> Solution:
        out = self._out
        code = self._kernel(obs.x_p, obs.x_r, obs.K, obs.stance_feet, obs.mass, obs.mu_s, obs.u_min, self.u_max,
                            self.settings.regularization, self.frame, out)
        iters = int(out[OUT_ITER])
        if code != GI_OK:
            status = fallback.SINGULAR_SUPPORT if code == GI_SINGULAR else fallback.gi_status(code)
            return Solution(False, None, status, iters)
        if not math.isfinite(out[10] + out[11] + out[12] + out[0] + out[3]):  # NaN input runs through as NaN
            return Solution(False, None, fallback.NON_FINITE_INPUT, iters)
        return Solution(True, out[_U], _SOLVED, iters, a=out[_A].copy())
