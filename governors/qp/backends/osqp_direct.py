"""``osqp``: the osqp API directly, set up once per run with a fixed dense pattern, warm-started."""

from __future__ import annotations

import math

import numpy as np
import osqp
import scipy.sparse as sp

from plant.exceptions import SolverError

from ... import fallback
from ...base import raise_if_interrupted
from ...solution import Solution
from ...tip import DEFAULT_FACES
from ..problem import INACCURATE_TOL_N, N_DIST, N_FACES, N_VAR, QpSettings
from .base import RowsBackend

OSQP_SOLVED = 1
OSQP_SOLVED_INACCURATE = 2


class OsqpBackend(RowsBackend):
    """The osqp API directly, fixed dense pattern, values updated per call.

    Per call only ``q`` and the values of the distribution rows (soft: of ``P``) change; the
    update and solve go to the compiled solver object the public wrapper drives (``OSQP._solver``;
    the public ``update``/``solve`` if that attribute is missing), skipping the wrapper's per-call
    bookkeeping (a namespace of ~20 info fields, a derivative cache).
    """

    name = "osqp"

    def __init__(self, settings: QpSettings) -> None:
        super().__init__(settings)
        self.osqp_settings = dict(
            eps_abs=settings.eps_abs, eps_rel=settings.eps_rel, max_iter=settings.max_iter,
            polishing=settings.polish, warm_starting=True, verbose=False, check_termination=5,
            adaptive_rho_interval=25,  # fixed interval: reproducible
        )
        self.solver = None
        self.core = None
        self._resize(N_FACES)
        self.q = np.zeros(N_VAR)
        self.P = self.base_hessian()
        # upper triangle of P in CSC order (column by column, rows 0..col): the order of OSQP's Px
        self.p_rows = np.array([i for j in range(N_VAR) for i in range(j + 1)])
        self.p_cols = np.array([j for j in range(N_VAR) for i in range(j + 1)])

    def _resize(self, n_faces: int) -> None:
        """The constraint matrix for ``n_faces`` face rows (both feet): faces, ``u_z`` bounds, distribution rows."""
        self.n_faces = n_faces
        self.n_fixed = n_faces + 2 + self.n_bound  # faces, u_z bounds, force-bound rows, the extra rows: then the
        self.n_gen = self.n_fixed + self.n_extra  # distribution rows
        self.n_rows = self.n_gen + (0 if self.settings.soft else N_DIST)
        self.A = np.zeros((self.n_rows, N_VAR), order="F")  # column-major: ravel('F') is the CSC data

    def _p_data(self, P: np.ndarray) -> np.ndarray:
        return P[self.p_rows, self.p_cols]

    def setup(self, mu_s, u_min, u_max, D, faces=DEFAULT_FACES, f_max=math.inf) -> None:
        G = self.setup_face_rows(mu_s, u_min, u_max, D, faces, f_max)
        nf = G.shape[0]
        self.A[0:nf] = G
        self.A[nf, 2] = 1.0
        self.A[nf + 1, 5] = 1.0
        lower, upper = self._limits()
        if self.n_bound:  # the pattern of the axis rows: each foot's block (values per call)
            self.A[nf + 2, 0:3] = 1.0
            self.A[nf + 3, 3:6] = 1.0
        self.A[self.n_fixed : self.n_gen] = 1.0  # the extra rows: dense (values per call)
        if self.settings.soft:
            P = self.base_hessian() + self.settings.weight * D.T @ D
        else:
            self.A[self.n_gen :] = D
            P = self.P
        n_a = self.n_rows * N_VAR
        A_csc = sp.csc_matrix(
            (self.A.ravel(order="F").copy(), np.tile(np.arange(self.n_rows), N_VAR),
             np.arange(0, n_a + 1, self.n_rows)),
            shape=(self.n_rows, N_VAR),
        )
        n_p = len(self.p_rows)
        indptr = np.concatenate(([0], np.cumsum(np.arange(1, N_VAR + 1))))
        P_csc = sp.csc_matrix((self._p_data(P), self.p_rows.copy(), indptr), shape=(N_VAR, N_VAR))
        if P_csc.nnz != n_p or A_csc.nnz != n_a:  # pragma: no cover - scipy keeps explicit zeros given as data
            raise SolverError(f"OSQP set-up: the fixed sparsity pattern lost explicit zeros "
                              f"(P {P_csc.nnz}/{n_p}, A {A_csc.nnz}/{n_a} entries)")
        self.solver = osqp.OSQP()
        self.solver.setup(P_csc, self.q, A_csc, lower, upper, **self.osqp_settings)
        self.core = getattr(self.solver, "_solver", None)

    def reset_warm_start(self) -> None:
        if self.solver is not None:
            self.solver.warm_start(x=np.zeros(N_VAR), y=np.zeros(self.n_rows))

    def solve_rows(self, D, F) -> Solution:
        q = self.q
        q[0:3] = F
        q[3:6] = F
        np.negative(q, out=q)
        core = self.core
        lower = self._extra_lower()
        if self.settings.soft:
            Px = self._p_data(self.P + self.settings.weight * (D.T @ D))
            Ax = None
            if self.n_bound or self.n_extra:
                self._fill_rows()
                Ax = self.A.ravel(order="F")
            if core is not None:
                core.update_data_vec(q=q, l=lower, u=None)
                core.update_data_mat(P_x=Px, P_i=None, A_x=Ax, A_i=None)
            elif Ax is None:
                self.solver.update(q=q, Px=Px)
            else:
                self.solver.update(q=q, Px=Px, Ax=Ax, **({} if lower is None else {"l": lower}))
        else:
            self.A[self.n_gen :] = D
            self._fill_rows()
            Ax = self.A.ravel(order="F")
            if core is not None:
                core.update_data_vec(q=q, l=lower, u=None)
                core.update_data_mat(P_x=None, P_i=None, A_x=Ax, A_i=None)
            else:
                self.solver.update(q=q, Ax=Ax, **({} if lower is None else {"l": lower}))
        if core is not None:
            core.solve()
            info = core.info
            x = core.solution.x
        else:
            res = self.solver.solve(raise_error=False)
            info, x = res.info, res.x
        status_val = info.status_val
        raise_if_interrupted(info.status)  # OSQP's own handler caught a Ctrl-C during the solve ("interrupted")
        ok = status_val == OSQP_SOLVED
        if status_val == OSQP_SOLVED_INACCURATE:  # ill-conditioned (e.g. CoM next to a foot): keep if feasible
            ok = self._feasible(x)
        return Solution(ok, x, fallback.status_name(info.status), int(info.iter),
                          1e6 * (info.solve_time + info.polish_time))

    def _fill_rows(self) -> None:
        """This step's force-bound and extra rows into ``A`` (when on)."""
        if self.n_bound:
            self.A[self.n_faces + 2 : self.n_fixed] = self.bound_rows
        if self.n_extra:
            self.A[self.n_fixed : self.n_gen] = self.extra_rows

    def _extra_lower(self) -> np.ndarray | None:
        """Every row's lower bound with this step's extra rows' (``None`` without extra rows: unchanged)."""
        return self._limits()[0] if self.n_extra else None

    def _limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` of every row: faces ``>= 0``, ``u_min <= u_z <= u_max``, the axis rows ``<= f_max``,
        the distribution rows ``= 0``."""
        lower = np.zeros(self.n_rows)
        upper = np.full(self.n_rows, np.inf)
        nf = self.n_faces
        lower[nf : nf + 2] = self.u_min
        upper[nf : nf + 2] = self.u_max
        lower[nf + 2 : self.n_fixed] = -np.inf
        upper[nf + 2 : self.n_fixed] = self.f_max
        if self.n_extra:
            lower[self.n_fixed : self.n_gen] = self.extra_lower if self.extra_lower.size else -np.inf
        upper[self.n_gen :] = 0.0
        return lower, upper

    def _feasible(self, x: np.ndarray, tol_N: float = INACCURATE_TOL_N) -> bool:
        """True if ``x`` satisfies every constraint row to ``tol_N``."""
        Ax = self.A @ x
        lo, hi = self._limits()
        return bool(np.all(Ax >= lo - tol_N) and np.all(Ax <= hi + tol_N))
