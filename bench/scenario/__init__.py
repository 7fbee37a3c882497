"""Scenarios: every parameter of a run in one TOML file (``bench/scenario/shipped/*.toml``), or a base and what differs.

The file format (sections, keys, defaults, inheritance, overrides): docs/harness.md ("Scenario files"). The
package, by concern:

* :mod:`bench.scenario.model`: :class:`Scenario` (frozen, resolved), :func:`load_scenario`, overrides;
* :mod:`bench.scenario.keys`: what a file may hold, declared as data (sections, keys, :data:`DEFAULTS`, checks);
* :mod:`bench.scenario.validate`: the checks, walked from that declaration, and the rules across keys;
* :mod:`bench.scenario.load`: shipped names, paths, reading TOML, inheritance through ``[scenario] base``;
* :mod:`bench.scenario.toml_io`: the table written back as TOML (metadata, fingerprint);
* :mod:`bench.scenario.memory`: the memory bound on ``run.n_steps`` (the log is preallocated);
* :mod:`bench.scenario.events`, :mod:`bench.scenario.randomize`, :mod:`bench.scenario.overrides`: ``[[events]]``,
  ``[model]`` beliefs and ``[sensing]``; ``[randomize]``; ``SECTION.KEY[i]`` overrides.

This module holds the package's public names only.
"""

from bench.scenario.keys import DEFAULTS, MAX_COM_OFFSET_M, PLANT_BACKENDS, PYRAMIDS, SECTIONS
from bench.scenario.load import SCENARIO_DIR, list_scenarios
from bench.scenario.model import Scenario, load_scenario
from bench.scenario.toml_io import dumps_toml

__all__ = ["DEFAULTS", "MAX_COM_OFFSET_M", "PLANT_BACKENDS", "PYRAMIDS", "SCENARIO_DIR", "SECTIONS", "Scenario",
           "dumps_toml", "list_scenarios", "load_scenario"]
