"""Return codes of the compiled whole-step kernels of the QP and the MPC (``governors/qp/step_fast.py``,
``governors/mpc/step_fast.py``): what a compiled control loop gets back instead of a ``Command``'s status."""

from __future__ import annotations

STEP_OK = 0
STEP_INVALID_INPUT = 1
STEP_NON_FINITE_INPUT = 2
STEP_SINGULAR_SUPPORT = 3
STEP_MAX_ITER = 4
STEP_INFEASIBLE = 5
STEP_NON_FINITE_SOLUTION = 6
STEP_NAMES = ("ok", "invalid_input", "non_finite_input", "singular_support", "max_iter_reached", "infeasible",
              "non_finite_solution")
"""The codes' names, indexed by code (every code but :data:`STEP_OK` is a step whose enforcer falls back)."""
