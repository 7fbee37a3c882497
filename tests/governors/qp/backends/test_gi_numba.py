"""The ``gi_numba`` QP backend (governors/qp/backends/gi_numba.py): the 3-variable hard-row QP by the compiled dual
active set, through its own ``setup``/``solve``.

References: the closed-form split of a CoM midway between the feet, the KKT conditions of the 6-variable problem
written out from governors/tip.py (tests/support/qp_observations.py), quadprog (the same method, another
implementation) and the kernel's own Python function.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from governors import qp, tip
from governors.qp import QpEnforcer
from governors.qp.backends import BACKENDS, gi_numba
from governors.qp.backends.gi_numba import GI_MAX_ITER, GiNumbaBackend
from governors.qp.problem import QpSettings
from plant.exceptions import InputError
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

KKT_TOL = 1e-10
"""An active-set method ends on an exact vertex of its active rows: residuals at rounding level."""


def backend(**settings) -> GiNumbaBackend:
    return GiNumbaBackend(QpSettings(**settings))


def test_it_is_the_registered_gi_numba():
    assert BACKENDS["gi_numba"] is GiNumbaBackend and GiNumbaBackend.name == "gi_numba"


def test_an_unconstrained_force_is_split_in_closed_form_without_a_step():
    obs = net_force_obs([2.0, 1.0, 40.0])
    sol = solve(set_up(backend(), obs), obs)
    assert_found(sol, obs, time_reported=False)
    np.testing.assert_allclose(sol.x, unconstrained_midpoint_grf([2.0, 1.0, 40.0]), rtol=0, atol=1e-12)
    assert sol.iterations == 0  # the unconstrained minimiser is the start of a dual method


def test_a_force_beyond_the_pyramid_lands_on_its_face_in_one_step():
    obs = net_force_obs([10.0, 0.0, 40.0])
    sol = solve(set_up(backend(), obs), obs)
    assert_found(sol, obs, time_reported=False)
    np.testing.assert_allclose(sol.x, sliding_midpoint_grf(10.0, 40.0), rtol=0, atol=1e-12)
    assert sol.iterations == 1  # one face row added (both feet: the split makes them one row in F)


def test_the_normal_force_bounds_hold_at_their_limits():
    assert_normal_force_bounds_hold(backend(), atol=1e-12)


def test_constrained_solutions_meet_the_kkt_conditions():
    observations = random_observations(80, seed=3, spread=1.5)
    residuals, n_active, perturbed = worst_kkt(set_up(backend(), observations[0]), observations)
    assert residuals.worst() <= KKT_TOL, residuals
    assert n_active >= 30  # the set really binds the rows
    assert perturbed > 1e3 * KKT_TOL  # and the check rejects a point that is not optimal


def test_an_infeasible_support_is_reported_not_raised():
    """CoM beyond foot 1 along the support line: the lever rule needs u_2z < 0 < u_min."""
    obs = net_force_obs([0.0, 0.0, 40.0], p_com=(0.3, -0.15, 0.5))
    sol = solve(set_up(backend(), obs), obs)
    assert_failed(sol, "primal_infeasible")
    assert 1 <= sol.iterations <= GI_MAX_ITER


def test_a_singular_support_and_a_non_finite_input_are_reported_and_the_backend_stays_usable():
    assert_bad_supports_reported(backend())


def test_it_has_no_warm_start_a_repeated_solve_is_bit_identical():
    observations = random_observations(20, seed=8, spread=1.5)
    assert_no_hidden_state(set_up(backend(), observations[0]), observations)


def test_it_refuses_soft_rows():
    with pytest.raises(InputError, match="soft_distribution"):
        backend(soft=True)


def test_compiled_dual_active_set_has_no_soft_mode():
    with pytest.raises(InputError) as err:
        QpEnforcer(solver="gi_numba", soft_distribution=True)
    assert "soft_distribution" in str(err.value)


def test_compiled_dual_active_set_matches_quadprog_to_1e9_newton():
    """gi_numba (3-variable Goldfarb-Idnani in numba) against quadprog's implementation of the same method."""
    obs_list = random_observations(400, seed=21, spread=1.5)
    gi, ref = QpEnforcer(solver="gi_numba"), QpEnforcer(solver="quadprog_direct")
    gi.reset(obs_list[0])
    ref.reset(obs_list[0])
    n_active = 0
    for obs in obs_list:
        a, b = gi.command(obs), ref.command(obs)
        assert a.fallback == b.fallback
        if not a.fallback:
            np.testing.assert_allclose(a.grf, b.grf, atol=1e-9)
            np.testing.assert_allclose(a.a, b.a, atol=1e-10)
            n_active += a.iterations > 0
    assert n_active > 100


def test_compiled_qp_kernel_is_its_python_function_bit_for_bit():
    """Guards numba's cache: ``qp.gi_solve`` inlines governors/active_set.py's method; a stale cached copy differs."""
    K = np.hstack((np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])))
    rng = np.random.default_rng(11)
    n_steps = 0
    for i in range(80):
        x_p = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) + rng.normal(0, [0.03, 0.06, 0.03, 0.5, 0.6, 0.4])
        x_r = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0])
        feet = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]]) + rng.normal(0, 0.03, (2, 3))
        mu_s, u_max = (0.05, 0.1, 0.3, 0.6)[i % 4], (200.0, 25.0)[i % 2]
        faces = tip.pyramid_faces(*((4, "outer"), (8, "inner"), (16, "outer"))[i % 3])
        args = (x_p, x_r, K, feet, 4.3, mu_s, 2.0, u_max, 1e-6, faces, np.eye(3))
        out_c, out_py = np.zeros(13), np.zeros(13)
        f_max = (math.inf, 30.0)[i % 2]  # with and without the force bound (governors.tip.bound_count)
        hips = feet + np.array([0.0, 0.0, 0.5])
        code_c = gi_numba.solve_kernel()(*args, out_c, hips, f_max)
        code_py = qp.gi_kernel(*args, out_py, hips, f_max)
        assert code_c == code_py
        np.testing.assert_array_equal(out_c, out_py)
        n_steps += out_c[9] > 1
    assert n_steps > 20
