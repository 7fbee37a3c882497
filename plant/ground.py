"""Compliant ground with Stribeck friction (paper eq. 7; DESIGN.md section 3). NumPy reference.

For a foot at height ``z <= 0`` (world frame, ground at z = 0):

* normal: ``u_z = max(0, -k_gz z - k_dz zdot)`` (no adhesion);
* friction, per horizontal axis ``a`` in {x, y} of the world frame:
  ``u_a = -s(adot) u_z tanh(adot / v_eps) - mu_v adot``,
  ``s(v) = mu_c - (mu_c - mu_s) exp(-(v / v_s)^2)``.

A foot with ``z > 0`` gets no force. The sign function is regularised by
``tanh(v / v_eps)`` (DESIGN.md allows it); see docs/plant.md for the choice of
``v_eps`` and the creep it implies. The viscous term follows the paper
literally: it acts whenever the foot is at or below the surface, also while
the normal force is clipped at zero (a foot leaving the ground fast).
The compiled counterpart is :func:`plant.fast.ground_forces`.
"""

from __future__ import annotations

import math

import numpy as np

from .params import GroundParams


def stribeck_coefficient(slip_speed_mps: np.ndarray | float, ground: GroundParams) -> np.ndarray:
    """Friction coefficient ``s(v) = mu_c - (mu_c - mu_s) exp(-(v / v_s)^2)`` [-].

    Equal to ``mu_s`` at zero slip and tends to ``mu_c`` at high slip speed.
    """
    v = np.asarray(slip_speed_mps, dtype=float)
    return ground.mu_c - (ground.mu_c - ground.mu_s) * np.exp(-(v / ground.v_s) ** 2)


def regularised_sign(v_mps: np.ndarray | float, ground: GroundParams) -> np.ndarray:
    """``tanh(v / v_eps)``, the smooth stand-in for ``sgn(v)`` [-]."""
    return np.tanh(np.asarray(v_mps, dtype=float) / ground.v_eps)


def normal_force(height_m: np.ndarray, height_rate_mps: np.ndarray, ground: GroundParams) -> np.ndarray:
    """Normal force ``max(0, -k_gz z - k_dz zdot)`` for feet at or below the surface, else 0 [N]."""
    z = np.asarray(height_m, dtype=float)
    zd = np.asarray(height_rate_mps, dtype=float)
    push = np.maximum(0.0, -ground.k_gz * z - ground.k_dz * zd)
    return np.where(z <= 0.0, push, 0.0)


def friction_force(slip_velocity_mps: np.ndarray, normal_force_N: np.ndarray, ground: GroundParams) -> np.ndarray:
    """Friction along one horizontal axis, ``-s(v) u_z tanh(v / v_eps) - mu_v v`` [N].

    Apply only to feet in contact (the caller zeroes feet above ground).
    """
    v = np.asarray(slip_velocity_mps, dtype=float)
    return -stribeck_coefficient(v, ground) * normal_force_N * regularised_sign(v, ground) - ground.mu_v * v


def contact_forces(foot_pos_m: np.ndarray, foot_vel_mps: np.ndarray, ground: GroundParams) -> np.ndarray:
    """Ground reaction force on each foot, world frame.

    Parameters
    ----------
    foot_pos_m : ndarray (n, 3)
        Foot positions, world frame [m].
    foot_vel_mps : ndarray (n, 3)
        Foot velocities, world frame [m/s].
    ground : GroundParams

    Returns
    -------
    ndarray (n, 3)
        ``u_g`` per foot [N]; zero rows for feet above ground (z > 0).
    """
    z = foot_pos_m[:, 2]
    in_contact = z <= 0.0
    u_z = normal_force(z, foot_vel_mps[:, 2], ground)
    u_xy = friction_force(foot_vel_mps[:, :2], u_z[:, None], ground)
    forces = np.concatenate([u_xy, u_z[:, None]], axis=1)
    return np.where(in_contact[:, None], forces, 0.0)


def static_penetration_m(load_N: float, ground: GroundParams) -> float:
    """Depth at which a foot carries ``load_N`` at rest, ``load / k_gz`` [m]."""
    return float(load_N) / ground.k_gz


def steady_slip_speed_mps(tangential_force_N: float, normal_force_N: float, ground: GroundParams) -> float:
    """Slip speed at which the ground model's friction balances a steady tangential load [m/s].

    Solves ``F = s(v) u_z tanh(v / v_eps) + mu_v v`` for the smallest ``v >= 0`` (bisection on
    the first bracketing interval of a fine grid). Below the friction limit this is the creep a
    stance foot shows under the regularised sign; above it, the sliding speed.

    Parameters
    ----------
    tangential_force_N : float
        Magnitude of the tangential load the foot holds [N].
    normal_force_N : float
        Normal force ``u_z`` >= 0 [N].
    """
    F = abs(float(tangential_force_N))
    u_z = float(normal_force_N)
    resist = lambda v: float(stribeck_coefficient(v, ground)) * u_z * math.tanh(v / ground.v_eps) + ground.mu_v * v  # noqa: E731
    if F == 0.0:
        return 0.0
    grid = np.concatenate([[0.0], np.geomspace(1e-9, 1e4, 2000)])
    lo = 0.0
    for hi in grid[1:]:
        if resist(hi) >= F:
            break
        lo = hi
    else:  # pragma: no cover - F beyond mu_c u_z + mu_v 1e4
        return math.inf
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if resist(mid) < F:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def creep_speed_mps(tangential_force_N: float, normal_force_N: float, ground: GroundParams,
                    coefficient: float | None = None) -> float:
    """Closed-form creep estimate ``v_eps atanh(F / (s u_z))`` [m/s] (viscous term neglected).

    ``coefficient`` is the ``s`` to use; default ``mu_c``, the value ``s(v)`` takes at creep speeds
    well above ``v_s`` (with the defaults ``v_s = 1e-3 << v_eps``, i.e. for every load ratio above
    ~0.15 of the limit). Returns ``inf`` at or above ``s u_z``. :func:`steady_slip_speed_mps`
    solves the full equation.
    """
    s = ground.mu_c if coefficient is None else float(coefficient)
    ratio = abs(float(tangential_force_N)) / (s * float(normal_force_N))
    return float(ground.v_eps * np.arctanh(ratio)) if ratio < 1.0 else float("inf")
