"""The ``gi_numba`` MPC backend (governors/mpc/backends/gi_numba.py): the condensed MPC by the compiled dual active
set, through its own ``build``/``solve``.

References: the unconstrained optimum of the cost written out by simulating the model, the KKT conditions of the
condensed problem (tests/support/mpc_observations.py), and the CasADi plugins through the enforcer.
"""

from __future__ import annotations

import numpy as np
import pytest

from governors.mpc.backends import BACKENDS
from governors.mpc.backends.gi_numba import GI_MAX_ITER, GiNumbaBackend
from plant.exceptions import InputError
from tests.support.mpc_backends import PERTURBATION_MPS2, assert_failed, assert_found, built_backend, kkt, solve
from tests.support.mpc_observations import condensed_qp, make_obs, mpc_model

KKT_TOL = 1e-10
"""An active-set method ends on an exact vertex of its active rows: residuals at rounding level."""
MODEL = mpc_model()


def constrained_states(n: int, seed: int) -> list[np.ndarray]:
    """Plant states around a 0.2 m/s trot, spread so that the rows bind in many of them."""
    rng = np.random.default_rng(seed)
    return [np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) + rng.normal(0, [0.02, 0.06, 0.02, 0.4, 0.5, 0.4])
            for _ in range(n)]


@pytest.fixture(scope="module")
def gi():
    return built_backend("gi_numba", MODEL)


def test_it_is_the_registered_gi_numba():
    assert BACKENDS["gi_numba"] is GiNumbaBackend and GiNumbaBackend.name == "gi_numba"


def test_an_unconstrained_plan_is_the_least_squares_optimum_without_a_step(gi):
    obs = make_obs([0.0, 0.004, 0.5, 0.19, 0.01, 0.005])
    sol, J, d = solve(gi, MODEL, obs)
    assert_found(sol, MODEL, time_reported=False, duals=False)
    qp = condensed_qp(MODEL, obs, J, d)
    assert (qp.A_in @ sol.x - qp.b_in).min() > 0.5  # no row active
    np.testing.assert_allclose(sol.x, np.linalg.solve(qp.P, -qp.q), rtol=0, atol=1e-10)
    assert sol.iterations == 0


def test_constrained_plans_meet_the_kkt_conditions(gi):
    n_active = 0
    for x_p in constrained_states(20, seed=2):
        obs = make_obs(x_p)
        sol, J, d = solve(gi, MODEL, obs)
        assert_found(sol, MODEL, time_reported=False, duals=False)
        residuals = kkt(MODEL, obs, J, d, sol.x)
        assert residuals.worst() <= KKT_TOL, residuals
        assert kkt(MODEL, obs, J, d, sol.x + 100 * PERTURBATION_MPS2).worst() > 1e3 * KKT_TOL
        n_active += sol.iterations > 0
    assert n_active >= 8


def test_an_infeasible_stage_is_reported_not_raised(gi):
    """CoM beyond foot 1 along the support line: the lever rule needs u_2z < 0 < u_min at every stage."""
    sol, _, _ = solve(gi, MODEL, make_obs([0.3, -0.15, 0.5, 0.0, 0.0, 0.0]))
    assert_failed(sol, "primal_infeasible")
    assert 1 <= sol.iterations <= GI_MAX_ITER


def test_a_non_finite_input_is_reported_and_the_backend_stays_usable(gi):
    good = make_obs([0.0, 0.12, 0.5, -0.2, 0.3, 0.3])
    before, _, _ = solve(gi, MODEL, good)
    bad, _, _ = solve(gi, MODEL, make_obs([0.0, 0.12, 0.5, np.nan, 0.3, 0.3]))
    assert_failed(bad, "non_finite_input")
    after, _, _ = solve(gi, MODEL, good)
    np.testing.assert_array_equal(after.x, before.x)


def test_it_has_no_warm_start_the_plan_given_changes_nothing(gi):
    """A dual method starts from the unconstrained optimum: the previous plan and shift are not used."""
    obs = make_obs([0.0, 0.12, 0.5, -0.2, 0.3, 0.3])
    cold, _, _ = solve(gi, MODEL, obs)
    rubbish = np.full((MODEL.horizon, 3), 7.0)
    warm, _, _ = solve(gi, MODEL, obs, plan=rubbish, plan_duals=np.ones(MODEL.horizon * MODEL.n_rows), shift=2)
    np.testing.assert_array_equal(warm.x, cold.x)
    assert warm.iterations == cold.iterations > 0


def test_solver_options_are_refused():
    with pytest.raises(InputError, match="solver_options"):
        GiNumbaBackend(MODEL.horizon, solver_options={"max_iter": 5})


def test_compiled_mpc_matches_daqp_on_constrained_states(built):
    gi, ref = built["gi_numba"], built["daqp"] if "daqp" in built else built["osqp"]
    rng = np.random.default_rng(12)
    n_active = 0
    for i in range(60):
        x_p = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) + rng.normal(0, [0.02, 0.06, 0.02, 0.3, 0.4, 0.3])
        obs = make_obs(x_p, time_s=0.2 + 0.002 * i)
        gi.reset(obs)
        ref.reset(obs)
        a, b = gi.command(obs), ref.command(obs)
        assert a.fallback == b.fallback
        if not a.fallback:
            np.testing.assert_allclose(gi._plan, ref._plan, atol=1e-7)
            n_active += a.iterations > 0
    assert n_active > 20
