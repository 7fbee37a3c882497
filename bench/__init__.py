"""grfbench's bench: scenarios, the closed loop, metrics, results and reports.

``run(scenario, enforcer="none", *, enforcer_options=None, record_observations=False, **overrides) -> Result``
(:mod:`bench.harness`), ``load_scenario`` / ``list_scenarios`` / ``Scenario`` (:mod:`bench.scenario`),
``summarize`` (:mod:`bench.metrics`).
"""

from .harness import Result, run
from . import plant_backends  # noqa: F401 - registers the MuJoCo plant behind the harness's seam
from .metrics import summarize
from .scenario import Scenario, list_scenarios, load_scenario

__all__ = ["run", "Result", "load_scenario", "list_scenarios", "Scenario", "summarize"]
