"""``quadprog_direct``: ``quadprog.solve_qp`` called directly (Goldfarb-Idnani dual active set)."""

from __future__ import annotations

import math

import numpy as np
import quadprog

from ... import fallback
from ...solution import Solution
from ...tip import DEFAULT_FACES
from ..problem import N_DIST, N_FACES, N_VAR, QpSettings
from .base import RowsBackend


class QuadprogBackend(RowsBackend):
    """Direct ``quadprog.solve_qp(G, a, C, b, meq)``: the distribution rows as the ``meq`` equalities,
    then the pyramid faces and the ``u_z`` bounds as rows."""

    name = "quadprog_direct"

    def __init__(self, settings: QpSettings) -> None:
        super().__init__(settings)
        self.meq = 0 if settings.soft else N_DIST
        self._resize(N_FACES)
        self.G = self.base_hessian()
        self.a = np.zeros(N_VAR)

    def _resize(self, n_faces: int) -> None:
        """Rows of ``C^T`` for ``n_faces`` face rows (both feet): equalities, faces, ``u_z`` bounds."""
        n_rows = self.meq + n_faces + 4 + self.n_bound + self.n_extra  # the axis rows, then the extra rows last
        self._k_bound = self.meq + n_faces + 4
        self.Ct = np.zeros((n_rows, N_VAR))  # rows of C^T: C^T u >= b
        self.b = np.zeros(n_rows)

    def setup(self, mu_s, u_min, u_max, D, faces=DEFAULT_FACES, f_max=math.inf) -> None:
        G = self.setup_face_rows(mu_s, u_min, u_max, D, faces, f_max)
        nf = G.shape[0]
        m = self.meq
        self.Ct[m : m + nf] = G
        k = m + nf
        self.Ct[k, 2] = 1.0
        self.Ct[k + 1, 5] = 1.0
        self.Ct[k + 2, 2] = -1.0
        self.Ct[k + 3, 5] = -1.0
        self.b[k : k + 2] = u_min
        self.b[k + 2 : k + 4] = -u_max
        self.b[k + 4 : k + 4 + self.n_bound] = -f_max  # -n_i . u_i >= -f_max (none when off)

    def solve_rows(self, D, F) -> Solution:
        a = self.a
        a[0:3] = F
        a[3:6] = F
        if self.settings.soft:
            G = self.G + self.settings.weight * (D.T @ D)
        else:
            G = self.G
            self.Ct[0:N_DIST] = D
        k = self._k_bound
        if self.n_bound:
            self.Ct[k : k + 2] = -self.bound_rows
        if self.n_extra:
            self.Ct[k + self.n_bound :] = self.extra_rows
            self.b[k + self.n_bound :] = self.extra_lower
        try:
            x, _, _, iters, _, _ = quadprog.solve_qp(G, a, self.Ct.T, self.b, self.meq)
        except ValueError as err:
            text = str(err)
            status = fallback.PRIMAL_INFEASIBLE if "inconsistent" in text else fallback.status_name(text)
            return Solution(False, None, status)
        return Solution(True, x, fallback.SOLVED, int(iters[0]))
