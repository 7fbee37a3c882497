"""Classical RK4 step on the full state, then re-orthonormalisation of ``R_B`` (NumPy reference).

At the start of the step the contact state (stick-slip anchors, odometers) is updated once for the
state the step starts from (:func:`plant.dynamics.update_contact_state`) and then held over the
step (its derivative is zero). ``u_L`` is held constant over the step (zero-order hold). After the RK4 update
``R_B`` is pulled back onto SO(3) by one Newton step of the polar decomposition,
``R <- R (3 I - R^T R) / 2``. RK4 leaves ``R^T R - I`` at about 1e-15 per step
and the Newton step squares that error, so ``R_B`` stays orthonormal to
rounding (tests: < 1e-9 over long runs). It costs two 3x3 products, against an
SVD for the exact polar factor (:func:`polar_factor`, kept for comparison).
The compiled counterpart is :func:`plant.integrate_fast.rk4_step_into`.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from . import dynamics
from . import state as S
from .params import GroundParams, HuskyParams


def orthonormalise(R: np.ndarray) -> np.ndarray:
    """One Newton step of the polar decomposition, ``R (3 I - R^T R) / 2`` (3, 3)."""
    return R @ (1.5 * np.eye(3) - 0.5 * (R.T @ R))


def polar_factor(R: np.ndarray) -> np.ndarray:
    """The nearest rotation (Frobenius norm) to ``R``, by SVD ``U V^T`` (3, 3)."""
    U, _, Vt = np.linalg.svd(R)
    if np.linalg.det(U @ Vt) < 0.0:
        U[:, -1] *= -1.0
    return U @ Vt


def orthonormality_error(R: np.ndarray) -> float:
    """``max |R^T R - I|`` (entrywise) [-]."""
    return float(np.max(np.abs(R.T @ R - np.eye(3))))


def rk4(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, dt: float) -> np.ndarray:
    """One classical Runge-Kutta step of ``xdot = f(x)`` (no projection)."""
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_step(x: np.ndarray, u_L: np.ndarray, dt: float, husky: HuskyParams, ground: GroundParams,
             external_force_N: np.ndarray | None = None) -> np.ndarray:
    """Contact update, one RK4 step of the HROM and re-orthonormalisation of ``R_B`` (STATE_SIZE,).

    Parameters
    ----------
    x : ndarray (STATE_SIZE,)
        State at the start of the step (not modified).
    u_L : ndarray (12,)
        Joint accelerations, held over the step [rad/s^2, m/s^2].
    dt : float
        Step [s].
    external_force_N : ndarray (3,), optional
        A force on the body CoM, world [N], held over the step (a push). None: zero.
    """
    x = dynamics.update_contact_state(x, husky, ground, dt)
    x_next = rk4(lambda z: dynamics.derivative(z, u_L, husky, ground, external_force_N), x, dt)
    x_next[S.ROTATION] = orthonormalise(x_next[S.ROTATION].reshape(3, 3)).ravel()
    return x_next
