"""The ``quadprog_direct`` QP backend (governors/qp/backends/quadprog_direct.py): ``quadprog.solve_qp`` called
directly, through the backend's own ``setup``/``solve``.

References: the closed-form split of a CoM midway between the feet and the KKT conditions of the problem
written out from governors/tip.py (tests/support/qp_observations.py), hard and soft rows.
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
    assert_no_hidden_state,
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

pytest.importorskip("quadprog")
quadprog_direct = importlib.import_module("governors.qp.backends.quadprog_direct")

KKT_TOL = 1e-9
"""Goldfarb-Idnani ends on an exact vertex of its active rows: residuals near rounding (its dense updates lose a
few more digits than DAQP's)."""
SOFT_WEIGHT = 1e3
"""The distribution rows' penalty weight of the soft problem (:class:`governors.qp.problem.QpSettings`' default)."""


def backend(**settings):
    return quadprog_direct.QuadprogBackend(QpSettings(**settings))


def test_it_is_the_registered_quadprog_direct():
    cls = quadprog_direct.QuadprogBackend
    assert BACKENDS["quadprog_direct"] is cls and cls.name == "quadprog_direct"


def test_an_unconstrained_force_is_split_in_closed_form():
    obs = net_force_obs([2.0, 1.0, 40.0])
    sol = solve(set_up(backend(), obs), obs)
    assert_found(sol, obs, time_reported=False)  # quadprog reports no time
    np.testing.assert_allclose(sol.x, unconstrained_midpoint_grf([2.0, 1.0, 40.0]), rtol=0, atol=1e-12)
    assert sol.iterations >= 1  # the three equality rows are added as steps


def test_a_force_beyond_the_pyramid_lands_on_its_face():
    obs = net_force_obs([10.0, 0.0, 40.0])
    sol = solve(set_up(backend(), obs), obs)
    assert_found(sol, obs, time_reported=False)
    np.testing.assert_allclose(sol.x, sliding_midpoint_grf(10.0, 40.0), rtol=0, atol=1e-12)


def test_the_normal_force_bounds_hold_at_their_limits():
    assert_normal_force_bounds_hold(backend(), atol=1e-12)


@pytest.mark.parametrize("soft", [False, True])
def test_constrained_solutions_meet_the_kkt_conditions(soft):
    observations = random_observations(80, seed=3, spread=1.5)
    b = set_up(backend(soft=soft, weight=SOFT_WEIGHT), observations[0])
    residuals, n_active, perturbed = worst_kkt(b, observations, soft_weight=SOFT_WEIGHT if soft else None)
    assert residuals.worst() <= KKT_TOL, residuals
    assert n_active >= 20
    assert perturbed > 1e5 * KKT_TOL


def test_an_infeasible_support_is_reported_not_raised():
    """CoM beyond foot 1 along the support line: quadprog raises "constraints are inconsistent", the backend
    reports it."""
    obs = net_force_obs([0.0, 0.0, 40.0], p_com=(0.3, -0.15, 0.5))
    assert_failed(solve(set_up(backend(), obs), obs), "primal_infeasible")


def test_a_hessian_that_is_not_positive_definite_is_reported_not_raised():
    """Without the regulariser ``S'S`` is singular: quadprog refuses it (its own message becomes the status)."""
    obs = net_force_obs([10.0, 0.0, 40.0])
    assert_failed(solve(set_up(backend(regularization=0.0), obs), obs), "matrix_g_is_not_positive_definite")


def test_a_singular_support_and_a_non_finite_input_are_reported_and_the_backend_stays_usable():
    assert_bad_supports_reported(backend())


def test_it_has_no_warm_start_a_repeated_solve_is_bit_identical():
    observations = random_observations(20, seed=8, spread=1.5)
    assert_no_hidden_state(set_up(backend(), observations[0]), observations)
