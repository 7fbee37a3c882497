"""Fixtures shared by the test folders (helpers that are not fixtures live in tests/support/)."""

from __future__ import annotations

import pytest

from bench.runs import compare, progress
from tests.support.cli_fakes import CALLS, FAILING, fake_load, fake_run
from tests.support.warm_suite import warm_before_workers


def pytest_sessionstart(session):
    """On a first run with two or more workers, warm the numba cache on two cores before they start
    (tests/support/warm_suite.py); xdist starts its workers after this hook."""
    warm_before_workers(session.config)


@pytest.fixture
def fake(monkeypatch):
    """The CLI on the fake harness of tests/support/cli_fakes.py (no failures injected, no calls recorded)."""
    FAILING.clear()
    CALLS.clear()
    monkeypatch.setattr(compare, "harness", lambda: (fake_load, lambda: ["fake", "short"], fake_run))
    yield
    FAILING.clear()


@pytest.fixture(autouse=True)
def kernels_cached(monkeypatch):
    """Every test sees the kernels as compiled already: on a fresh clone the CLI would otherwise say
    "compiling kernels" above the one error line the error tests expect (tests/bench/runs/test_progress.py
    tests :func:`bench.runs.progress.first_run` itself)."""
    monkeypatch.setattr(progress, "first_run", lambda *args, **kwargs: False)
