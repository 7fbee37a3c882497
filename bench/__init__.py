"""grfbench's bench: scenarios, the closed loop, metrics, results and reports.

``run(scenario, enforcer="none", *, enforcer_options=None, record_observations=False, **overrides) -> Result``
(:mod:`bench.loop.run`), ``load_scenario`` / ``list_scenarios`` / ``Scenario`` (:mod:`bench.scenario`),
``summarize`` (:mod:`bench.analysis.metrics`).
"""

from bench.analysis.metrics import summarize
from bench.loop import mujoco as plant_backends  # noqa: F401 - registers the MuJoCo plant behind the harness's seam
from bench.loop.run import Result, run
from bench.scenario import Scenario, list_scenarios, load_scenario

__all__ = ["run", "Result", "load_scenario", "list_scenarios", "Scenario", "summarize"]
