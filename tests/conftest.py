"""Fixtures shared by the test folders (helpers that are not fixtures live in tests/support/)."""

from __future__ import annotations

import pytest

from bench.runs import compare
from tests.support.cli_fakes import CALLS, FAILING, fake_load, fake_run


@pytest.fixture
def fake(monkeypatch):
    """The CLI on the fake harness of tests/support/cli_fakes.py (no failures injected, no calls recorded)."""
    FAILING.clear()
    CALLS.clear()
    monkeypatch.setattr(compare, "harness", lambda: (fake_load, lambda: ["fake", "short"], fake_run))
    yield
    FAILING.clear()
