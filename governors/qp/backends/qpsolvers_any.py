"""Any solver of :mod:`qpsolvers`, by its qpsolvers name: dense (or CSC) matrices built per call."""

from __future__ import annotations

import numpy as np
import qpsolvers
import scipy.sparse as sp

from ... import fallback
from ...base import raise_if_interrupted
from ...solution import Solution
from ..problem import QpSettings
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
        self.x_prev = None
        self.sparse = solver in qpsolvers.sparse_solvers and solver not in qpsolvers.dense_solvers
        self.kwargs = dict(OSQP_OPTIONS) if solver == "osqp" else {}

    def reset_warm_start(self) -> None:
        self.x_prev = None

    def solve_rows(self, D, F) -> Solution:
        """:meth:`RowsBackend.dense_problem` of these rows through ``qpsolvers.solve_problem`` (the exported
        problem of ``grfbench export-qp`` is this one)."""
        P, q, G, h, A, b, lb, ub = self.dense_problem(D, F).arrays()
        if self.sparse:  # hand sparse backends CSC matrices (else qpsolvers converts and warns)
            P, G = sp.csc_matrix(P), sp.csc_matrix(G)
            A = None if A is None else sp.csc_matrix(A)
        problem = qpsolvers.Problem(P, q, G, h, A, b, lb, ub)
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
