"""What an MPC backend is: ``build`` once per ``K``, ``solve`` once per re-plan, an ``Solution`` back."""

from __future__ import annotations

import numpy as np

from ...base import Observation
from ...solution import Solution
from ..problem import MpcModel


class MpcBackend:
    """Base of the MPC backends.

    Parameters
    ----------
    horizon : int
        Stages ``N``.
    """

    name = ""
    """The backend's name in :func:`governors.mpc.available_solvers`."""

    def __init__(self, horizon: int) -> None:
        self.horizon = horizon

    def build(self, model: MpcModel) -> None:
        """Build the solver for this model and these weights (once per distinct ``K``)."""
        raise NotImplementedError

    def solve(self, obs: Observation, J: np.ndarray, d: np.ndarray, plan: np.ndarray | None,
              plan_duals: np.ndarray, shift: int) -> Solution:
        """Plan from this observation under the stage rows ``J`` (N, 10, 3), ``d`` (N, 10).

        ``plan`` (N, 3) and ``plan_duals`` (10N,) are the last good plan and its row multipliers,
        ``shift`` the whole stages elapsed since it was made (a warm start for the backends that take
        one); ``plan`` is None at the start of a run.
        """
        raise NotImplementedError
