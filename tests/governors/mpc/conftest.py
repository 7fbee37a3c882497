"""Fixtures of the MPC's tests (its enforcer and its backends)."""

from __future__ import annotations

import pytest

from governors.mpc import MpcEnforcer
from tests.support.mpc_observations import QP_SOLVERS, make_obs


@pytest.fixture(scope="module")
def built():
    """One built enforcer per QP solver (building costs ~0.1 s each)."""
    out = {}
    for name in QP_SOLVERS:
        mpc = MpcEnforcer(solver=name)
        mpc.reset(make_obs([0, 0, 0.5, 0.2, 0, 0]))
        out[name] = mpc
    return out
