"""Any solver of :mod:`qpsolvers`, by its qpsolvers name: dense (or CSC) matrices built per call."""

from __future__ import annotations

import math

import numpy as np
import qpsolvers
import scipy.sparse as sp

from ... import fallback
from ...base import raise_if_interrupted
from ...solution import Solution
from ...tip import DEFAULT_FACES
from ..problem import N_DIST, N_FACES, N_VAR, QpSettings, face_rows
from .base import RowsBackend

PREFIX = "qpsolvers:"
"""``qpsolvers:<name>`` names qpsolvers' backend ``<name>`` explicitly (the only way to its OSQP)."""

OSQP_OPTIONS = dict(eps_abs=1e-7, eps_rel=1e-7, polish=True)
"""qpsolvers passes a solver's own defaults; OSQP's (1e-3) are too loose for a 1e-4 N comparison."""


def solver_names() -> list[str]:
    """The qpsolvers backends installed here (sorted)."""
    return sorted(qpsolvers.available_solvers)


class QpsolversBackend(RowsBackend):
    """``qpsolvers.solve_problem`` with the solver ``solver``; the previous solution as ``initvals``.

    Parameters
    ----------
    settings : QpSettings
        The enforcer's options.
    solver : str
        A qpsolvers backend name (one of :func:`solver_names`).
    """

    def __init__(self, settings: QpSettings, solver: str) -> None:
        super().__init__(settings)
        self.solver = solver
        self.name = PREFIX + solver
        self.G = None
        self.h = np.zeros(N_FACES)
        self.lb = np.full(N_VAR, -np.inf)
        self.ub = np.full(N_VAR, np.inf)
        self.P0 = self.base_hessian()
        self.x_prev = None
        self.sparse = solver in qpsolvers.sparse_solvers and solver not in qpsolvers.dense_solvers
        self.kwargs = dict(OSQP_OPTIONS) if solver == "osqp" else {}

    def setup(self, mu_s, u_min, u_max, D, faces=DEFAULT_FACES, f_max=math.inf) -> None:
        super().setup(mu_s, u_min, u_max, D, faces, f_max)
        self.G = -face_rows(mu_s, self.faces)
        self.h = np.zeros(self.G.shape[0])
        if self.n_bound:  # the axis rows n_i . u_i <= f_max last (values per call)
            self.G = np.vstack((self.G, np.zeros((2, N_VAR))))
            self.h = np.concatenate((self.h, [f_max, f_max]))
        self._k_bound = self.G.shape[0] - self.n_bound
        if self.n_extra:  # the extra rows -W u <= -lower after them (values per call)
            self.G = np.vstack((self.G, np.zeros((self.n_extra, N_VAR))))
            self.h = np.concatenate((self.h, np.zeros(self.n_extra)))
        self.lb[[2, 5]] = u_min
        self.ub[[2, 5]] = u_max

    def reset_warm_start(self) -> None:
        self.x_prev = None

    def solve_rows(self, D, F) -> Solution:
        soft = self.settings.soft
        q = -np.concatenate((F, F))
        P = self.P0 + self.settings.weight * (D.T @ D) if soft else self.P0
        G, A = self.G, (None if soft else D.copy())
        k = self._k_bound
        if self.n_bound:
            G[k : k + 2] = self.bound_rows
        if self.n_extra:
            G[k + self.n_bound :] = -self.extra_rows
            self.h[k + self.n_bound :] = -self.extra_lower
        if self.sparse:  # hand sparse backends CSC matrices (else qpsolvers converts and warns)
            P, G = sp.csc_matrix(P), sp.csc_matrix(G)
            A = None if A is None else sp.csc_matrix(A)
        b = None if A is None else np.zeros(N_DIST)
        problem = qpsolvers.Problem(P, q, G, self.h, A, b, self.lb, self.ub)
        try:
            sol = qpsolvers.solve_problem(problem, solver=self.solver, initvals=self.x_prev, **self.kwargs)
        except Exception as err:  # noqa: BLE001 - a backend's own error type: reported, never raised in the loop
            return Solution(False, None, fallback.status_name(type(err).__name__))
        info = (getattr(sol, "extras", None) or {}).get("info")
        if info is not None:  # qpsolvers' OSQP: its Ctrl-C handler turns an interrupt into a status
            raise_if_interrupted(getattr(info, "status", ""))
        if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
            return Solution(False, None, fallback.NOT_FOUND)
        self.x_prev = sol.x
        return Solution(True, sol.x, fallback.SOLVED)
