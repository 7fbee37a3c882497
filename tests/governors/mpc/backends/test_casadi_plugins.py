"""The CasADi MPC backends (governors/mpc/backends/casadi_plugins.py): each ``qpsol`` plugin (and ``ipopt``) that
loads here, through the backend's own ``build``/``solve``.

References: the unconstrained optimum of the cost written out by simulating the model and the KKT conditions of
the condensed problem (tests/support/mpc_observations.py), checked with the row multipliers the plugin returns
(the next call's dual warm start).
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from governors.mpc import MpcEnforcer, available_solvers
from governors.mpc.backends import BACKENDS
from plant.exceptions import InputError
from tests.support.mpc_backends import PERTURBATION_MPS2, assert_failed, assert_found, built_backend, kkt, solve
from tests.support.mpc_observations import condensed_qp, make_obs, mpc_model

pytest.importorskip("casadi")
casadi_plugins = importlib.import_module("governors.mpc.backends.casadi_plugins")

PLUGINS = casadi_plugins.plugin_names()
KKT_TOL = {"osqp": 1e-6, "proxqp": 1e-6, "highs": 1e-6, "ipopt": 1e-6}
"""Plugin -> KKT tolerance where it is not :data:`EXACT_TOL`: OSQP and PROXQP stop at ``eps_abs = 1e-7``
(rows ~1e-7 N off their bound), HiGHS and IPOPT at their own optimality tolerances."""
EXACT_TOL = 1e-10
"""The active-set plugins (qpOASES, DAQP): residuals at rounding level."""
TIME_REPORTED = {"qpoases", "daqp", "proxqp", "highs"}
"""Plugins whose solver time CasADi records (OSQP's is left at 0 and IPOPT's is not ``t_wall_solver``: NaN)."""
MODEL = mpc_model()


def constrained_states(n: int, seed: int) -> list[np.ndarray]:
    """Plant states around a 0.2 m/s trot, spread so that the rows bind in many of them."""
    rng = np.random.default_rng(seed)
    return [np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) + rng.normal(0, [0.02, 0.06, 0.02, 0.4, 0.5, 0.4])
            for _ in range(n)]


@pytest.fixture(scope="module")
def plugins():
    """One backend per plugin, built for :data:`MODEL` (building costs ~0.1 s each)."""
    return {name: built_backend(name, MODEL) for name in PLUGINS}


def test_every_plugin_that_loads_is_registered_in_the_order_offered():
    assert PLUGINS == [n for n in casadi_plugins.QP_PLUGINS + casadi_plugins.NLP_PLUGINS if n in PLUGINS]
    assert "osqp" in PLUGINS
    for name in PLUGINS:
        backend = BACKENDS[name](MODEL.horizon, solver_options={}, call_mode="buffer")
        assert isinstance(backend, casadi_plugins.CasadiBackend) and backend.name == backend.solver == name


@pytest.mark.parametrize("name", PLUGINS)
def test_an_unconstrained_plan_is_the_least_squares_optimum(plugins, name):
    obs = make_obs([0.0, 0.004, 0.5, 0.19, 0.01, 0.005])
    sol, J, d = solve(plugins[name], MODEL, obs)
    assert_found(sol, MODEL, time_reported=name in TIME_REPORTED, duals=True)
    qp = condensed_qp(MODEL, obs, J, d)
    assert (qp.A_in @ sol.x - qp.b_in).min() > 0.5  # no row active
    np.testing.assert_allclose(sol.x, np.linalg.solve(qp.P, -qp.q), rtol=0, atol=1e2 * KKT_TOL.get(name, EXACT_TOL))
    np.testing.assert_allclose(sol.duals, 0.0, atol=KKT_TOL.get(name, EXACT_TOL))


@pytest.mark.parametrize("name", PLUGINS)
def test_constrained_plans_meet_the_kkt_conditions_with_the_plugins_own_multipliers(plugins, name):
    tol = KKT_TOL.get(name, EXACT_TOL)
    n_active = 0
    for x_p in constrained_states(20, seed=2):
        obs = make_obs(x_p)
        sol, J, d = solve(plugins[name], MODEL, obs)
        assert_found(sol, MODEL, time_reported=name in TIME_REPORTED, duals=True)
        residuals = kkt(MODEL, obs, J, d, sol.x, sol.duals)
        assert residuals.worst() <= tol, residuals
        assert kkt(MODEL, obs, J, d, sol.x + 100 * PERTURBATION_MPS2, sol.duals).worst() > 10 * tol
        n_active += bool(np.any(sol.duals < -tol))
    assert n_active >= 8


@pytest.mark.parametrize("name", PLUGINS)
def test_an_infeasible_stage_is_a_failure_status_never_an_exception(plugins, name):
    """CoM beyond foot 1 along the support line: the lever rule needs u_2z < 0 < u_min at every stage (each plugin
    words it its own way: primal_infeasible, infeasible, an iteration limit, ...)."""
    sol, _, _ = solve(plugins[name], MODEL, make_obs([0.3, -0.15, 0.5, 0.0, 0.0, 0.0]))
    assert_failed(sol)
    good, _, _ = solve(plugins[name], MODEL, make_obs([0.0, 0.12, 0.5, -0.2, 0.3, 0.3]))
    assert good.found  # and the solver is still usable


@pytest.mark.parametrize("name", PLUGINS)
def test_a_non_finite_input_never_reaches_casadi(plugins, name, capfd):
    sol, _, _ = solve(plugins[name], MODEL, make_obs([0.0, 0.12, 0.5, np.nan, 0.3, 0.3]))
    assert_failed(sol, "non_finite_input")
    assert "Ill-posed" not in capfd.readouterr().out


@pytest.mark.parametrize("name", PLUGINS)
def test_a_warm_start_leaves_the_plan_unchanged(plugins, name):
    obs = make_obs([0.0, 0.12, 0.5, -0.2, 0.3, 0.3])
    cold, _, _ = solve(plugins[name], MODEL, obs)
    plan = cold.x.reshape(MODEL.horizon, 3)
    for shift in (0, 1, MODEL.horizon - 1):
        warm, _, _ = solve(plugins[name], MODEL, obs, plan=plan, plan_duals=cold.duals, shift=shift)
        np.testing.assert_allclose(warm.x, cold.x, atol=1e2 * KKT_TOL.get(name, EXACT_TOL), err_msg=str(shift))


@pytest.mark.skipif("osqp" not in PLUGINS, reason="CasADi's osqp plugin is not available")
def test_the_warm_start_is_the_previous_plan_shifted_by_the_elapsed_stages():
    """OSQP limited to 10 iterations converges from the exact primal and dual solution, not from zero, nor from
    that solution shifted by N - 1 stages (so the shift is applied; CasADi reports no OSQP iteration count)."""
    reference = built_backend("osqp", MODEL)
    short = built_backend("osqp", MODEL, solver_options={"osqp": {"max_iter": 10}})
    found = {"cold": 0, "warm": 0, "shifted": 0}
    states = constrained_states(8, seed=5)
    for x_p in states:
        obs = make_obs(x_p)
        exact, _, _ = solve(reference, MODEL, obs)
        plan = exact.x.reshape(MODEL.horizon, 3)
        found["cold"] += solve(short, MODEL, obs)[0].found
        found["warm"] += solve(short, MODEL, obs, plan=plan, plan_duals=exact.duals)[0].found
        shifted, _, _ = solve(short, MODEL, obs, plan=plan, plan_duals=exact.duals, shift=MODEL.horizon - 1)
        found["shifted"] += shifted.found
    assert found["warm"] == len(states)
    assert found["cold"] <= len(states) - 3 and found["shifted"] <= len(states) - 3, found


def test_the_warm_start_handed_to_casadi_is_the_plan_and_its_multipliers_shifted():
    """What the solver reads (the backend's input arrays ``x0`` and ``lam_g0``): the plan from stage ``shift`` on,
    its last input repeated to the end, the multipliers of the dropped stages' successors and zeros after; zeros
    at the start of a run. (No plugin reports the effect on its iterations, so the arrays are read directly.)"""
    N, R = MODEL.horizon, MODEL.n_rows
    backend = casadi_plugins.CasadiBackend(N, "osqp", {}, "buffer")
    plan = np.arange(3.0 * N).reshape(N, 3)
    duals = -np.arange(1.0, 1.0 + N * R)
    backend._warm_start(plan, duals, 2)
    w0, lam0 = backend._w0.reshape(N, 3), backend._lam_g0.reshape(N, R)
    np.testing.assert_array_equal(w0, np.vstack((plan[2:], plan[[-1, -1]])))
    np.testing.assert_array_equal(lam0, np.vstack((duals.reshape(N, R)[2:], np.zeros((2, R)))))
    backend._warm_start(None, duals, 0)
    assert not backend._w0.any() and not backend._lam_g0.any()


def test_solver_options_a_plugin_refuses_are_an_input_error_naming_it():
    with pytest.raises(InputError, match="osqp") as err:
        casadi_plugins.CasadiBackend(MODEL.horizon, "osqp", {"osqp": {"no_such_option": 1}}, "buffer")
    assert "solver_options" in str(err.value)


def test_positional_call_matches_buffer_call():
    obs = make_obs([0.0, 0.12, 0.5, -0.2, 0.3, 0.3], time_s=0.22)
    a = {}
    for mode in ("buffer", "positional"):
        mpc = MpcEnforcer(solver="daqp" if "daqp" in available_solvers() else "osqp", call_mode=mode)
        mpc.reset(obs)
        a[mode] = mpc.command(obs).a
    np.testing.assert_allclose(a["buffer"], a["positional"], atol=1e-12)


@pytest.mark.skipif("ipopt" not in available_solvers(), reason="ipopt plugin not available")
def test_ipopt_agrees_with_the_qp_plugins(built):
    obs = make_obs([0.0, 0.12, 0.5, -0.2, 0.3, 0.3], time_s=0.22)
    mpc = MpcEnforcer(solver="ipopt")
    mpc.reset(obs)
    ref = built["osqp"]
    ref.reset(obs)
    np.testing.assert_allclose(mpc.command(obs).a, ref.command(obs).a, atol=1e-4)
