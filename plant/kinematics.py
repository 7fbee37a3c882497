"""Leg and foot kinematics of the HROM (readable NumPy reference; docs/plant.md section 1).

One leg ``i`` has a hip frontal angle ``phi`` (about body x), a hip sagittal
angle ``gamma`` (about body y) and a length ``r``. The foot vector from the hip,
in the body frame, is

``l_f = R_x(phi) R_y(gamma) [0, 0, -r] = r [-sin g, sin p cos g, -cos p cos g]``

and the foot position in the world is ``p_F = p_B + R_B (l_h + l_f)``.

The leg Jacobian ``J = d l_f / d(phi, gamma, r)`` has mutually orthogonal
columns of lengths ``r cos(gamma)``, ``r`` and ``1``, so it is inverted in
closed form; it is singular at ``r = 0`` and ``cos(gamma) = 0``.

The leg functions broadcast: ``phi``, ``gamma``, ``r`` may be scalars (one leg)
or arrays of equal shape (e.g. (4,) for all legs); vectors get a trailing
axis of length 3. The compiled counterparts are in :mod:`plant.kinematics_fast`.
"""

from __future__ import annotations

import numpy as np

from . import state as S
from .exceptions import InputError, ShapeError
from .params import HuskyParams

MIN_LEG_LENGTH_M = 1e-9
"""Leg length below which inverse kinematics is undefined [m]."""

MIN_COS_GAMMA = 1e-9
"""``cos(gamma)`` below which the frontal angle is undefined (foot level with the hip in y-z) [-]."""


# --------------------------------------------------------------------------- one leg (body frame)
def leg_vector(phi: np.ndarray | float, gamma: np.ndarray | float, r: np.ndarray | float) -> np.ndarray:
    """Foot vector from the hip, body frame, ``l_f = R_x(phi) R_y(gamma) [0, 0, -r]``.

    Parameters
    ----------
    phi, gamma : float or ndarray
        Hip frontal and sagittal angles [rad].
    r : float or ndarray
        Leg length [m].

    Returns
    -------
    ndarray (..., 3)
        ``l_f`` [m].
    """
    phi, gamma, r = np.broadcast_arrays(np.asarray(phi, float), np.asarray(gamma, float), np.asarray(r, float))
    sp, cp, sg, cg = np.sin(phi), np.cos(phi), np.sin(gamma), np.cos(gamma)
    return np.stack([-r * sg, r * sp * cg, -r * cp * cg], axis=-1)


def leg_jacobian(phi: np.ndarray | float, gamma: np.ndarray | float, r: np.ndarray | float) -> np.ndarray:
    """Leg Jacobian ``J = d l_f / d(phi, gamma, r)``, body frame.

    Returns
    -------
    ndarray (..., 3, 3)
        Columns ``d l_f/d phi`` [m/rad], ``d l_f/d gamma`` [m/rad], ``d l_f/d r`` [-].
    """
    phi, gamma, r = np.broadcast_arrays(np.asarray(phi, float), np.asarray(gamma, float), np.asarray(r, float))
    sp, cp, sg, cg = np.sin(phi), np.cos(phi), np.sin(gamma), np.cos(gamma)
    zero = np.zeros_like(phi)
    d_phi = np.stack([zero, r * cp * cg, r * sp * cg], axis=-1)
    d_gamma = np.stack([-r * cg, -r * sp * sg, r * cp * sg], axis=-1)
    d_r = np.stack([-sg, sp * cg, -cp * cg], axis=-1)
    return np.stack([d_phi, d_gamma, d_r], axis=-1)


