"""Compiled (numba) twin of :mod:`plant.dynamics`: the state's rates and the per-foot ground forces.

The kernels take the state ``x`` (:mod:`plant.state`), the joint accelerations ``u_L`` (12,) and the packed
``body`` and ``ground`` (:func:`plant.params_fast.pack_params`). The ``*_level_into`` / ``*_surface_into``
pairs are the stages of :mod:`plant.integrate_fast` on the two kinds of ground (level without patches, or
not: :func:`plant.params_fast.uniform_level`), with the contact anchors held and the caller's scratch.
Each kernel mirrors the NumPy reference named in its docstring; nothing here validates its input.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plant.ground_fast import (
    contact_forces_into,
    contact_forces_level_into,
    contact_forces_surface_into,
    update_contact_into,
)
from plant.kinematics_fast import feet_body_into, feet_world_into, foot_kinematics
from plant.params import GRAVITY_MPS2
from plant.params_fast import B_FORCE, B_INERTIA, B_MASS, uniform_level
from plant.state import (
    CONTACT_STATE_SIZE,
    I_ANCHOR,
    I_OMEGA,
    I_PHI,
    I_POS,
    I_QD,
    I_ROT,
    I_SLID,
    I_VEL,
    RIGID_STATE_SIZE,
    STATE_SIZE,
)

_GRAVITY_Z = float(GRAVITY_MPS2[2])
if GRAVITY_MPS2[0] != 0.0 or GRAVITY_MPS2[1] != 0.0:  # pragma: no cover - the kernels assume g along z
    raise ImportError("plant.dynamics_fast assumes gravity along world z")


@njit(cache=True)
def foot_states(x: np.ndarray, body: np.ndarray, ground: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                forces: np.ndarray, sliding: np.ndarray) -> None:
    """The foot positions and velocities (:func:`plant.kinematics_fast.foot_kinematics`), the ground forces
    (:func:`ground_forces`) and the sliding flags at once, into ``pos``, ``vel``, ``forces`` (4, 3) and
    ``sliding`` (4,) (1.0 where the foot slides): the leg kinematics are evaluated once instead of three times."""
    foot_kinematics(x, body, pos, vel)
    contact_forces_into(pos, vel, x[I_ANCHOR:I_SLID], ground, forces, sliding)


@njit(cache=True)
def ground_forces(x: np.ndarray, body: np.ndarray, ground: np.ndarray, out: np.ndarray) -> None:
    """Ground force per foot, world frame, into ``out`` (4, 3) (ref. :func:`plant.dynamics.ground_forces`)."""
    foot_states(x, body, ground, np.empty((4, 3)), np.empty((4, 3)), out, np.empty(4))


@njit(cache=True)
def sliding_feet(x: np.ndarray, body: np.ndarray, ground: np.ndarray, out: np.ndarray) -> None:
    """1.0 per sliding foot, else 0.0, into ``out`` (4,) (ref. :func:`plant.dynamics.sliding_feet`)."""
    foot_states(x, body, ground, np.empty((4, 3)), np.empty((4, 3)), np.empty((4, 3)), out)


@njit(cache=True)
def update_contact_state_into(x: np.ndarray, body: np.ndarray, ground: np.ndarray, dt: float, out: np.ndarray) -> None:
    """``out`` (STATE_SIZE,) = ``x`` with the contact state updated for a step ``dt`` (ref.
    :func:`plant.dynamics.update_contact_state`); ``out`` may be ``x``."""
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    foot_kinematics(x, body, pos, vel)
    contact = np.empty(CONTACT_STATE_SIZE)
    update_contact_into(x, pos, vel, ground, dt, contact)
    for j in range(RIGID_STATE_SIZE):
        out[j] = x[j]
    for j in range(CONTACT_STATE_SIZE):
        out[I_ANCHOR + j] = contact[j]


@njit(cache=True)
def derivative_level_into(x: np.ndarray, u: np.ndarray, body: np.ndarray, ground: np.ndarray, anchors: np.ndarray,
                          out: np.ndarray, lever: np.ndarray, lever_rate: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                          forces: np.ndarray, sliding: np.ndarray) -> None:
    """``out[0:42]`` = the rigid-body and leg rates at ``x`` with the contact ``anchors`` (8,), level ground
    without patches (:func:`derivative_surface_into` otherwise)."""
    feet_body_into(x, body, lever, lever_rate)
    feet_world_into(x, lever, lever_rate, pos, vel)
    rates_level_into(x, u, body, ground, anchors, out, lever, pos, vel, forces, sliding)


@njit(cache=True)
def rates_level_into(x: np.ndarray, u: np.ndarray, body: np.ndarray, ground: np.ndarray, anchors: np.ndarray,
                     out: np.ndarray, lever: np.ndarray, pos: np.ndarray, vel: np.ndarray, forces: np.ndarray,
                     sliding: np.ndarray) -> None:
    """:func:`derivative_level_into` after the foot kinematics (``lever``, ``pos``, ``vel``) are known."""
    contact_forces_level_into(pos, vel, anchors, ground, forces, sliding)
    _body_rates(x, u, body, forces, lever, out)


@njit(cache=True)
def derivative_surface_into(x: np.ndarray, u: np.ndarray, body: np.ndarray, ground: np.ndarray,
                            anchors: np.ndarray, out: np.ndarray, lever: np.ndarray, lever_rate: np.ndarray,
                            pos: np.ndarray, vel: np.ndarray, forces: np.ndarray, sliding: np.ndarray) -> None:
    """:func:`derivative_level_into` on a slope and/or with friction patches
    (:func:`plant.ground_fast.contact_forces_surface_into`)."""
    feet_body_into(x, body, lever, lever_rate)
    feet_world_into(x, lever, lever_rate, pos, vel)
    rates_surface_into(x, u, body, ground, anchors, out, lever, pos, vel, forces, sliding)


@njit(cache=True)
def rates_surface_into(x: np.ndarray, u: np.ndarray, body: np.ndarray, ground: np.ndarray, anchors: np.ndarray,
                       out: np.ndarray, lever: np.ndarray, pos: np.ndarray, vel: np.ndarray, forces: np.ndarray,
                       sliding: np.ndarray) -> None:
    """:func:`rates_level_into` on a slope and/or with friction patches."""
    contact_forces_surface_into(pos, vel, anchors, ground, forces, sliding)
    _body_rates(x, u, body, forces, lever, out)


@njit(cache=True)
def _body_rates(x: np.ndarray, u: np.ndarray, body: np.ndarray, forces: np.ndarray, lever: np.ndarray,
                out: np.ndarray) -> None:
    """``out[0:42]``: the Newton-Euler rates for the ground forces ``forces`` (4, 3) at the feet ``lever``
    (body frame, relative to the CoM) and the external force in ``body``."""
    mass = body[B_MASS]
    ix, iy, iz = body[B_INERTIA], body[B_INERTIA + 1], body[B_INERTIA + 2]
    wx, wy, wz = x[I_OMEGA], x[I_OMEGA + 1], x[I_OMEGA + 2]
    # the net force starts from the external force on the CoM (+0.0 when none: the sum is then the
    # ground forces' sum, bit for bit)
    fx, fy, fz = body[B_FORCE], body[B_FORCE + 1], body[B_FORCE + 2]
    tx = ty = tz = 0.0
    for i in range(4):
        ux, uy, uz = forces[i, 0], forces[i, 1], forces[i, 2]
        fx += ux
        fy += uy
        fz += uz
        # R^T u (R row-major: R[k, j] = x[I_ROT + 3k + j])
        b0 = x[I_ROT] * ux + x[I_ROT + 3] * uy + x[I_ROT + 6] * uz
        b1 = x[I_ROT + 1] * ux + x[I_ROT + 4] * uy + x[I_ROT + 7] * uz
        b2 = x[I_ROT + 2] * ux + x[I_ROT + 5] * uy + x[I_ROT + 8] * uz
        a0, a1, a2 = lever[i, 0], lever[i, 1], lever[i, 2]
        tx += a1 * b2 - a2 * b1
        ty += a2 * b0 - a0 * b2
        tz += a0 * b1 - a1 * b0
    for j in range(12):
        out[I_PHI + j] = x[I_QD + j]
        out[I_QD + j] = u[j]
    # dR/dt = R [w]x: row k of R times [w]x
    for k in range(3):
        r0, r1, r2 = x[I_ROT + 3 * k], x[I_ROT + 1 + 3 * k], x[I_ROT + 2 + 3 * k]
        out[I_ROT + 3 * k] = r1 * wz - r2 * wy
        out[I_ROT + 1 + 3 * k] = r2 * wx - r0 * wz
        out[I_ROT + 2 + 3 * k] = r0 * wy - r1 * wx
    out[I_POS] = x[I_VEL]
    out[I_POS + 1] = x[I_VEL + 1]
    out[I_POS + 2] = x[I_VEL + 2]
    out[I_VEL] = fx / mass
    out[I_VEL + 1] = fy / mass
    out[I_VEL + 2] = _GRAVITY_Z + fz / mass
    # I dw/dt = tau - w x (I w)
    hx, hy, hz = ix * wx, iy * wy, iz * wz
    out[I_OMEGA] = (tx - (wy * hz - wz * hy)) / ix
    out[I_OMEGA + 1] = (ty - (wz * hx - wx * hz)) / iy
    out[I_OMEGA + 2] = (tz - (wx * hy - wy * hx)) / iz


@njit(cache=True)
def derivative_into(x: np.ndarray, u_L: np.ndarray, body: np.ndarray, ground: np.ndarray, out: np.ndarray) -> None:
    """``xdot = f(x, u_L, u_g(x))`` into ``out`` (STATE_SIZE,), zero over the contact state (ref.
    :func:`plant.dynamics.derivative`)."""
    lever = np.empty((4, 3))
    lever_rate = np.empty((4, 3))
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    forces = np.empty((4, 3))
    if uniform_level(ground):
        derivative_level_into(x, u_L, body, ground, x[I_ANCHOR:I_SLID], out, lever, lever_rate, pos, vel, forces,
                              np.empty(4))
    else:
        derivative_surface_into(x, u_L, body, ground, x[I_ANCHOR:I_SLID], out, lever, lever_rate, pos, vel, forces,
                            np.empty(4))
    for j in range(RIGID_STATE_SIZE, STATE_SIZE):
        out[j] = 0.0
