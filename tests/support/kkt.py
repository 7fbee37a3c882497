"""First-order optimality (KKT) of a convex QP, checked on a solver's answer.

Standard form::

    minimise    1/2 x'Px + q'x
    subject to  A_eq x = b_eq,   A_in x >= b_in

``x`` is optimal if and only if there are multipliers ``nu`` (free) and ``lam >= 0`` with

* stationarity: ``P x + q - A_eq' nu - A_in' lam = 0``;
* primal feasibility: ``A_eq x = b_eq``, ``A_in x >= b_in``;
* dual feasibility: ``lam >= 0``;
* complementarity: ``lam_i (A_in x - b_in)_i = 0`` for every row.

:func:`kkt_residuals` measures each of them. A backend that reports its multipliers (the CasADi plugins) has
them checked as given; for one that does not, :func:`fit_multipliers` finds the best ones the rows allow
(non-negative, on the rows active at ``x`` only), so that a point that is not optimal shows as a stationarity
residual however the multipliers are chosen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

ACTIVE_TOL = 1e-6
"""Slack below which a row counts as active when multipliers are fitted (units of the row)."""


@dataclass(frozen=True)
class StandardQp:
    """A QP in the standard form of the module docstring (``n`` variables, ``m_eq`` and ``m_in`` rows)."""

    P: np.ndarray
    q: np.ndarray
    A_eq: np.ndarray
    b_eq: np.ndarray
    A_in: np.ndarray
    b_in: np.ndarray


@dataclass(frozen=True)
class KktResiduals:
    """How far a point is from satisfying each KKT condition (every field >= 0; 0 at an exact optimum).

    Attributes
    ----------
    stationarity : float
        ``|P x + q - A_eq' nu - A_in' lam|_inf`` (units of the objective's gradient).
    equality : float
        ``|A_eq x - b_eq|_inf``.
    inequality : float
        Largest violation ``max(b_in - A_in x)`` of an inequality row (0 if every row holds).
    dual : float
        Largest negative multiplier ``max(-lam)`` (0 if every ``lam_i >= 0``).
    complementarity : float
        ``max |lam_i (A_in x - b_in)_i|``.
    """

    stationarity: float
    equality: float
    inequality: float
    dual: float
    complementarity: float

    def worst(self) -> float:
        """The largest residual."""
        return max(self.stationarity, self.equality, self.inequality, self.dual, self.complementarity)


def fit_multipliers(qp: StandardQp, x: np.ndarray, active_tol: float = ACTIVE_TOL) -> tuple[np.ndarray, np.ndarray]:
    """``(nu, lam)``: the multipliers that best satisfy stationarity at ``x``, ``lam >= 0`` and zero on the rows
    whose slack exceeds ``active_tol`` (bounded least squares)."""
    slack = qp.A_in @ x - qp.b_in
    active = np.flatnonzero(slack <= active_tol)
    n_eq = qp.A_eq.shape[0]
    basis = np.hstack((qp.A_eq.T, qp.A_in[active].T))
    lower = np.concatenate((np.full(n_eq, -np.inf), np.zeros(active.size)))
    gradient = qp.P @ x + qp.q
    if basis.shape[1] == 0:
        return np.zeros(0), np.zeros(qp.A_in.shape[0])
    fit = lsq_linear(basis, gradient, bounds=(lower, np.full(basis.shape[1], np.inf)), method="bvls", tol=1e-14)
    lam = np.zeros(qp.A_in.shape[0])
    lam[active] = fit.x[n_eq:]
    return fit.x[:n_eq], lam


def kkt_residuals(qp: StandardQp, x: np.ndarray, nu: np.ndarray | None = None, lam: np.ndarray | None = None,
                  active_tol: float = ACTIVE_TOL) -> KktResiduals:
    """The KKT residuals of ``x`` (n,) for ``qp``; the multipliers ``nu`` (m_eq,) and ``lam`` (m_in,) as given, or
    :func:`fit_multipliers` when ``lam`` is None (``nu`` None with ``lam`` given: fitted for ``lam``)."""
    x = np.asarray(x, float)
    if lam is None:
        nu, lam = fit_multipliers(qp, x, active_tol)
    elif nu is None:
        rest = qp.P @ x + qp.q - qp.A_in.T @ lam
        nu = np.linalg.lstsq(qp.A_eq.T, rest, rcond=None)[0] if qp.A_eq.shape[0] else np.zeros(0)
    slack = qp.A_in @ x - qp.b_in
    gradient = qp.P @ x + qp.q - qp.A_eq.T @ nu - qp.A_in.T @ lam
    return KktResiduals(
        stationarity=float(np.abs(gradient).max()),
        equality=float(np.abs(qp.A_eq @ x - qp.b_eq).max()) if qp.A_eq.shape[0] else 0.0,
        inequality=float(max(0.0, -slack.min())) if slack.size else 0.0,
        dual=float(max(0.0, -lam.min())) if lam.size else 0.0,
        complementarity=float(np.abs(lam * slack).max()) if slack.size else 0.0,
    )