def leg_velocity(phi, gamma, r, phi_rate, gamma_rate, r_rate) -> np.ndarray:
    """Foot velocity relative to the hip, body frame, ``dl_f/dt = J qd`` [m/s], shape (..., 3)."""
    phi, gamma, r, pd, gd, rd = np.broadcast_arrays(*(np.asarray(v, float) for v in
                                                      (phi, gamma, r, phi_rate, gamma_rate, r_rate)))
    sp, cp, sg, cg = np.sin(phi), np.cos(phi), np.sin(gamma), np.cos(gamma)
    # J qd with the columns of leg_jacobian written out
    return np.stack([-r * cg * gd - sg * rd,
                     r * cp * cg * pd - r * sp * sg * gd + sp * cg * rd,
                     r * sp * cg * pd + r * cp * sg * gd - cp * cg * rd], axis=-1)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` along the last axis (broadcasting), written out: ``np.cross`` is slow on tiny arrays."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def leg_jacobian_rate_term(phi, gamma, r, phi_rate, gamma_rate, r_rate) -> np.ndarray:
    """The velocity-product term ``(dJ/dt) qd`` of the foot acceleration, body frame [m/s^2].

    The foot acceleration relative to the hip is ``d2 l_f/dt2 = J qdd + (dJ/dt) qd``.

    Returns
    -------
    ndarray (..., 3)
    """
    phi, gamma, r, pd, gd, rd = np.broadcast_arrays(*(np.asarray(v, float) for v in
                                                      (phi, gamma, r, phi_rate, gamma_rate, r_rate)))
    sp, cp, sg, cg = np.sin(phi), np.cos(phi), np.sin(gamma), np.cos(gamma)
    zero = np.zeros_like(phi)
    # second derivatives of l_f = r [-sg, sp cg, -cp cg]
    l_pp = np.stack([zero, -r * sp * cg, r * cp * cg], axis=-1)
    l_gg = np.stack([r * sg, -r * sp * cg, r * cp * cg], axis=-1)
    l_pg = np.stack([zero, -r * cp * sg, -r * sp * sg], axis=-1)
    l_pr = np.stack([zero, cp * cg, sp * cg], axis=-1)
    l_gr = np.stack([-cg, -sp * sg, cp * sg], axis=-1)
    e = lambda a: a[..., None]  # noqa: E731  (broadcast a rate over the vector axis)
    return (l_pp * e(pd * pd) + l_gg * e(gd * gd) + 2.0 * l_pg * e(pd * gd)
            + 2.0 * l_pr * e(pd * rd) + 2.0 * l_gr * e(gd * rd))


def _leg_vector_array(field: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(field, value, "a finite real array of shape (..., 3)") from None
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ShapeError(field, arr.shape, "(..., 3)")
    if not np.all(np.isfinite(arr)):
        raise InputError(field, arr.tolist(), "finite real numbers")
    return arr


def leg_ik(l_f) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse kinematics of one or several legs: ``(phi, gamma, r)`` from ``l_f``.

    Parameters
    ----------
    l_f : array_like (..., 3)
        Foot vector from the hip, body frame [m].

    Returns
    -------
    phi : ndarray (...)
        Hip frontal angle in (-pi, pi] [rad], ``atan2(l_y, -l_z)``.
    gamma : ndarray (...)
        Hip sagittal angle in [-pi/2, pi/2] [rad], ``atan2(-l_x, sqrt(l_y^2 + l_z^2))``.
    r : ndarray (...)
        Leg length ``|l_f|`` > 0 [m].

    Raises
    ------
    InputError
        If ``|l_f|`` is below :data:`MIN_LEG_LENGTH_M` or the foot lies on the hip's x axis
        (frontal angle undefined).
    """
    lf = _leg_vector_array("l_f", l_f)
    lx, ly, lz = lf[..., 0], lf[..., 1], lf[..., 2]
    r = np.sqrt(lx * lx + ly * ly + lz * lz)
    rho = np.sqrt(ly * ly + lz * lz)
    if np.any(r < MIN_LEG_LENGTH_M):
        raise InputError("l_f", lf.tolist(), f"a foot vector of length >= {MIN_LEG_LENGTH_M} m")
    if np.any(rho < MIN_COS_GAMMA * r):
        raise InputError("l_f", lf.tolist(), "a foot vector off the hip's x axis (cos(gamma) > 0)")
    return np.arctan2(ly, -lz), np.arctan2(-lx, rho), r


def leg_ik_rates(l_f, l_f_rate) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Joint values and rates from the foot vector and its rate (body frame).

    Parameters
    ----------
    l_f, l_f_rate : array_like (..., 3)
        Foot vector from the hip [m] and its time derivative in the body frame [m/s].

    Returns
    -------
    phi, gamma, r, phi_rate, gamma_rate, r_rate : ndarray (...)
        [rad, rad, m, rad/s, rad/s, m/s]; ``qd = J^{-1} l_f_rate`` with the closed-form inverse.
    """
    phi, gamma, r = leg_ik(l_f)
    ld = _leg_vector_array("l_f_rate", l_f_rate)
    qd = _apply_inverse_jacobian(phi, gamma, r, np.broadcast_to(ld, np.shape(r) + (3,)))
    return phi, gamma, r, qd[..., 0], qd[..., 1], qd[..., 2]


def leg_ik_accelerations(l_f, l_f_rate, l_f_accel) -> np.ndarray:
    """Joint accelerations giving a foot acceleration relative to the hip (body frame).

    ``qdd = J^{-1} (l_f_accel - (dJ/dt) qd)``, with ``qd`` from :func:`leg_ik_rates`.

    Returns
    -------
    ndarray (..., 3)
        ``[phidd, gammadd, rdd]`` [rad/s^2, rad/s^2, m/s^2].
    """
    phi, gamma, r, pd, gd, rd = leg_ik_rates(l_f, l_f_rate)
    la = _leg_vector_array("l_f_accel", l_f_accel)
    bias = leg_jacobian_rate_term(phi, gamma, r, pd, gd, rd)
    return _apply_inverse_jacobian(phi, gamma, r, la - bias)


def _apply_inverse_jacobian(phi, gamma, r, vec) -> np.ndarray:
    # J has orthogonal columns c_k, so J^{-1} v = [c_k . v / |c_k|^2]_k.
    jac = leg_jacobian(phi, gamma, r)
    cols_dot_v = np.einsum("...ik,...i->...k", jac, vec)
    norms2 = np.einsum("...ik,...ik->...k", jac, jac)
    return cols_dot_v / norms2


# --------------------------------------------------------------------------- whole robot (world frame)
def rotation(x: np.ndarray) -> np.ndarray:
    """Body-to-world rotation ``R_B`` (3, 3) from the state (stored row-major)."""
    return x[S.ROTATION].reshape(3, 3)


def foot_vectors_body(x: np.ndarray, husky: HuskyParams) -> np.ndarray:
    """Feet relative to the CoM in the body frame, ``l_h + l_f`` (4, 3) [m]."""
    return husky.hip_offsets + leg_vector(x[S.PHI], x[S.GAMMA], x[S.LENGTH])


def foot_velocities_body(x: np.ndarray) -> np.ndarray:
    """Feet velocities relative to the hips, body-frame derivative ``dl_f/dt`` (4, 3) [m/s]."""
    return leg_velocity(x[S.PHI], x[S.GAMMA], x[S.LENGTH], x[S.PHI_RATE], x[S.GAMMA_RATE], x[S.LENGTH_RATE])


def foot_positions(x: np.ndarray, husky: HuskyParams) -> np.ndarray:
    """Foot positions, world frame, ``p_F = p_B + R_B (l_h + l_f)`` (4, 3) [m]."""
    return x[S.POSITION] + foot_vectors_body(x, husky) @ rotation(x).T


def foot_velocities(x: np.ndarray, husky: HuskyParams) -> np.ndarray:
    """Foot velocities, world frame, ``v_B + R_B (w_B x (l_h + l_f) + dl_f/dt)`` (4, 3) [m/s]."""
    rel = foot_vectors_body(x, husky)
    rel_rate = cross(x[S.OMEGA], rel) + foot_velocities_body(x)
    return x[S.VELOCITY] + rel_rate @ rotation(x).T


def joints_from_feet_body(feet_body, husky: HuskyParams, feet_body_rate=None) -> tuple[np.ndarray, np.ndarray]:
    """Inverse kinematics of all four legs, in the state's joint layout.

    Parameters
    ----------
    feet_body : array_like (4, 3)
        Foot positions relative to the CoM, body frame (``l_h + l_f``) [m].
    husky : HuskyParams
        Supplies the hip offsets.
    feet_body_rate : array_like (4, 3), optional
        Their body-frame time derivatives (relative to the body) [m/s]; zero if omitted.

    Returns
    -------
    q_L : ndarray (12,)
        ``[phi(4), gamma(4), r(4)]`` [rad, rad, m].
    qd_L : ndarray (12,)
        ``[phid(4), gammad(4), rd(4)]`` [rad/s, rad/s, m/s].
    """
    feet = _leg_vector_array("feet_body", feet_body)
    if feet.shape != (4, 3):
        raise ShapeError("feet_body", feet.shape, (4, 3))
    rate = np.zeros((4, 3)) if feet_body_rate is None else _leg_vector_array("feet_body_rate", feet_body_rate)
    if rate.shape != (4, 3):
        raise ShapeError("feet_body_rate", rate.shape, (4, 3))
    phi, gamma, r, pd, gd, rd = leg_ik_rates(feet - husky.hip_offsets, rate)
    return np.concatenate([phi, gamma, r]), np.concatenate([pd, gd, rd])
