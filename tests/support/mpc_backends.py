"""Driving one MPC backend (governors/mpc/backends/) through its own interface, ``build`` then ``solve``, and
checking what it returns: the KKT conditions of :mod:`tests.support.kkt` on the condensed problem of
:func:`tests.support.mpc_observations.condensed_qp`, and the typed fields of its
:class:`~governors.solution.Solution`."""

from __future__ import annotations

import math

import numpy as np

from governors.mpc.backends import MpcBackend, make_backend
from governors.mpc.problem import MpcModel
from governors.solution import Solution
from tests.support.kkt import ACTIVE_TOL, KktResiduals, kkt_residuals
from tests.support.mpc_observations import condensed_qp, constant_stance_rows, mpc_model

PERTURBATION_MPS2 = 1e-3
"""What is added to every planned input to show that the KKT check rejects a point that is not optimal [m/s^2]."""


def built_backend(name: str, model: MpcModel | None = None, solver_options: dict | None = None,
                  call_mode: str = "buffer") -> MpcBackend:
    """Backend ``name`` of the registry, built for ``model`` (default:
    :func:`~tests.support.mpc_observations.mpc_model`)."""
    model = mpc_model() if model is None else model
    backend = make_backend(name, model.horizon, solver_options or {}, call_mode)
    backend.build(model)
    return backend


def solve(backend: MpcBackend, model: MpcModel, obs, plan: np.ndarray | None = None,
          plan_duals: np.ndarray | None = None, shift: int = 0) -> tuple[Solution, np.ndarray, np.ndarray]:
    """``backend.solve`` on the rows of ``obs``'s stance held over the horizon; returns the solution (its arrays
    copied: a backend hands out its own buffers) and the rows ``J``, ``d`` it was given."""
    J, d = constant_stance_rows(model, obs)
    duals = np.zeros(model.horizon * model.n_rows) if plan_duals is None else plan_duals
    sol = backend.solve(obs, J, d, plan, duals, shift)
    if sol.x is not None:
        sol.x = np.array(sol.x, dtype=float, copy=True)
    if sol.duals is not None:
        sol.duals = np.array(sol.duals, dtype=float, copy=True)
    return sol, J, d


def kkt(model: MpcModel, obs, J: np.ndarray, d: np.ndarray, w: np.ndarray, row_multipliers: np.ndarray | None = None,
        active_tol: float = ACTIVE_TOL) -> KktResiduals:
    """KKT residuals of the plan ``w`` (3N,): with the backend's own ``row_multipliers`` (CasADi's ``lam_g``, whose
    sign convention makes them ``<= 0`` on an active lower bound: ``lam = -lam_g``) or, if None, fitted ones."""
    qp = condensed_qp(model, obs, J, d)
    lam = None if row_multipliers is None else -np.asarray(row_multipliers, float)
    return kkt_residuals(qp, w, nu=np.zeros(0) if lam is not None else None, lam=lam, active_tol=active_tol)


def assert_found(sol: Solution, model: MpcModel, *, time_reported: bool, duals: bool) -> None:
    """A found plan's fields: ``found``, status ``"ok"``, the inputs (3N,), an ``int`` iteration count (a CasADi
    plugin may report -1), the solver's time (> 0 if reported, else NaN), the row multipliers (10N,) if ``duals``."""
    assert sol.found is True and sol.status == "ok"
    assert sol.x.shape == (3 * model.horizon,) and np.isfinite(sol.x).all()
    assert type(sol.iterations) is int and sol.iterations >= -1
    assert isinstance(sol.solver_time_us, float)
    if time_reported:
        assert 0.0 < sol.solver_time_us < 1e7
    else:
        assert math.isnan(sol.solver_time_us)
    if duals:
        assert sol.duals.shape == (model.horizon * model.n_rows,) and np.isfinite(sol.duals).all()
    else:
        assert sol.duals is None
    assert sol.a is None


def assert_failed(sol: Solution, status: str | None = None) -> None:
    """A failed solve: not found, no plan, a status other than ``"ok"`` (``status`` if given)."""
    assert sol.found is False and sol.x is None
    assert isinstance(sol.status, str) and sol.status not in ("ok", "")
    if status is not None:
        assert sol.status == status
    assert type(sol.iterations) is int
