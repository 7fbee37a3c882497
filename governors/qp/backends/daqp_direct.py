"""``daqp_direct``: ``daqp.solve`` called directly (dense dual active set), ``u_z`` bounds as simple bounds."""

from __future__ import annotations

import math

import daqp
import numpy as np

from ... import fallback
from ...solution import Solution
from ...tip import DEFAULT_FACES
from ..problem import BIG_BOUND, N_FACES, N_VAR, QpSettings
from .base import RowsBackend

DAQP_EQUALITY = 5
"""DAQP's ``sense`` flag of an equality row."""


class DaqpBackend(RowsBackend):
    """Direct ``daqp.solve(H, f, A, bupper, blower, sense)``; the distribution rows as equalities."""

    name = "daqp_direct"

    def __init__(self, settings: QpSettings) -> None:
        super().__init__(settings)
        self._resize(N_FACES)
        self.H = self.base_hessian()
        self.f = np.zeros(N_VAR)

    def _resize(self, n_faces: int) -> None:
        """Rows and bounds for ``n_faces`` face rows (both feet), then the distribution rows."""
        self.n_faces = n_faces
        self.n_fixed = n_faces + self.n_bound  # faces, force-bound rows, the extra rows: then the distribution rows
        self.n_gen = self.n_fixed + self.n_extra
        n_rows = self.n_gen + (0 if self.settings.soft else 3)
        self.A = np.zeros((n_rows, N_VAR))
        self.bu = np.full(N_VAR + n_rows, BIG_BOUND)
        self.bl = np.full(N_VAR + n_rows, -BIG_BOUND)
        self.sense = np.zeros(N_VAR + n_rows, dtype=np.int32)

    def setup(self, mu_s, u_min, u_max, D, faces=DEFAULT_FACES, f_max=math.inf) -> None:
        G = self.setup_face_rows(mu_s, u_min, u_max, D, faces, f_max)
        nf = G.shape[0]
        m = self.n_fixed
        self.A[0:nf] = G
        self.bl[[2, 5]] = u_min
        self.bu[[2, 5]] = u_max
        self.bl[N_VAR : N_VAR + nf] = 0.0
        self.bu[N_VAR + nf : N_VAR + m] = f_max  # the axis rows n_i . u_i <= f_max (none when off)
        g = self.n_gen
        self.bl[N_VAR + m : N_VAR + g] = -BIG_BOUND  # the extra rows W u >= lower (values per call)
        if not self.settings.soft:
            self.bu[N_VAR + g :] = 0.0
            self.bl[N_VAR + g :] = 0.0
            self.sense[N_VAR + g :] = DAQP_EQUALITY

    def solve_rows(self, D, F) -> Solution:
        f = self.f
        f[0:3] = F
        f[3:6] = F
        np.negative(f, out=f)
        if self.settings.soft:
            H = self.H + self.settings.weight * (D.T @ D)
        else:
            H = self.H
            self.A[self.n_gen:] = D
        if self.n_bound:
            self.A[self.n_faces:self.n_fixed] = self.bound_rows
        if self.n_extra:
            self.A[self.n_fixed:self.n_gen] = self.extra_rows
            self.bl[N_VAR + self.n_fixed:N_VAR + self.n_gen] = self.extra_lower
        sense = self.sense.copy()  # daqp writes the final active set into sense
        x, _, exitflag, info = daqp.solve(H, f, self.A, self.bu, self.bl, sense)
        ok = exitflag >= 1
        status = fallback.SOLVED if ok else fallback.daqp_status(exitflag)
        return Solution(ok, np.asarray(x), status, int(info.get("iterations", 0)),
                          1e6 * float(info.get("solve_time", math.nan)))
