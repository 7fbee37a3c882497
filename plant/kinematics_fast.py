"""Compiled (numba) twin of :mod:`plant.kinematics`: one leg's kinematics and the feet of the whole robot.

Every kernel is ``@njit(cache=True)``, takes plain float64 arrays and floats (``x`` the state,
:mod:`plant.state`; ``body`` the packed body, :func:`plant.params_fast.pack_params`) and mirrors the NumPy
reference function named in its docstring; ``tests/plant/test_hrom.py`` and ``tests/plant/test_kinematics.py``
hold them equal to 1e-12. Nothing here validates its input.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant.params_fast import B_HIPS
from plant.state import I_GAMMA, I_GAMMA_RATE, I_LENGTH, I_LENGTH_RATE, I_OMEGA, I_PHI, I_PHI_RATE, I_POS, I_ROT, I_VEL


@njit(cache=True)
def leg_vector(phi: float, gamma: float, r: float, out: np.ndarray) -> None:
    """``l_f = R_x(phi) R_y(gamma) [0, 0, -r]`` into ``out`` (3,) (ref. :func:`plant.kinematics.leg_vector`)."""
    sp, cp, sg, cg = math.sin(phi), math.cos(phi), math.sin(gamma), math.cos(gamma)
    out[0] = -r * sg
    out[1] = r * sp * cg
    out[2] = -r * cp * cg


@njit(cache=True)
def leg_jacobian(phi: float, gamma: float, r: float, out: np.ndarray) -> None:
    """``d l_f / d(phi, gamma, r)`` into ``out`` (3, 3), columns per joint (ref. ``leg_jacobian``)."""
    sp, cp, sg, cg = math.sin(phi), math.cos(phi), math.sin(gamma), math.cos(gamma)
    out[0, 0] = 0.0
    out[1, 0] = r * cp * cg
    out[2, 0] = r * sp * cg
    out[0, 1] = -r * cg
    out[1, 1] = -r * sp * sg
    out[2, 1] = r * cp * sg
    out[0, 2] = -sg
    out[1, 2] = sp * cg
    out[2, 2] = -cp * cg


@njit(cache=True)
def leg_jacobian_rate_term(phi: float, gamma: float, r: float, pd: float, gd: float, rd: float,
                           out: np.ndarray) -> None:
    """``(dJ/dt) qd`` into ``out`` (3,) [m/s^2] (ref. :func:`plant.kinematics.leg_jacobian_rate_term`)."""
    sp, cp, sg, cg = math.sin(phi), math.cos(phi), math.sin(gamma), math.cos(gamma)
    pp, gg, pg, pr, gr = pd * pd, gd * gd, 2.0 * pd * gd, 2.0 * pd * rd, 2.0 * gd * rd
    out[0] = r * sg * gg - cg * gr
    out[1] = -r * sp * cg * pp - r * sp * cg * gg - r * cp * sg * pg + cp * cg * pr - sp * sg * gr
    out[2] = r * cp * cg * pp + r * cp * cg * gg - r * sp * sg * pg + sp * cg * pr + cp * sg * gr


@njit(cache=True)
def leg_ik(lx: float, ly: float, lz: float) -> tuple[float, float, float]:
    """``(phi, gamma, r)`` from ``l_f`` (ref. :func:`plant.kinematics.leg_ik`; unchecked: r > 0 assumed)."""
    rho = math.sqrt(ly * ly + lz * lz)
    return math.atan2(ly, -lz), math.atan2(-lx, rho), math.sqrt(lx * lx + ly * ly + lz * lz)


@njit(cache=True)
def _inverse_jacobian_apply(phi: float, gamma: float, r: float, v0: float, v1: float, v2: float,
                            out: np.ndarray) -> None:
    # J has orthogonal columns of squared lengths (r cg)^2, r^2, 1.
    sp, cp, sg, cg = math.sin(phi), math.cos(phi), math.sin(gamma), math.cos(gamma)
    out[0] = (r * cp * cg * v1 + r * sp * cg * v2) / (r * r * cg * cg)
    out[1] = (-r * cg * v0 - r * sp * sg * v1 + r * cp * sg * v2) / (r * r)
    out[2] = -sg * v0 + sp * cg * v1 - cp * cg * v2


@njit(cache=True)
def leg_ik_rates(l_f: np.ndarray, l_f_rate: np.ndarray, out: np.ndarray) -> None:
    """``[phi, gamma, r, phid, gammad, rd]`` into ``out`` (6,) (ref. ``leg_ik_rates``)."""
    phi, gamma, r = leg_ik(l_f[0], l_f[1], l_f[2])
    out[0], out[1], out[2] = phi, gamma, r
    rates = np.empty(3)
    _inverse_jacobian_apply(phi, gamma, r, l_f_rate[0], l_f_rate[1], l_f_rate[2], rates)
    out[3], out[4], out[5] = rates[0], rates[1], rates[2]


@njit(cache=True)
def leg_ik_accelerations(l_f: np.ndarray, l_f_rate: np.ndarray, l_f_accel: np.ndarray, out: np.ndarray) -> None:
    """``qdd = J^{-1} (l_f_accel - (dJ/dt) qd)`` into ``out`` (3,) (ref. ``leg_ik_accelerations``)."""
    q = np.empty(6)
    leg_ik_rates(l_f, l_f_rate, q)
    bias = np.empty(3)
    leg_jacobian_rate_term(q[0], q[1], q[2], q[3], q[4], q[5], bias)
    _inverse_jacobian_apply(q[0], q[1], q[2], l_f_accel[0] - bias[0], l_f_accel[1] - bias[1],
                            l_f_accel[2] - bias[2], out)


@njit(cache=True)
def feet_body_into(x: np.ndarray, body: np.ndarray, lever: np.ndarray, lever_rate: np.ndarray) -> None:
    """Each foot relative to the CoM and its rate, body frame, into ``lever`` (4, 3) = ``l_h + l_f`` [m] and
    ``lever_rate`` (4, 3) = ``dl_f/dt`` [m/s] (ref. :func:`plant.kinematics.foot_vectors_body`,
    :func:`plant.kinematics.foot_velocities_body`)."""
    for i in range(4):
        phi, gamma, r = x[I_PHI + i], x[I_GAMMA + i], x[I_LENGTH + i]
        pd, gd, rd = x[I_PHI_RATE + i], x[I_GAMMA_RATE + i], x[I_LENGTH_RATE + i]
        sp, cp, sg, cg = math.sin(phi), math.cos(phi), math.sin(gamma), math.cos(gamma)
        lever[i, 0] = body[B_HIPS + 3 * i] - r * sg
        lever[i, 1] = body[B_HIPS + 3 * i + 1] + r * sp * cg
        lever[i, 2] = body[B_HIPS + 3 * i + 2] - r * cp * cg
        lever_rate[i, 0] = -r * cg * gd - sg * rd
        lever_rate[i, 1] = r * cp * cg * pd - r * sp * sg * gd + sp * cg * rd
        lever_rate[i, 2] = r * sp * cg * pd + r * cp * sg * gd - cp * cg * rd


@njit(cache=True)
def feet_world_into(x: np.ndarray, lever: np.ndarray, lever_rate: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> None:
    """Foot positions and velocities, world frame, into ``pos``, ``vel`` (4, 3) from the body-frame ``lever`` and
    ``lever_rate`` of :func:`feet_body_into`: ``p_B + R_B lever``, ``v_B + R_B (w_B x lever + lever_rate)``."""
    wx, wy, wz = x[I_OMEGA], x[I_OMEGA + 1], x[I_OMEGA + 2]
    for i in range(4):
        a0, a1, a2 = lever[i, 0], lever[i, 1], lever[i, 2]
        b0 = wy * a2 - wz * a1 + lever_rate[i, 0]
        b1 = wz * a0 - wx * a2 + lever_rate[i, 1]
        b2 = wx * a1 - wy * a0 + lever_rate[i, 2]
        for k in range(3):
            r0, r1, r2 = x[I_ROT + 3 * k], x[I_ROT + 1 + 3 * k], x[I_ROT + 2 + 3 * k]
            pos[i, k] = x[I_POS + k] + r0 * a0 + r1 * a1 + r2 * a2
            vel[i, k] = x[I_VEL + k] + r0 * b0 + r1 * b1 + r2 * b2


@njit(cache=True)
def foot_kinematics(x: np.ndarray, body: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> None:
    """Foot positions and velocities, world frame, into ``pos`` and ``vel`` (4, 3), in one pass (ref.
    :func:`plant.kinematics.foot_positions`, :func:`plant.kinematics.foot_velocities`)."""
    lever = np.empty((4, 3))
    lever_rate = np.empty((4, 3))
    feet_body_into(x, body, lever, lever_rate)
    feet_world_into(x, lever, lever_rate, pos, vel)


@njit(cache=True)
def foot_positions(x: np.ndarray, body: np.ndarray, out: np.ndarray) -> None:
    """Foot positions, world frame, into ``out`` (4, 3) (ref. :func:`plant.kinematics.foot_positions`)."""
    foot_kinematics(x, body, out, np.empty((4, 3)))


@njit(cache=True)
def foot_velocities(x: np.ndarray, body: np.ndarray, out: np.ndarray) -> None:
    """Foot velocities, world frame, into ``out`` (4, 3) (ref. :func:`plant.kinematics.foot_velocities`)."""
    foot_kinematics(x, body, np.empty((4, 3)), out)
