"""The no-enforcement baseline: ``a = K (x_r - x_p)`` (paper eq. 8)."""

from __future__ import annotations

from .base import Command, Observation


class NoEnforcer:
    """Pass-through: applies the target reference unchanged."""

    name = "none"

    def reset(self, obs: Observation) -> None:
        """Nothing to reset."""

    def command(self, obs: Observation) -> Command:
        """Return ``a = K (x_r - x_p)``."""
        return Command(a=obs.K @ (obs.x_r - obs.x_p), x_w=obs.x_r)
