"""The no-enforcement baseline: ``a = K (x_r - x_p)`` (paper eq. 8)."""

from __future__ import annotations

import numpy as np

from . import validate
from .base import Command, Observation


class NoEnforcer:
    """Pass-through: applies the target reference unchanged."""

    name = "none"

    def reset(self, obs: Observation) -> None:
        """Nothing to reset."""

    def command(self, obs: Observation) -> Command:
        """Return ``a = K (x_r - x_p)``.

        An invalid or non-finite observation (:mod:`governors.validate`) or a non-finite result gives
        ``a = 0`` with ``fallback=True`` and a status naming the problem, never NaN reported as ``ok``.
        """
        if validate.fast_code(obs, 1.0) == validate.OK:
            a = obs.K @ (obs.x_r - obs.x_p)
            if np.isfinite(a).all():
                return Command(a=a, x_w=obs.x_r)
            status = "non_finite_result"
        else:
            status = validate.problem(obs, dt=False) or f"{validate.INVALID_STATUS}: argument types"
        return Command(a=np.zeros(3), status=f"{status}; fallback: zero acceleration", fallback=True)
