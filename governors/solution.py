"""What a solver backend of the QP or the MPC returns from one ``solve`` (like qpsolvers' ``Solution``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(slots=True)
class Solution:
    """One solve's result.

    Attributes
    ----------
    found : bool
        A usable solution: the solver succeeded and the result is finite.
    x : ndarray or None
        The decision variables (None when not found): the QP's stacked GRF ``[u_1; u_2]`` (6,) [N], the
        MPC's planned inputs ``a_0..a_{N-1}`` (3N,) [m/s^2] (a backend's own array: copy what you keep).
    status : str
        The solver's status (:func:`governors.fallback.status_name`), or why nothing usable was found.
    iterations : int
        Solver iterations as reported (0 where not reported; a CasADi plugin may report a negative count).
    solver_time_us : float
        Time inside the solver as the solver reports it [us]; NaN where not reported.
    a : ndarray (3,) or None
        The QP's commanded body acceleration ``(u_1 + u_2) / m + g`` [m/s^2].
    duals : ndarray or None
        The MPC's row multipliers (10N,), the next call's warm start (None where the backend has none).
    """

    found: bool
    x: np.ndarray | None
    status: str
    iterations: int = 0
    solver_time_us: float = math.nan
    a: np.ndarray | None = None
    duals: np.ndarray | None = None
