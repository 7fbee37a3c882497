"""Enforcers from outside the registry, for the plugin and contract-check tests: fake entry points, a good
``none``-like enforcer, and deliberately broken enforcers, one per way of breaking the contract
(bench/contract/checks.py must catch each)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace

import numpy as np

import governors.plugins
from governors.base import Command
from governors.none import NoEnforcer

EXAMPLE_DIR = "examples/enforcer_plugin"
"""The worked example package, relative to the checkout (its module ``grfbench_clip``)."""


@dataclass(frozen=True)
class FakeDistribution:
    """The two things discovery reads of an ``importlib.metadata.Distribution``."""

    name: str = "fake-enforcers"
    version: str = "1.2.3"
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.metadata.setdefault("Name", self.name)


@dataclass(frozen=True)
class FakeEntryPoint:
    """What discovery reads of an ``importlib.metadata.EntryPoint``: ``name``, ``value`` (``module:Class``),
    ``dist``."""

    name: str
    value: str
    dist: FakeDistribution = field(default_factory=FakeDistribution)


def install_fake_plugins(monkeypatch, points: dict[str, str], distribution: str = "fake-enforcers") -> None:
    """Make discovery see entry points ``name -> "module:Class"`` of one fake distribution (this test only)."""
    dist = FakeDistribution(distribution)
    found = [FakeEntryPoint(name, value, dist) for name, value in points.items()]
    monkeypatch.setattr(governors.plugins, "entry_points", lambda: list(found))


class PassThrough(NoEnforcer):
    """A good enforcer that is not registered: ``none`` under another name."""

    name = "passthrough"


class ReturnsNaN(NoEnforcer):
    """Breaks "finite acceleration": NaN from step 10 on."""

    name = "returns_nan"

    def reset(self, obs) -> None:
        self.steps = 0

    def command(self, obs):
        self.steps += 1
        command = super().command(obs)
        return replace(command, a=np.full(3, np.nan)) if self.steps > 10 else command


class Raises(NoEnforcer):
    """Breaks every check that runs it: raises on every command."""

    name = "raises"

    def command(self, obs):
        raise RuntimeError("injected failure")


class WrongShape(NoEnforcer):
    """Breaks "finite acceleration": ``a`` of shape (2,)."""

    name = "wrong_shape"

    def command(self, obs):
        return replace(super().command(obs), a=np.zeros(2))


class BadStatus(NoEnforcer):
    """Breaks "status and fallback": an int status and a numpy bool fallback."""

    name = "bad_status"

    def command(self, obs):
        return replace(super().command(obs), status=0, fallback=np.bool_(False))


class NotDeterministic(NoEnforcer):
    """Breaks "determinism": each instance adds its own serial number to ``a``."""

    name = "not_deterministic"
    _serials = itertools.count()

    def __init__(self) -> None:
        self.offset = float(next(self._serials))

    def command(self, obs):
        command = super().command(obs)
        return replace(command, a=command.a + self.offset) if not command.fallback else command


class IgnoresReset(NoEnforcer):
    """Breaks "reset": a filter state (here a drift of 1e-6 m/s^2 per command of its life) that reset keeps."""

    name = "ignores_reset"

    def __init__(self) -> None:
        self.calls = 0

    def command(self, obs):
        self.calls += 1
        command = super().command(obs)
        return replace(command, a=command.a + 1e-6 * self.calls) if not command.fallback else command


class ClaimsButViolates(NoEnforcer):
    """Breaks "model constraint": claims the rows, applies the unconstrained target."""

    name = "claims_but_violates"
    enforces_model_constraint = True


class IgnoresSupport(NoEnforcer):
    """Breaks "coincident feet": says it reads the support, never flags a degenerate one."""

    name = "ignores_support"
    reads_support = True


class UnflaggedHostile(NoEnforcer):
    """Breaks "hostile observations": a zero acceleration marked ``ok`` instead of a flagged fallback."""

    name = "unflagged_hostile"

    def command(self, obs):
        command = super().command(obs)
        return Command(a=np.zeros(3)) if command.fallback else command


class FailsToBuild:
    """Breaks "builds": its constructor raises."""

    name = "fails_to_build"

    def __init__(self) -> None:
        raise RuntimeError("cannot build")

    def reset(self, obs) -> None:
        """Never reached."""

    def command(self, obs):
        """Never reached."""


BROKEN = {
    ReturnsNaN: "finite acceleration",
    WrongShape: "finite acceleration",
    BadStatus: "status and fallback",
    NotDeterministic: "determinism",
    IgnoresReset: "reset",
    ClaimsButViolates: "model constraint",
    IgnoresSupport: "coincident feet",
    UnflaggedHostile: "hostile observations",
    FailsToBuild: "builds",
}
"""Each broken enforcer and the check that must fail on it."""


@dataclass(frozen=True)
class DrivenResult:
    """What :func:`drive_briefly` returns: the two fields a robustness trial reads."""

    summary: dict
    wall_time_s: float


def drive_briefly(scenario, enforcer) -> DrivenResult:
    """A robustness-map runner that costs milliseconds and can run in a worker process (module level, picklable):
    the enforcer commanded over 20 synthetic observations; ``fell`` when any command is a fallback."""
    import math

    from bench.analysis.metrics import SUMMARY_KEYS
    from bench.timing.replay import synthetic_observations

    observations = synthetic_observations(20, mu_s=float(scenario.ground.mu_s))
    enforcer.reset(observations[0])
    fallbacks = sum(bool(enforcer.command(obs).fallback) for obs in observations)
    summary = {key: math.nan for key in SUMMARY_KEYS}
    summary.update(fell=fallbacks > 0, fell_reason="", sliding_distance_m=0.0, friction_limit_steps=0,
                   model_violation_steps=0, speed_rmse_mps=0.0, compute_median_us=1.0)
    return DrivenResult(summary, 0.001)
