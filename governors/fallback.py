"""What the optimization enforcers (QP and MPC) report when a solve fails, and what they apply then.

One policy for both (docs/qp_mpc.md, "Failure and fallback"):

* **status names**: lower-case with underscores (:func:`status_name`); the few the enforcers produce
  themselves are the constants below; a solver's own status is passed through normalised; DAQP's
  integer exit flags are named by :data:`DAQP_EXITFLAGS`, the compiled dual active set's codes by
  :data:`GI_STATUS_NAMES`;
* **the fallback chain** (:data:`FALLBACK_CHAIN`, :func:`fallback_acceleration`): the first that
  applies of the previous plan's input for the current time (the MPC only), the last good command of
  the run, the unconstrained PD ``K (x_r - x_p)`` (only from a valid observation, and only if
  finite), zero acceleration. The command is flagged (``fallback=True``) and its status is
  ``"<why the solve failed>; fallback: <which step of the chain>"`` (:func:`fallback_status`).

A solver failure never raises inside a run; a Ctrl-C that a solver caught does
(:func:`governors.base.raise_if_interrupted`).
"""

from __future__ import annotations

import numpy as np

from .active_set import GI_INFEASIBLE, GI_MAX_ITER_REACHED, GI_OK
from .base import Observation

SOLVED = "solved"
PRIMAL_INFEASIBLE = "primal_infeasible"
MAX_ITER_REACHED = "maximum_iterations_reached"
SINGULAR_SUPPORT = "singular_support"
NON_FINITE_INPUT = "non_finite_input"
NON_FINITE_SOLUTION = "non_finite_solution"
NOT_FOUND = "not_found"
INFEASIBLE_ROWS = "infeasible_rows"
"""The enabled rows admit no force at some stance foot (the force bound below the least axial force the unilateral
row leaves, :func:`governors.tip.bound_conflict`): every enforcer falls back without solving."""

DAQP_EXITFLAGS: dict[int, str] = {
    1: SOLVED,
    2: "soft_optimal",
    -1: PRIMAL_INFEASIBLE,
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration_limit",
    -5: "nonconvex",
    -6: "initial_active_set_overdetermined",
}
"""DAQP's exit flags (``daqp.solve`` and CasADi's daqp plugin report the bare integer); >= 1 is a solution."""

GI_STATUS_NAMES: dict[int, str] = {
    GI_OK: SOLVED, GI_MAX_ITER_REACHED: MAX_ITER_REACHED, GI_INFEASIBLE: PRIMAL_INFEASIBLE}
"""Status codes of :func:`governors.active_set.dual_active_set` (the ``gi_numba`` backends)."""

PREVIOUS_PLAN = "previous plan"
LAST_GOOD = "last good command"
UNCONSTRAINED_PD = "unconstrained PD"
ZERO = "zero acceleration"
FALLBACK_CHAIN = (PREVIOUS_PLAN, LAST_GOOD, UNCONSTRAINED_PD, ZERO)
"""The fallbacks in the order they are tried."""


def status_name(text: object) -> str:
    """A solver's status as a name: ``"Solved Inaccurate"`` -> ``"solved_inaccurate"``."""
    return str(text).strip().lower().replace(" ", "_")


def daqp_status(exitflag: int) -> str:
    """The name of a DAQP exit flag (``exitflag_<n>`` for one the table does not know)."""
    return DAQP_EXITFLAGS.get(int(exitflag), f"exitflag_{int(exitflag)}")


def gi_status(code: int) -> str:
    """The name of a :mod:`governors.active_set` status code (``code_<n>`` for an unknown one)."""
    return GI_STATUS_NAMES.get(code, f"code_{code}")


def fallback_status(status: str, why: str) -> str:
    """The status of a fallback command: why the solve failed, then which fallback was applied."""
    return f"{status}; fallback: {why}"


def fallback_acceleration(obs: Observation, valid: bool, last_a: np.ndarray | None,
                          plan_a: np.ndarray | None = None) -> tuple[np.ndarray, str]:
    """The acceleration to apply after a failed solve, and which step of :data:`FALLBACK_CHAIN` gave it.

    Parameters
    ----------
    obs : Observation
        This step's observation.
    valid : bool
        Whether ``obs`` passed :mod:`governors.validate` (the PD is computed only from a valid one).
    last_a : ndarray (3,) or None
        The last good command of the run [m/s^2] (copied), None before the first.
    plan_a : ndarray (3,) or None
        The previous plan's input for the current time [m/s^2] (the MPC), None where there is none.

    Returns
    -------
    a : ndarray (3,)
        The fallback acceleration [m/s^2] (a fresh array, always finite).
    why : str
        The step of the chain that gave it.
    """
    if plan_a is not None:
        return plan_a, PREVIOUS_PLAN
    if last_a is not None:
        return last_a.copy(), LAST_GOOD
    if valid:
        with np.errstate(over="ignore", invalid="ignore"):  # finite inputs can still overflow: checked below
            a = obs.K @ (obs.x_r - obs.x_p)
        if np.isfinite(a).all():
            return a, UNCONSTRAINED_PD
    return np.zeros(3), ZERO
