"""The test run's warm-up (tests/support/warm_suite.py) runs only where it can help: in the xdist controller with
two or more workers, on an empty cache, with the switch on; and its groups are runs the warm-up can make."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from bench.runs import progress
from tests.support import warm_suite


class _Plugins:
    def __init__(self, xdist: bool):
        self.xdist = xdist

    def hasplugin(self, name):
        return self.xdist and name == "xdist"


def _config(workers, *, worker: bool = False, xdist: bool = True):
    config = SimpleNamespace(getoption=lambda name, default=None: workers, pluginmanager=_Plugins(xdist))
    if worker:
        config.workerinput = {}
    return config


@pytest.mark.parametrize("workers, worker, xdist, empty, switch, expected", [
    (2, False, True, True, "1", True),
    ("auto", False, True, True, "1", True),
    (2, True, True, True, "1", False),  # a worker never warms: its controller did
    (1, False, True, True, "1", False),
    (None, False, True, True, "1", False),
    (2, False, False, True, "1", False),
    (2, False, True, False, "1", False),  # the cache holds the kernels already
    (2, False, True, True, "0", False),
])
def test_it_warms_only_a_first_run_of_several_workers(monkeypatch, workers, worker, xdist, empty, switch, expected):
    monkeypatch.setattr(progress, "first_run", lambda *args, **kwargs: empty)
    monkeypatch.setenv("GRFBENCH_PARALLEL_COMPILE", switch)
    assert warm_suite.wanted(_config(workers, worker=worker, xdist=xdist)) is expected


def test_the_groups_name_enforcers_the_loop_can_run_on_scenarios_it_accepts():
    from bench.loop.enforcers import resolve_enforcer
    from bench.runs.warm import warm_scenario
    from bench.scenario import load_scenario

    for overrides, labels in warm_suite.GROUPS:
        warm_scenario(load_scenario("paper").with_overrides(overrides))
        for label in labels:
            resolve_enforcer(label, None)
