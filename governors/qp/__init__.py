"""Force-distribution QP enforcer (``qp``; docs/qp_mpc.md).

Decision variables: the two stance GRF; the problem and its rows are in :mod:`governors.qp.problem`.

Layout:

* :mod:`governors.qp.problem` -- the problem: variables, rows, the settings a backend needs (every
  backend returns a :class:`governors.solution.Solution`);
* :mod:`governors.qp.backends` -- one module per backend, each a small class with ``setup`` /
  ``solve``, and the registry (guarded imports, ``ImportError`` only):

  * ``"osqp"`` (default): the ``osqp`` API directly, set up once per run with a fixed (dense)
    sparsity pattern, warm-started, only ``q`` and the values of the distribution rows (or of ``P``
    when soft) updated per call;
  * ``"daqp_direct"``, ``"quadprog_direct"``: direct calls of those dual active-set solvers (dense;
    no per-call wrapper work);
  * ``"gi_numba"``: the same hard-row problem in its 3 net-force variables, solved by a compiled
    Goldfarb-Idnani dual active set (rows, solve and force split in one numba call);
  * any solver of :mod:`qpsolvers` by its qpsolvers name (``"daqp"``, ``"quadprog"``,
    ``"clarabel"``, ...) or as ``"qpsolvers:<name>"`` (the only way to reach qpsolvers' OSQP:
    ``"qpsolvers:osqp"``);

* :mod:`governors.qp.enforcer` -- :class:`QpEnforcer`.

A solver failure (infeasible problem, iteration limit, singular support) never raises: the command
falls back to the last good acceleration of the run, else to the unconstrained PD
``a = K (x_r - x_p)``, with ``fallback=True`` and a status that says why (:mod:`governors.fallback`).
"""

from __future__ import annotations

from .backends.gi_numba import GI_MAX_ITER, GI_SINGULAR, GI_TOL_N, gi_kernel, gi_solve
from .enforcer import QpEnforcer, available_solvers
from .problem import (
    BIG_BOUND,
    INACCURATE_TOL_N,
    N_DIST,
    N_FACES,
    N_VAR,
    QpSettings,
    distribution_rows,
    face_rows,
)

__all__ = [
    "QpEnforcer", "available_solvers", "QpSettings", "face_rows", "distribution_rows", "gi_solve",
    "gi_kernel", "N_VAR", "N_FACES", "N_DIST", "BIG_BOUND", "INACCURATE_TOL_N", "GI_MAX_ITER", "GI_TOL_N",
    "GI_SINGULAR",
]
