"""The ``daqp_direct`` QP backend (governors/qp/backends/daqp_direct.py): ``daqp.solve`` called directly, through
the backend's own ``setup``/``solve``.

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

pytest.importorskip("daqp")
daqp_direct = importlib.import_module("governors.qp.backends.daqp_direct")

KKT_TOL = 1e-10
"""A dual active-set method ends on an exact vertex of its active rows: residuals at rounding level."""
SOFT_WEIGHT = 1e3
"""The distribution rows' penalty weight of the soft problem (:class:`governors.qp.problem.QpSettings`' default)."""


def backend(**settings):
    return daqp_direct.DaqpBackend(QpSettings(**settings))


def test_it_is_the_registered_daqp_direct():
    assert BACKENDS["daqp_direct"] is daqp_direct.DaqpBackend and daqp_direct.DaqpBackend.name == "daqp_direct"


def test_an_unconstrained_force_is_split_in_closed_form():
    obs = net_force_obs([2.0, 1.0, 40.0])
    sol = solve(set_up(backend(), obs), obs)
    assert_found(sol, obs, time_reported=True)
    np.testing.assert_allclose(sol.x, unconstrained_midpoint_grf([2.0, 1.0, 40.0]), rtol=0, atol=1e-12)
    assert sol.iterations >= 1


def test_a_force_beyond_the_pyramid_lands_on_its_face():
    obs = net_force_obs([10.0, 0.0, 40.0])
    sol = solve(set_up(backend(), obs), obs)
    assert_found(sol, obs, time_reported=True)
    np.testing.assert_allclose(sol.x, sliding_midpoint_grf(10.0, 40.0), rtol=0, atol=1e-12)


def test_the_normal_force_bounds_hold_at_their_limits():
    assert_normal_force_bounds_hold(backend(), atol=1e-12)


@pytest.mark.parametrize("soft", [False, True])
def test_constrained_solutions_meet_the_kkt_conditions(soft):
    observations = random_observations(80, seed=3, spread=1.5)
    b = set_up(backend(soft=soft, weight=SOFT_WEIGHT), observations[0])
    residuals, n_active, perturbed = worst_kkt(b, observations, soft_weight=SOFT_WEIGHT if soft else None)
    assert residuals.worst() <= KKT_TOL * (1e2 if soft else 1.0), residuals  # soft: the penalty's 1e3 scale
    assert n_active >= 20
    assert perturbed > 1e5 * KKT_TOL


def test_an_infeasible_support_is_reported_not_raised():
    """CoM beyond foot 1 along the support line: the lever rule needs u_2z < 0 < u_min."""
    obs = net_force_obs([0.0, 0.0, 40.0], p_com=(0.3, -0.15, 0.5))
    sol = solve(set_up(backend(), obs), obs)
    assert_failed(sol, "primal_infeasible")
    assert sol.solver_time_us > 0.0  # DAQP's time is reported with a failure too


def test_a_singular_support_and_a_non_finite_input_are_reported_and_the_backend_stays_usable():
    assert_bad_supports_reported(backend())


def test_it_has_no_warm_start_a_repeated_solve_is_bit_identical():
    """``daqp.solve`` writes its final active set into ``sense``: the backend hands it a copy each call."""
    observations = random_observations(20, seed=8, spread=1.5)
    assert_no_hidden_state(set_up(backend(), observations[0]), observations)
