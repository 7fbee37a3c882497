"""Planning a map: a grid too large for the planning time or the memory is refused before any cell is built."""

from __future__ import annotations

import time

import pytest

from bench.loop.enforcers import EnforcerSpec
from bench.runs import robust
from bench.runs.robust import plan as plan_module
from bench.scenario import load_scenario
from plant.exceptions import InputError

RANDOM = {"randomize.com_offset_m": [0.0, 0.03, 0.0]}


def _values(start: float, stop: float, n: int) -> str:
    """``n`` comma-separated values from ``start`` to ``stop``."""
    return ",".join(f"{start + (stop - start) * i / (n - 1):.6f}" for i in range(n))


class _Counting:
    """A scenario whose ``with_overrides`` counts the scenarios built (cells, values) and stops at ``limit``."""

    def __init__(self, scenario, limit: int):
        self._scenario, self.built, self.limit = scenario, 0, limit

    def __getattr__(self, name):
        return getattr(self._scenario, name)

    def with_overrides(self, overrides):
        self.built += 1
        if self.built > self.limit:
            raise RuntimeError(f"built {self.built} scenarios before refusing the map")
        return self._scenario.with_overrides(overrides)


def _plan(scenario, vary, trials=1, enforcers=("none",)):
    return robust.make_plan(scenario=scenario, scenario_arg="short", overrides=RANDOM, vary=vary,
                            enforcers=[EnforcerSpec(e, e) for e in enforcers], trials=trials)


def test_a_million_cells_are_refused_before_any_scenario_is_built():
    counting = _Counting(load_scenario("short").with_overrides(RANDOM), limit=0)
    vary = [f"ground.mu_s={_values(0.3, 0.9, 1000)}", f"target.speed_mps={_values(0.1, 0.5, 1000)}"]
    start = time.perf_counter()
    with pytest.raises(InputError, match=r"^--vary = .*at most 100000 cells in all \(this grid has 1000000\)"):
        _plan(counting, vary)
    assert counting.built == 0 and time.perf_counter() - start < 1.0


def test_the_cell_cap_counts_the_product_of_the_axes_and_is_inclusive(monkeypatch):
    monkeypatch.setattr(plan_module, "MAX_CELLS", 6, raising=False)
    scenario = load_scenario("short").with_overrides(RANDOM)
    assert len(_plan(scenario, ["ground.mu_s=0.4,0.5", "target.speed_mps=0.2,0.3,0.4"]).cells) == 6
    with pytest.raises(InputError, match=r"--vary = 'ground.mu_s \(1 values\) x .*this grid has 7"):
        _plan(scenario, ["ground.mu_s=0.4", f"target.speed_mps={_values(0.2, 0.4, 7)}"])


def test_a_map_that_would_not_fit_in_memory_is_refused_naming_the_estimate(monkeypatch):
    monkeypatch.setattr(plan_module, "available_memory_bytes", lambda: 50_000_000, raising=False)
    counting = _Counting(load_scenario("short").with_overrides(RANDOM), limit=2)  # the two values, no cell
    with pytest.raises(InputError, match=r"^--trials = 5000 .*fits in the 0\.05 GB of memory available: 2 cells x "):
        _plan(counting, ["ground.mu_s=0.4,0.5"], trials=5000, enforcers=("none", "erg"))
    assert counting.built == 2
    plan = _plan(load_scenario("short").with_overrides(RANDOM), ["ground.mu_s=0.4,0.5"], trials=10)
    assert len(plan.trials) == 20  # a small map still plans under the same memory
