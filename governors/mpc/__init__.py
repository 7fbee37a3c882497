"""CasADi MPC enforcer on the TIP point-mass model (``mpc``; docs/qp_mpc.md).

Layout:

* :mod:`governors.mpc.problem` -- the model (double integrator), the weights derived from ``K``, the
  terminal cost, the condensed cost (every backend returns a :class:`governors.solution.Solution`);
* :mod:`governors.mpc.stages` -- where the stages stand (CoM prediction, the schedule's feet) and
  their TIP rows, readable references and compiled twins;
* :mod:`governors.mpc.backends` -- one module per backend (each a small class with ``build`` /
  ``solve``) and the registry (guarded imports, ``ImportError`` only): the CasADi plugins
  (``qpsol``: ``osqp``, ``qpoases``, ``daqp``, ``proxqp``, ``highs``; ``nlpsol``: ``ipopt``) and
  ``gi_numba`` (the condensed QP by a compiled dual active-set method, no CasADi);
* :mod:`governors.mpc.enforcer` -- :class:`MpcEnforcer`.

The problem, as solved (condensed: the decision variables are the inputs ``a_0..a_{N-1}``, 3N):

.. code-block:: text

    minimise   sum_{k=1}^{N-1} |x_k - r_k|_Q^2 + |x_N - r_N|_P^2 + sum_{k=0}^{N-1} |a_k|_R^2
    s.t.       J_a(k) a_k + d_a(k) >= 0,   k = 0..N-1    (the TIP rows of governors.tip, 10 per stage)

A solver failure never raises: the command falls back to the previous plan's input for the
current time while it lasts, else the last good acceleration, else the PD ``K (x_r - x_p)``,
with ``fallback=True`` and a status that says why (:mod:`governors.fallback`).
"""

from __future__ import annotations

from .backends.gi_numba import GI_MAX_ITER, GI_TOL_N, gi_gradient
from .backends.gi_numba import NAME as COMPILED

# (the CasADi backend is imported by the registry only, guarded: without CasADi, gi_numba remains)
from .enforcer import MAX_HORIZON, MpcEnforcer, available_solvers, check_horizon
from .problem import MpcModel, condensed_cost, double_integrator, riccati_cost_to_go, weights_from_gains
from .stages import (
    all_finite,
    grf_fast,
    stage_geometry_fast,
    stage_geometry_reference,
    stage_rows_fast,
    stage_rows_reference,
)

__all__ = [
    "MpcEnforcer", "available_solvers", "MAX_HORIZON", "check_horizon", "MpcModel", "double_integrator",
    "weights_from_gains",
    "riccati_cost_to_go", "condensed_cost", "stage_rows_reference", "stage_rows_fast", "stage_geometry_reference",
    "stage_geometry_fast", "grf_fast", "all_finite", "gi_gradient", "COMPILED", "GI_MAX_ITER", "GI_TOL_N",
]
