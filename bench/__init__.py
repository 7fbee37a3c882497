"""grfbench's bench: scenarios, the closed loop, metrics, results and reports.

``run(scenario, enforcer="none", *, enforcer_options=None, record_observations=False, **overrides) -> Result``
(:mod:`bench.loop.run`, :mod:`bench.loop.result`), ``load_scenario`` / ``list_scenarios`` / ``Scenario``
(:mod:`bench.scenario`), ``summarize`` (:mod:`bench.analysis.metrics`).
"""

from bench.analysis.metrics import summarize
from bench.loop.result import Result
from bench.loop.run import run
from bench.scenario import Scenario, list_scenarios, load_scenario

__all__ = ["run", "Result", "load_scenario", "list_scenarios", "Scenario", "summarize"]
