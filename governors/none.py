"""The no-enforcement baseline: ``a = K (x_r - x_p)`` (paper eq. 8)."""

from __future__ import annotations

import math

import numpy as np

from . import validate
from .base import Command, Observation


class NoEnforcer:
    """Pass-through: applies the target reference unchanged."""

    name = "none"
    reads_support = False
    """It never reads the stance feet, so a degenerate support is nothing it must flag (:mod:`bench.contract`)."""

    def reset(self, obs: Observation) -> None:
        """Nothing to reset."""

    def command(self, obs: Observation) -> Command:
        """Return ``a = K (x_r - x_p)``.

        An invalid or non-finite observation (:mod:`governors.validate`) or a non-finite result gives
        ``a = 0`` with ``fallback=True`` and a status naming the problem, never NaN reported as ``ok``.
        """
        try:
            # cheap checks only (this is the timing baseline): a wrong shape either raises in the product or
            # gives a of another shape; a NaN/inf anywhere in x_p, x_r or K reaches a (0 * inf is NaN too)
            a = obs.K @ (obs.x_r - obs.x_p)
            if (a.shape == (3,) and math.isfinite(a[0] + a[1] + a[2]) and obs.x_r.shape == (6,)
                    and obs.stance_feet.shape == (2, 3) and obs.mass > 0.0 and obs.mu_s > 0.0 and obs.u_min >= 0.0):
                return Command(a=a, x_w=obs.x_r)
        except Exception:  # noqa: BLE001 - wrong types or shapes: diagnosed below
            pass
        status = validate.problem(obs, dt=False) or "non_finite_result"
        return Command(a=np.zeros(3), status=f"{status}; fallback: zero acceleration", fallback=True)
