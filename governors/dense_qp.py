"""One step's optimisation problem as dense matrices in the qpsolvers form (what ``grfbench export-qp`` writes).

.. code-block:: text

    minimise    1/2 x' P x + q' x
    subject to  G x <= h,   A x = b,   lb <= x <= ub

The QP and the MPC enforcers return it from ``qp_problem(obs)``, built by the same code their backends solve
from (:meth:`governors.qp.backends.base.RowsBackend.dense_problem`, :meth:`governors.mpc.MpcEnforcer.qp_problem`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DenseQp:
    """A quadratic program in the qpsolvers form, every matrix dense float64 (absent parts None).

    Attributes
    ----------
    P : ndarray (n, n)
        Hessian of the cost.
    q : ndarray (n,)
        Linear term of the cost.
    G, h : ndarray (m, n), (m,) or None
        Inequality rows ``G x <= h``.
    A, b : ndarray (p, n), (p,) or None
        Equality rows ``A x = b``.
    lb, ub : ndarray (n,) or None
        Bounds on ``x`` (``-inf`` / ``inf`` where a variable has none).
    """

    P: np.ndarray
    q: np.ndarray
    G: np.ndarray | None
    h: np.ndarray | None
    A: np.ndarray | None
    b: np.ndarray | None
    lb: np.ndarray | None
    ub: np.ndarray | None

    @property
    def n_variables(self) -> int:
        """The number of decision variables ``n``."""
        return int(self.q.shape[0])

    def arrays(self) -> tuple[np.ndarray | None, ...]:
        """``(P, q, G, h, A, b, lb, ub)``: the order of ``qpsolvers.Problem``'s arguments."""
        return (self.P, self.q, self.G, self.h, self.A, self.b, self.lb, self.ub)
