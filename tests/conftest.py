"""Fixtures shared by the test folders (helpers that are not fixtures live in tests/support/)."""

from __future__ import annotations

import pytest

from bench.runs import compare, progress
from tests.support.cli_fakes import CALLS, FAILING, fake_load, fake_run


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
