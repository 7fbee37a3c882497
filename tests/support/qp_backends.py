"""Driving one QP backend (governors/qp/backends/) through its own interface, ``setup`` then ``solve``, and
checking what it returns: the KKT conditions of :mod:`tests.support.kkt` on the problem of
:func:`tests.support.qp_observations.force_qp`, and the typed fields of its
:class:`~governors.solution.Solution`."""

from __future__ import annotations

import math
import warnings

import numpy as np

from governors.qp.backends import QpBackend
from governors.qp.problem import N_DIST, N_VAR, distribution_rows, placeholder_distribution_rows
from governors.solution import Solution
from plant.params import GRAVITY_MPS2
from tests.support.kkt import ACTIVE_TOL, KktResiduals, kkt_residuals
from tests.support.qp_observations import (
    U_MAX_N,
    bounded_midpoint_grf,
    force_qp,
    net_force_obs,
    unconstrained_midpoint_grf,
)

PERTURBATION_N = 1e-3
"""What is added to every force of a solution to show that the KKT check rejects a point that is not optimal [N]."""


def set_up(backend: QpBackend, obs, u_max: float = U_MAX_N) -> QpBackend:
    """Call ``backend.setup`` for the friction model of ``obs`` (as :class:`governors.qp.QpEnforcer` does at a reset:
    ``obs.mu_s``, ``obs.u_min``, ``u_max``, the distribution rows of its support or their pattern if singular)."""
    D = np.zeros((N_DIST, N_VAR))
    if not distribution_rows(obs.x_p, obs.stance_feet, D):
        D = placeholder_distribution_rows()
    backend.setup(obs.mu_s, obs.u_min, u_max, D)
    return backend


def solve(backend: QpBackend, obs) -> Solution:
    """``backend.solve(obs)``, the solver's own warnings silenced (qpsolvers warns about dense conversions), the
    solution's arrays copied (a backend may hand out its own buffers)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = backend.solve(obs)
    if sol.x is not None:
        sol.x = np.array(sol.x, dtype=float, copy=True)
    return sol


def worst_kkt(backend: QpBackend, observations, active_tol: float = ACTIVE_TOL, soft_weight: float | None = None
              ) -> tuple[KktResiduals, int, float]:
    """Solve every observation (all must be found) and return the worst KKT residuals over them (of the soft
    problem with ``soft_weight``), how many had a row active, and the smallest worst residual of the solutions
    moved by :data:`PERTURBATION_N` (which the check must reject)."""
    worst: dict[str, float] = {}
    n_active = 0
    perturbed = math.inf
    for obs in observations:
        sol = solve(backend, obs)
        assert sol.found and sol.status == "solved", sol.status
        qp = force_qp(obs, soft_weight=soft_weight)
        for name, value in vars(kkt_residuals(qp, sol.x, active_tol=active_tol)).items():
            worst[name] = max(worst.get(name, 0.0), value)
        n_active += bool((qp.A_in @ sol.x - qp.b_in).min() <= active_tol)
        perturbed = min(perturbed, kkt_residuals(qp, sol.x + PERTURBATION_N, active_tol=active_tol).worst())
    return KktResiduals(**worst), n_active, perturbed


def assert_found(sol: Solution, obs, *, time_reported: bool) -> None:
    """A found solution's fields: ``found``, status ``"solved"``, the forces (6,) and the commanded acceleration
    ``a = (u_1 + u_2) / m + g`` (3,), an ``int`` iteration count >= 0, the solver's time (> 0 if it reports one,
    else NaN), no duals."""
    assert sol.found is True and sol.status == "solved"
    assert sol.x.shape == (N_VAR,) and np.isfinite(sol.x).all()
    np.testing.assert_allclose(sol.a, (sol.x[0:3] + sol.x[3:6]) / obs.mass + GRAVITY_MPS2, atol=1e-12)
    assert type(sol.iterations) is int and sol.iterations >= 0
    assert isinstance(sol.solver_time_us, float)
    if time_reported:
        assert 0.0 < sol.solver_time_us < 1e6
    else:
        assert math.isnan(sol.solver_time_us)
    assert sol.duals is None


def assert_failed(sol: Solution, status: str) -> None:
    """A failed solve: not found, no forces and no acceleration, the given status (never ``"solved"``)."""
    assert sol.found is False and sol.x is None and sol.a is None
    assert sol.status == status != "solved"
    assert type(sol.iterations) is int


def assert_no_hidden_state(backend: QpBackend, observations) -> None:
    """A backend without a warm start: solving the observations again in reverse order, after
    ``reset_warm_start``, gives bit-identical forces and the same iteration counts."""
    first = [solve(backend, obs) for obs in observations]
    backend.reset_warm_start()
    again = [solve(backend, obs) for obs in reversed(observations)][::-1]
    for one, two in zip(first, again):
        np.testing.assert_array_equal(one.x, two.x)
        assert one.iterations == two.iterations


def assert_bad_supports_reported(backend: QpBackend) -> None:
    """Coincident feet give ``singular_support`` and a NaN in the state ``non_finite_input`` (never an exception),
    and the backend, set up once, still solves a good observation exactly afterwards."""
    good = net_force_obs([2.0, 1.0, 40.0])
    set_up(backend, good)
    assert_failed(solve(backend, net_force_obs([0.0, 0.0, 40.0], feet=[[0.1, 0.0, 0.0], [0.1, 0.0, 0.0]])),
                  "singular_support")
    assert_failed(solve(backend, net_force_obs([np.nan, 0.0, 40.0])), "non_finite_input")
    np.testing.assert_allclose(solve(backend, good).x, unconstrained_midpoint_grf([2.0, 1.0, 40.0]), atol=1e-6)


def assert_normal_force_bounds_hold(backend: QpBackend, atol: float) -> None:
    """A desired net force of 3 N up (1.5 N a foot) gives each foot ``u_min`` = 2 N, one of 500 N gives each
    ``u_max`` = 200 N (CoM midway between the feet)."""
    for F_z, u_z in ((3.0, 2.0), (500.0, U_MAX_N)):
        obs = net_force_obs([0.0, 0.0, F_z], u_min=2.0)
        sol = solve(set_up(backend, obs), obs)
        assert sol.found and sol.status == "solved", sol.status
        np.testing.assert_allclose(sol.x, bounded_midpoint_grf(u_z), rtol=0, atol=atol, err_msg=f"F_z = {F_z} N")
