"""``gi_numba``: the condensed MPC by the compiled dual active set of :mod:`governors.active_set` (no CasADi).

The condensed cost ``1/2 w'Hw + f'w`` (:func:`governors.mpc.problem.condensed_cost`) is formed once
per build in NumPy, ``H^-1`` precomputed; per call two compiled calls: the linear term
(:func:`gi_gradient`) and :func:`governors.active_set.dual_active_set` on the stage rows. It starts
from the unconstrained optimum each call (no warm start: a dual method needs a dual-feasible start).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from plant.exceptions import InputError

from ... import fallback
from ...active_set import GI_OK, dual_active_set
from ...base import Observation
from ...solution import Solution
from ..problem import MpcModel, condensed_problem
from ..stages import all_finite
from .base import MpcBackend

NAME = "gi_numba"
GI_MAX_ITER = 200
"""Iteration limit of the dual active set."""
GI_TOL_N = 1e-9
"""Row violation below which a row counts as satisfied [N]."""


@nb.njit(cache=True, nogil=True)
def gi_gradient(F0, F1, F2, x_p, x_r, x_r_rate, f):  # pragma: no cover - compiled
    """Linear term ``f = F0 x_p - F1 x_r - F2 x_r_rate`` of the condensed cost."""
    for i in range(f.shape[0]):
        acc = 0.0
        for j in range(6):
            acc += F0[i, j] * x_p[j] - F1[i, j] * x_r[j] - F2[i, j] * x_r_rate[j]
        f[i] = acc


class GiNumbaBackend(MpcBackend):
    """The condensed QP by the compiled dual active set (``solver_options`` and ``call_mode`` do not apply).

    Raises
    ------
    InputError
        If ``solver_options`` is not empty (no CasADi plugin to pass them to).
    """

    name = NAME

    def __init__(self, horizon: int, solver: str = NAME, solver_options: dict | None = None,
                 call_mode: str = "buffer") -> None:
        if solver_options:
            raise InputError("MpcEnforcer.solver_options", solver_options,
                             "None or {} with solver 'gi_numba' (no CasADi plugin to pass them to)")
        super().__init__(horizon)
        N = horizon
        self._w = np.zeros(3 * N)
        self._f = np.zeros(3 * N)
        self._iters = np.zeros(1, dtype=np.int64)
        self._Hi = None
        self._F = None

    def build(self, model: MpcModel) -> None:
        """Condensed matrices once, the kernels compiled now (not in the first timed call)."""
        N = self.horizon
        Hi, F0, F1, F2 = condensed_problem(model)
        self._Hi = Hi
        self._F = (F0, F1, F2)
        J = np.zeros((N, model.n_rows, 3))
        d = np.zeros((N, model.n_rows))
        gi_gradient(*self._F, np.zeros(6), np.zeros(6), np.zeros(6), self._f)
        dual_active_set(self._Hi, self._f, J, d, self._w, GI_TOL_N, GI_MAX_ITER, self._iters)

    def solve(self, obs: Observation, J: np.ndarray, d: np.ndarray, plan: np.ndarray | None,
              plan_duals: np.ndarray, shift: int) -> Solution:
        f = self._f
        F0, F1, F2 = self._F
        gi_gradient(F0, F1, F2, obs.x_p, obs.x_r, obs.x_r_rate, f)
        if not all_finite(f, d.reshape(-1)):
            return Solution(False, None, fallback.NON_FINITE_INPUT)
        code = dual_active_set(self._Hi, f, J, d, self._w, GI_TOL_N, GI_MAX_ITER, self._iters)
        iters = int(self._iters[0])
        if code != GI_OK:
            return Solution(False, None, fallback.gi_status(code), iters)
        if not np.isfinite(self._w).all():
            return Solution(False, None, fallback.NON_FINITE_SOLUTION, iters)
        return Solution(True, self._w, "ok", iters)
