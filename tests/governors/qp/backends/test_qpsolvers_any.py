"""The ``qpsolvers_any`` QP backend (governors/qp/backends/qpsolvers_any.py): any qpsolvers solver by its name, the
previous solution as ``initvals``, through the backend's own ``setup``/``solve``.

References: the closed-form split of a CoM midway between the feet and the KKT conditions of the problem
written out from governors/tip.py (tests/support/qp_observations.py), for every solver of :data:`CASES`
installed here.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from governors.qp.backends import BACKENDS
from governors.qp.problem import QpSettings
from tests.support.qp_backends import (
    assert_bad_supports_reported,
    assert_failed,
    assert_found,
    assert_normal_force_bounds_hold,
    set_up,
    solve,
    worst_kkt,
)
from tests.support.qp_observations import (
    net_force_obs,
    random_observations,
    sliding_midpoint_grf,
    unconstrained_midpoint_grf,
)

pytest.importorskip("qpsolvers")
qpsolvers_any = importlib.import_module("governors.qp.backends.qpsolvers_any")

CASES = {
    "daqp": (1e-6, 1e-10, 1e-12),
    "quadprog": (1e-6, 1e-9, 1e-12),
    "osqp": (1e-6, 1e-8, 1e-9),
    "clarabel": (1e-3, 1e-5, 1e-5),
}
"""Solver -> (active-row slack [N], KKT tolerance, closed-form tolerance [N]). The active-set methods end on a
vertex; OSQP polishes (:data:`~governors.qp.backends.qpsolvers_any.OSQP_OPTIONS`); Clarabel's interior point
stops with rows ~1e-4 N inside their bound still carrying multipliers, so rows within 1e-3 N count as active."""
SOLVERS = [name for name in CASES if name in qpsolvers_any.solver_names()]


def backend(solver: str, **settings):
    return qpsolvers_any.QpsolversBackend(QpSettings(**settings), solver=solver)


def test_every_installed_solver_is_registered_under_its_prefixed_name():
    names = qpsolvers_any.solver_names()
    assert names == sorted(names) and SOLVERS
    for solver in names:
        built = BACKENDS[qpsolvers_any.PREFIX + solver](QpSettings())
        assert isinstance(built, qpsolvers_any.QpsolversBackend)
        assert built.solver == solver and built.name == "qpsolvers:" + solver
    assert "osqp" not in BACKENDS or BACKENDS["osqp"] is not BACKENDS["qpsolvers:osqp"]  # plain osqp: the direct API


@pytest.mark.parametrize("solver", SOLVERS)
def test_closed_form_splits_and_the_fields_qpsolvers_reports(solver):
    _, _, tol = CASES[solver]
    b = backend(solver)
    for F, expected in (([2.0, 1.0, 40.0], unconstrained_midpoint_grf([2.0, 1.0, 40.0])),
                        ([10.0, 0.0, 40.0], sliding_midpoint_grf(10.0, 40.0))):
        obs = net_force_obs(F)
        sol = solve(set_up(b, obs), obs)
        assert_found(sol, obs, time_reported=False)
        np.testing.assert_allclose(sol.x, expected, rtol=0, atol=tol)
        assert sol.iterations == 0  # qpsolvers reports neither iterations nor time


@pytest.mark.parametrize("solver", SOLVERS)
def test_the_normal_force_bounds_hold_at_their_limits(solver):
    assert_normal_force_bounds_hold(backend(solver), atol=CASES[solver][2])


@pytest.mark.parametrize("solver", SOLVERS)
def test_constrained_solutions_meet_the_kkt_conditions(solver):
    active_tol, kkt_tol, _ = CASES[solver]
    observations = random_observations(80, seed=3, spread=1.5)
    residuals, n_active, perturbed = worst_kkt(set_up(backend(solver), observations[0]), observations,
                                               active_tol=active_tol)
    assert residuals.worst() <= kkt_tol, residuals
    assert n_active >= 20
    assert perturbed > 1e2 * kkt_tol


@pytest.mark.parametrize("solver", SOLVERS)
def test_an_infeasible_support_is_not_found_never_raised(solver):
    obs = net_force_obs([0.0, 0.0, 40.0], p_com=(0.3, -0.15, 0.5))
    assert_failed(solve(set_up(backend(solver), obs), obs), "not_found")


@pytest.mark.skipif("quadprog" not in SOLVERS, reason="quadprog is not installed here")
def test_a_solver_that_raises_gives_its_error_as_the_status():
    """Without the regulariser quadprog refuses ``S'S`` (not positive definite); qpsolvers raises, the backend
    reports the error's type."""
    obs = net_force_obs([10.0, 0.0, 40.0])
    assert_failed(solve(set_up(backend("quadprog", regularization=0.0), obs), obs), "problemerror")


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_singular_support_and_a_non_finite_input_are_reported_and_the_backend_stays_usable(solver):
    assert_bad_supports_reported(backend(solver))


@pytest.mark.parametrize("solver", SOLVERS)
def test_the_previous_solution_is_the_warm_start_until_a_reset(solver):
    b = backend(solver)
    obs = net_force_obs([10.0, 0.0, 40.0])
    set_up(b, obs)
    assert b.x_prev is None
    first = solve(b, obs)
    np.testing.assert_array_equal(b.x_prev, first.x)
    assert_failed(solve(b, net_force_obs([0.0, 0.0, 40.0], p_com=(0.3, -0.15, 0.5))), "not_found")
    np.testing.assert_array_equal(b.x_prev, first.x)  # a failure keeps the last solution
    again = solve(b, obs)  # from its own solution: the same answer
    np.testing.assert_allclose(again.x, first.x, atol=CASES[solver][2])
    b.reset_warm_start()
    assert b.x_prev is None
