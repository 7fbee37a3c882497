"""The failure and fallback policy shared by the QP and the MPC (governors/fallback.py)."""

from __future__ import annotations

import numpy as np
import pytest

from governors import fallback
from governors.active_set import GI_INFEASIBLE, GI_MAX_ITER_REACHED, GI_OK
from governors.base import Observation

K = np.hstack((np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])))
FEET = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])


def observation(x_r_shift: float = 0.1) -> Observation:
    x_p = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0])
    x_r = x_p + np.array([0.0, x_r_shift, 0.0, 0.0, 0.0, 0.0])
    return Observation(0.0, x_p, x_r, np.zeros(6), (0, 3), FEET, K, 4.3, 0.2, 1.0, 1e-4, np.array([0.25]),
                       ((0, 3),), FEET[None])


def test_the_chain_is_tried_in_order() -> None:
    obs = observation()
    pd = K @ (obs.x_r - obs.x_p)
    plan_a, last_a = np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0])
    assert fallback.FALLBACK_CHAIN == (fallback.PREVIOUS_PLAN, fallback.LAST_GOOD, fallback.UNCONSTRAINED_PD,
                                       fallback.ZERO)
    a, why = fallback.fallback_acceleration(obs, True, last_a, plan_a)
    assert why == "previous plan" and a is plan_a
    a, why = fallback.fallback_acceleration(obs, True, last_a)
    assert why == "last good command" and np.array_equal(a, last_a) and a is not last_a  # a copy
    a, why = fallback.fallback_acceleration(obs, True, None)
    assert why == "unconstrained PD" and np.array_equal(a, pd) and pd[1] == pytest.approx(1.5)
    a, why = fallback.fallback_acceleration(obs, False, None)  # never the PD of an invalid observation
    assert why == "zero acceleration" and np.array_equal(a, np.zeros(3))


def test_a_non_finite_pd_falls_through_to_zero() -> None:
    a, why = fallback.fallback_acceleration(observation(x_r_shift=np.inf), True, None)
    assert why == "zero acceleration" and np.array_equal(a, np.zeros(3))


def test_status_names() -> None:
    assert fallback.status_name(" Solved Inaccurate ") == "solved_inaccurate"
    assert fallback.fallback_status("primal_infeasible", fallback.LAST_GOOD) == (
        "primal_infeasible; fallback: last good command")
    assert fallback.gi_status(GI_OK) == "solved"
    assert fallback.gi_status(GI_MAX_ITER_REACHED) == "maximum_iterations_reached"
    assert fallback.gi_status(GI_INFEASIBLE) == "primal_infeasible"
    assert fallback.gi_status(17) == "code_17"


def test_the_daqp_exit_flag_table() -> None:
    assert fallback.DAQP_EXITFLAGS == {1: "solved", 2: "soft_optimal", -1: "primal_infeasible", -2: "cycling",
                                       -3: "unbounded", -4: "iteration_limit", -5: "nonconvex",
                                       -6: "initial_active_set_overdetermined"}
    assert fallback.daqp_status(np.int32(-1)) == "primal_infeasible"
    assert fallback.daqp_status(9) == "exitflag_9"


def test_the_table_names_what_daqp_actually_reports() -> None:
    """x >= 1 and x <= 0 on one variable is infeasible; x >= 1 alone is solved (derived, not assumed)."""
    daqp = pytest.importorskip("daqp")
    H, f = np.eye(1), np.zeros(1)
    A = np.array([[1.0], [1.0]])
    upper, lower = np.array([1e30, 0.0]), np.array([1.0, -1e30])
    _, _, flag, _ = daqp.solve(H, f, A, upper, lower, np.zeros(2, dtype=np.int32))
    assert fallback.daqp_status(flag) == "primal_infeasible"
    x, _, flag, _ = daqp.solve(H, f, A[:1], upper[:1], lower[:1], np.zeros(1, dtype=np.int32))
    assert fallback.daqp_status(flag) == "solved" and x[0] == pytest.approx(1.0)


def test_qp_and_mpc_report_their_fallbacks_through_the_policy() -> None:
    """Both enforcers, given an infeasible step, fall back alike: the CoM projects beyond the front foot,
    so the lever rule gives the hind foot a negative share of any vertical force and no force meets
    ``u_z >= u_min`` on both feet."""
    import governors

    obs = observation()
    x_p = np.array([0.5, -0.25, 0.5, 0.0, 0.0, 0.0])
    obs = Observation(**{**{f: getattr(obs, f) for f in Observation.__slots__}, "x_p": x_p, "x_r": x_p.copy()})
    for name in ("qp:gi_numba", "mpc:gi_numba"):
        kind, solver = name.split(":")
        if kind not in governors.available() or solver not in governors.solvers(kind):
            continue
        enforcer = governors.make(name)
        enforcer.reset(obs)
        cmd = enforcer.command(obs)
        assert cmd.fallback and cmd.status == "primal_infeasible; fallback: unconstrained PD", (name, cmd.status)
        np.testing.assert_array_equal(cmd.a, K @ (obs.x_r - obs.x_p))
