"""A fake harness for the CLI's tests: a scenario, a run and a loader that cost milliseconds, and the check of
a one-line error. The ``fake`` fixture (tests/conftest.py) substitutes them for ``bench.runs.compare.harness``."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import pandas as pd

from bench.store.summary import METRIC_NAMES
from bench.timing.replay import synthetic_observations
from plant.exceptions import ScenarioError, UnknownNameError
from tests.support.logs import synthetic_log


@dataclass(frozen=True)
class FakeGround:
    mu_s: float = 0.2


@dataclass(frozen=True)
class FakeScenario:
    name: str = "fake"
    ground: FakeGround = field(default_factory=FakeGround)
    n_steps: int = 4

    def with_overrides(self, overrides):
        out = self
        for key, value in dict(overrides).items():
            if key == "ground.mu_s":
                out = replace(out, ground=FakeGround(float(value)))
            elif key == "run.n_steps":
                out = replace(out, n_steps=int(value))
            else:
                raise ScenarioError("fake.toml (override)", key, value,
                                    "a dotted key, one of: ground.mu_s, run.n_steps")
        return out

    def to_toml_text(self):
        return f'[scenario]\nname = "{self.name}"\n\n[ground]\nmu_s = {self.ground.mu_s}\n'


@dataclass(frozen=True)
class FakeResult:
    log: pd.DataFrame
    summary: dict
    scenario: FakeScenario
    enforcer_name: str
    observations: list | None
    wall_time_s: float


FAILING: set[str] = set()
CALLS: list[tuple[str, float]] = []


def fake_load(name):
    if name not in ("fake", "short"):
        raise UnknownNameError("scenario", name, ["fake", "short"])
    return FakeScenario(name=name)


def fake_run(scenario, enforcer, *, record_observations=False, **_):
    """Drive the enforcer over a synthetic sequence; the summary depends on mu_s so a sweep has a trend."""
    CALLS.append((enforcer.name, scenario.ground.mu_s))
    if enforcer.name in FAILING:
        raise RuntimeError(f"{enforcer.name} blew up (injected)")
    obs = synthetic_observations(120, mu_s=scenario.ground.mu_s)
    enforcer.reset(obs[0])
    for o in obs:
        enforcer.command(o)
    mu = scenario.ground.mu_s
    summary = {name: 0.0 for name in METRIC_NAMES}
    summary.update(fell=mu < 0.15, actual_violation_max_N=max(0.0, 0.4 - mu), speed_rmse_mps=0.1 / mu, fallbacks=0)
    return FakeResult(synthetic_log(300, mu_s=mu), summary, scenario, enforcer.name,
                      obs if record_observations else None, 0.01)


def one_error_line(capsys, *needles):
    """The one line a failed command printed on stderr (``grfbench: error: ...``, no traceback), holding
    every needle."""
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    assert err.startswith("grfbench: error:"), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, err
    return err
