"""The enforcers whose closed-loop runs the row-class tests check for "a claimed feasible command keeps every
enabled row" (tests/bench/loop/test_force_bound_loop.py, test_workspace_loop.py)."""

from __future__ import annotations

import pytest

from governors.mpc import available_solvers as mpc_solvers
from governors.qp import available_solvers as qp_solvers


def closed_loop_enforcers() -> list:
    """``erg_recover`` (in the slow run: its row-class kernels take about 30 s of CPU to compile, docs/compile.md),
    then the compiled and the OSQP backends of the QP and the MPC that this machine has. The plain ERG is left out:
    it makes no per-step claim (Algorithm 1 may step outside); its compiled paths are held equal to their
    references elsewhere."""
    names: list = [pytest.param("erg_recover", marks=pytest.mark.slow)]
    names += [f"qp:{s}" for s in ("gi_numba", "osqp") if s in qp_solvers()]
    names += [f"mpc:{s}" for s in ("gi_numba", "osqp") if s in mpc_solvers()]
    return names
