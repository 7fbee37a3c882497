"""The ``osqp`` QP backend (governors/qp/backends/osqp_direct.py): the osqp API directly, set up once with a fixed
dense pattern and warm-started, through the backend's own ``setup``/``solve``.

References: the closed-form split of a CoM midway between the feet, the KKT conditions of the problem written
out from governors/tip.py (tests/support/qp_observations.py), the other backends and an SLSQP solution written
on the body acceleration.
"""

from __future__ import annotations

import importlib
import warnings

import numpy as np
import pytest

from governors import tip
from governors.qp import QpEnforcer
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
    MASS_KG,
    make_obs,
    net_force_obs,
    random_observations,
    reference_solution,
    sliding_midpoint_grf,
    unconstrained_midpoint_grf,
)
from tests.support.qp_observations import solve as enforcer_solve

pytest.importorskip("osqp")
osqp_direct = importlib.import_module("governors.qp.backends.osqp_direct")

KKT_TOL = 1e-8
"""OSQP's ADMM at ``eps_abs = eps_rel = 1e-6``, then polished (an equality solve on the active rows): the hard
problem's residuals end near rounding."""
SOFT_KKT_TOL = 2e-3
"""Complementarity of the unpolished soft problem (ADMM's accuracy: a 1e-5 N slack times a ~100 N multiplier)."""
SOFT_ACTIVE_TOL_N = 1e-4
"""Slack below which a row of the unpolished soft problem counts as active [N]."""
SOFT_WEIGHT = 1e3
"""The distribution rows' penalty weight of the soft problem (:class:`governors.qp.problem.QpSettings`' default)."""


def backend(**settings):
    return osqp_direct.OsqpBackend(QpSettings(**settings))


def test_it_is_the_registered_osqp():
    assert BACKENDS["osqp"] is osqp_direct.OsqpBackend and osqp_direct.OsqpBackend.name == "osqp"


def test_an_unconstrained_force_is_split_in_closed_form():
    obs = net_force_obs([2.0, 1.0, 40.0])
    sol = solve(set_up(backend(), obs), obs)
    assert_found(sol, obs, time_reported=True)
    np.testing.assert_allclose(sol.x, unconstrained_midpoint_grf([2.0, 1.0, 40.0]), rtol=0, atol=1e-9)
    assert sol.iterations >= 1


def test_a_force_beyond_the_pyramid_lands_on_its_face():
    obs = net_force_obs([10.0, 0.0, 40.0])
    sol = solve(set_up(backend(), obs), obs)
    assert_found(sol, obs, time_reported=True)
    np.testing.assert_allclose(sol.x, sliding_midpoint_grf(10.0, 40.0), rtol=0, atol=1e-9)


def test_the_normal_force_bounds_hold_at_their_limits():
    assert_normal_force_bounds_hold(backend(), atol=1e-9)


def test_constrained_solutions_meet_the_kkt_conditions():
    observations = random_observations(80, seed=3, spread=1.5)
    residuals, n_active, perturbed = worst_kkt(set_up(backend(), observations[0]), observations)
    assert residuals.worst() <= KKT_TOL, residuals
    assert n_active >= 20
    assert perturbed > 1e5 * KKT_TOL


def test_soft_rows_unpolished_meet_the_kkt_conditions_to_admm_accuracy():
    """The enforcer's soft default (no polishing): ADMM stops with rows up to ~1e-5 N off their bound and the
    multipliers of rows ~1e-5 N inside it not yet zero, so the rows within 1e-4 N count as active."""
    observations = random_observations(80, seed=3, spread=1.5)
    b = set_up(backend(soft=True, weight=SOFT_WEIGHT, polish=False), observations[0])
    residuals, n_active, perturbed = worst_kkt(b, observations, active_tol=SOFT_ACTIVE_TOL_N,
                                               soft_weight=SOFT_WEIGHT)
    assert residuals.stationarity <= 1e-4 and residuals.inequality <= 1e-4, residuals
    assert residuals.complementarity <= SOFT_KKT_TOL, residuals
    assert n_active >= 20
    assert perturbed > 4.0 * SOFT_KKT_TOL


def test_the_warm_start_carries_over_and_a_reset_forgets_it():
    obs = net_force_obs([10.0, 0.0, 40.0])
    b = set_up(backend(), obs)
    cold = solve(b, obs)
    warm = solve(b, obs)  # the same problem from its own solution
    b.reset_warm_start()
    reset = solve(b, obs)
    assert warm.iterations < cold.iterations
    assert reset.iterations == cold.iterations
    np.testing.assert_allclose(warm.x, cold.x, atol=1e-9)
    np.testing.assert_allclose(reset.x, cold.x, atol=1e-9)


def test_an_infeasible_support_is_reported_not_raised():
    """CoM beyond foot 1 along the support line: OSQP's infeasibility certificate."""
    obs = net_force_obs([0.0, 0.0, 40.0], p_com=(0.3, -0.15, 0.5))
    sol = solve(set_up(backend(), obs), obs)
    assert_failed(sol, "primal_infeasible")
    assert sol.iterations >= 1 and sol.solver_time_us > 0.0


def test_the_iteration_limit_is_a_failure_status():
    obs = net_force_obs([10.0, 0.0, 40.0])
    sol = solve(set_up(backend(max_iter=1), obs), obs)
    assert_failed(sol, "maximum_iterations_reached")
    assert sol.iterations == 1


def test_a_singular_support_and_a_non_finite_input_are_reported_and_the_backend_stays_usable():
    """Never hands NaN to OSQP: its factorisation would stay broken for the rest of the run."""
    assert_bad_supports_reported(backend())


def test_an_inaccurate_answer_is_kept_only_if_it_satisfies_every_row():
    obs = net_force_obs([10.0, 0.0, 40.0])
    b = set_up(backend(), obs)
    x = solve(b, obs).x
    assert b._feasible(x)
    assert not b._feasible(x + np.array([1e-3, 0.0, 0.0, 1e-3, 0.0, 0.0]))  # both feet pushed out of the face


def test_osqp_reports_its_own_solve_time_and_iterations():
    cmd = enforcer_solve("osqp", make_obs([0.0, 0.15, 0.5, -0.3, 0.2, 0.3]))
    assert cmd.iterations >= 1
    assert 0.0 < cmd.solver_time_us < 1e5


def test_osqp_matches_other_backends_and_an_independent_solution_to_1e4_newton():
    obs_list = random_observations(60, seed=11)
    others = ["daqp_direct", "quadprog_direct", "clarabel"]
    enforcers = {name: QpEnforcer(solver=name) for name in ["osqp"] + others}
    for e in enforcers.values():
        e.reset(obs_list[0])
    worst = {name: 0.0 for name in others + ["slsqp"]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for obs in obs_list:
            ref = enforcers["osqp"].command(obs).grf
            for name in others:
                worst[name] = max(worst[name], np.abs(enforcers[name].command(obs).grf - ref).max())
            a_ref = reference_solution(obs)
            u_ref = tip.grf_from_acceleration(obs.x_p[0:3], obs.stance_feet, a_ref, MASS_KG)
            worst["slsqp"] = max(worst["slsqp"], np.abs(u_ref - ref).max())
    for name, err in worst.items():
        assert err <= 1e-4, (name, err)
