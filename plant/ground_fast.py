"""Compiled (numba) twin of :mod:`plant.ground`: the contact forces and the once-per-step contact update.

The kernels take the feet's world positions and velocities ``pos``, ``vel`` (4, 3) (from
:func:`plant.kinematics_fast.foot_kinematics`) and the packed ``ground`` (:func:`plant.params_fast.pack_params`).
Level ground without patches (:func:`plant.params_fast.uniform_level`) takes its own branch, the arithmetic of
the level-only plant (bit-identical to it); a slope or patches take the surface-frame branch. Each kernel
mirrors the NumPy reference named in its docstring; nothing here validates its input.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant.params_fast import (
    G_COS,
    G_D_T,
    G_K_DZ,
    G_K_GZ,
    G_K_T,
    G_MODEL,
    G_MU_C,
    G_MU_S,
    G_MU_V,
    G_SIN,
    G_V_EPS,
    G_V_S,
    MODEL_STICK_SLIP,
    friction_at,
    uniform_level,
)
from plant.state import I_ANCHOR, I_SLID

CONTACT_SLID = I_SLID - I_ANCHOR
"""Offset of the sliding odometers in the contact update's output (12,), which is laid out as the state's
contact part (:data:`plant.state.CONTACT`): the anchors, then the odometers."""


@njit(cache=True)
def _normal(pos: np.ndarray, vel: np.ndarray, ground: np.ndarray, i: int) -> float:
    """``u_z = max(0, -k_gz z - k_dz zdot)`` of foot ``i`` in contact, level ground (ref.
    :func:`plant.ground.normal_force`)."""
    u_z = -ground[G_K_GZ] * pos[i, 2] - ground[G_K_DZ] * vel[i, 2]
    return u_z if u_z > 0.0 else 0.0


@njit(cache=True)
def _axis_friction(d: float, v: float, u_z: float, mu_s: float, mu_c: float, ground: np.ndarray,
                   stick_slip: bool) -> tuple[float, bool]:
    """Friction along one in-plane axis of a foot in contact, and whether it slides on it.

    ``d``: position minus anchor along the axis (stick-slip; ignored by the regularised law), ``v``
    the foot's speed along it, ``u_z`` the normal force, ``mu_s``/``mu_c`` the coefficients under the
    foot (ref. :func:`plant.ground.stick_slip_friction`, :func:`plant.ground.friction_force`).
    """
    mu_v, v_s = ground[G_MU_V], ground[G_V_S]
    cap = mu_s * u_z
    if stick_slip:
        # deflection held within the elastic limit cap / k_t (effective anchor), then the stick force
        k_t = ground[G_K_T]
        limit = cap / k_t
        at_limit = abs(d) >= limit
        if d > limit:
            d = limit
        elif d < -limit:
            d = -limit
        f = -k_t * d - ground[G_D_T] * v
        if abs(f) <= cap:
            return f, False
        q = v / v_s
        s = mu_c - (mu_c - mu_s) * math.exp(-(q * q))
        # on the kinetic branch, sliding when the anchor is being dragged (the contact point moves)
        return (s * u_z if f > 0.0 else -s * u_z) - mu_v * v, at_limit
    q = v / v_s
    s = mu_c - (mu_c - mu_s) * math.exp(-(q * q))
    return -s * u_z * math.tanh(v / ground[G_V_EPS]) - mu_v * v, abs(v) > ground[G_V_EPS]


@njit(cache=True)
def contact_forces_into(pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray, ground: np.ndarray, forces: np.ndarray,
                        sliding: np.ndarray) -> None:
    """Ground force per foot (world) into ``forces`` (4, 3) and 1.0/0.0 per sliding foot into ``sliding`` (4,).

    ``anchors`` (8,): the stick-slip anchors, in-plane (x, y) per foot (ignored by the regularised law).
    Dispatches to :func:`contact_forces_level_into` (level ground without patches) or
    :func:`contact_forces_surface_into`.
    Ref. :func:`plant.ground.contact_forces_and_sliding`.
    """
    if uniform_level(ground):
        contact_forces_level_into(pos, vel, anchors, ground, forces, sliding)
    else:
        contact_forces_surface_into(pos, vel, anchors, ground, forces, sliding)


@njit(cache=True)
def contact_forces_level_into(pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray, ground: np.ndarray,
                              forces: np.ndarray, sliding: np.ndarray) -> None:
    """:func:`contact_forces_into` on level ground without patches (the arithmetic of the level-only plant)."""
    # the level-only law written out (the arithmetic of _axis_friction, inlined by hand: a call per axis
    # costs ~3 % of a step here)
    mu_s, mu_c = ground[G_MU_S], ground[G_MU_C]
    mu_v, v_s, v_eps = ground[G_MU_V], ground[G_V_S], ground[G_V_EPS]
    k_t, d_t = ground[G_K_T], ground[G_D_T]
    stick_slip = ground[G_MODEL] == MODEL_STICK_SLIP
    for i in range(4):
        sliding[i] = 0.0
        if pos[i, 2] > 0.0:
            forces[i, 0] = 0.0
            forces[i, 1] = 0.0
            forces[i, 2] = 0.0
            continue
        u_z = _normal(pos, vel, ground, i)
        forces[i, 2] = u_z
        cap = mu_s * u_z
        for k in range(2):
            v = vel[i, k]
            if stick_slip:
                d = pos[i, k] - anchors[2 * i + k]
                limit = cap / k_t
                at_limit = abs(d) >= limit
                if d > limit:
                    d = limit
                elif d < -limit:
                    d = -limit
                f = -k_t * d - d_t * v
                if abs(f) <= cap:
                    forces[i, k] = f
                    continue
                q = v / v_s
                s = mu_c - (mu_c - mu_s) * math.exp(-(q * q))
                forces[i, k] = (s * u_z if f > 0.0 else -s * u_z) - mu_v * v
                if at_limit:
                    sliding[i] = 1.0
            else:
                q = v / v_s
                s = mu_c - (mu_c - mu_s) * math.exp(-(q * q))
                forces[i, k] = -s * u_z * math.tanh(v / v_eps) - mu_v * v
                if abs(v) > v_eps:
                    sliding[i] = 1.0


@njit(cache=True)
def contact_forces_surface_into(pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray, ground: np.ndarray,
                                forces: np.ndarray, sliding: np.ndarray) -> None:
    """:func:`contact_forces_into` on a slope and/or with friction patches: the law in the surface frame.

    Height ``h = n . p``, in-plane coordinates ``(t_1 . p, y)``, the coefficients under the foot's world
    x; the force goes back to the world as ``u_1 t_1 + u_2 t_2 + u_n n`` (ref.
    :func:`plant.ground.contact_forces_and_sliding`).
    """
    sn, cn = ground[G_SIN], ground[G_COS]
    k_gz, k_dz = ground[G_K_GZ], ground[G_K_DZ]
    stick_slip = ground[G_MODEL] == MODEL_STICK_SLIP
    for i in range(4):
        sliding[i] = 0.0
        h = -sn * pos[i, 0] + cn * pos[i, 2]
        if h > 0.0:
            forces[i, 0] = 0.0
            forces[i, 1] = 0.0
            forces[i, 2] = 0.0
            continue
        h_rate = -sn * vel[i, 0] + cn * vel[i, 2]
        u_n = -k_gz * h - k_dz * h_rate
        if u_n < 0.0:
            u_n = 0.0
        mu_s, mu_c = friction_at(pos[i, 0], ground)
        a1 = cn * pos[i, 0] + sn * pos[i, 2]
        v1 = cn * vel[i, 0] + sn * vel[i, 2]
        f1, slides1 = _axis_friction(a1 - anchors[2 * i], v1, u_n, mu_s, mu_c, ground, stick_slip)
        f2, slides2 = _axis_friction(pos[i, 1] - anchors[2 * i + 1], vel[i, 1], u_n, mu_s, mu_c, ground, stick_slip)
        forces[i, 0] = cn * f1 - sn * u_n
        forces[i, 1] = f2
        forces[i, 2] = sn * f1 + cn * u_n
        if slides1 or slides2:
            sliding[i] = 1.0


@njit(cache=True)
def update_contact_into(x: np.ndarray, pos: np.ndarray, vel: np.ndarray, ground: np.ndarray, dt: float,
                        out: np.ndarray) -> None:
    """The once-per-step contact update of the state ``x`` (feet at ``pos``, ``vel``) into ``out`` (12,).

    ``out[0:8]``: the new anchors, ``out[8:12]``: the new odometers (ref.
    :func:`plant.ground.update_contact_state`). Dispatches to :func:`update_contact_level_into` (level
    ground without patches) or :func:`update_contact_surface_into`.
    """
    if uniform_level(ground):
        update_contact_level_into(x, pos, vel, ground, dt, out)
    else:
        update_contact_surface_into(x, pos, vel, ground, dt, out)


@njit(cache=True)
def update_contact_level_into(x: np.ndarray, pos: np.ndarray, vel: np.ndarray, ground: np.ndarray, dt: float,
                              out: np.ndarray) -> None:
    """:func:`update_contact_into` on level ground without patches (the level-only plant's update)."""
    stick_slip = ground[G_MODEL] == MODEL_STICK_SLIP
    mu_s, k_t = ground[G_MU_S], ground[G_K_T]
    for i in range(4):
        ax, ay = x[I_ANCHOR + 2 * i], x[I_ANCHOR + 2 * i + 1]
        slid = x[I_SLID + i]
        px, py = pos[i, 0], pos[i, 1]
        if pos[i, 2] > 0.0:
            zdot = vel[i, 2]
            tau = 0.0
            if zdot < 0.0:
                tau = pos[i, 2] / -zdot
                if tau > dt:
                    tau = dt
            nx = px + vel[i, 0] * tau
            ny = py + vel[i, 1] * tau
        elif stick_slip:
            limit = mu_s * _normal(pos, vel, ground, i) / k_t
            nx, ny = _drag(px, py, ax, ay, limit)
            slid += math.sqrt((nx - ax) ** 2 + (ny - ay) ** 2)
        else:
            nx, ny = px, py
            slid += math.sqrt((nx - ax) ** 2 + (ny - ay) ** 2)
        out[2 * i] = nx
        out[2 * i + 1] = ny
        out[CONTACT_SLID + i] = slid


@njit(cache=True)
def _drag(px: float, py: float, ax: float, ay: float, limit: float) -> tuple[float, float]:
    """The anchor ``(ax, ay)`` dragged to within ``limit`` of ``(px, py)`` per axis (ref. ``effective_anchors``)."""
    dx = px - ax
    dy = py - ay
    nx = ax if abs(dx) <= limit else (px - limit if dx > 0.0 else px + limit)
    ny = ay if abs(dy) <= limit else (py - limit if dy > 0.0 else py + limit)
    return nx, ny


@njit(cache=True)
def update_contact_surface_into(x: np.ndarray, pos: np.ndarray, vel: np.ndarray, ground: np.ndarray, dt: float,
                                out: np.ndarray) -> None:
    """:func:`update_contact_into` in the surface frame (a slope and/or patches; ref. ``update_contact_state``)."""
    stick_slip = ground[G_MODEL] == MODEL_STICK_SLIP
    sn, cn = ground[G_SIN], ground[G_COS]
    k_gz, k_dz, k_t = ground[G_K_GZ], ground[G_K_DZ], ground[G_K_T]
    for i in range(4):
        ax, ay = x[I_ANCHOR + 2 * i], x[I_ANCHOR + 2 * i + 1]
        slid = x[I_SLID + i]
        p1 = cn * pos[i, 0] + sn * pos[i, 2]
        p2 = pos[i, 1]
        h = -sn * pos[i, 0] + cn * pos[i, 2]
        h_rate = -sn * vel[i, 0] + cn * vel[i, 2]
        if h > 0.0:
            tau = 0.0
            if h_rate < 0.0:
                tau = h / -h_rate
                if tau > dt:
                    tau = dt
            nx = p1 + (cn * vel[i, 0] + sn * vel[i, 2]) * tau
            ny = p2 + vel[i, 1] * tau
        elif stick_slip:
            u_n = -k_gz * h - k_dz * h_rate
            if u_n < 0.0:
                u_n = 0.0
            mu_s, _ = friction_at(pos[i, 0], ground)
            nx, ny = _drag(p1, p2, ax, ay, mu_s * u_n / k_t)
            slid += math.sqrt((nx - ax) ** 2 + (ny - ay) ** 2)
        else:
            nx, ny = p1, p2
            slid += math.sqrt((nx - ax) ** 2 + (ny - ay) ** 2)
        out[2 * i] = nx
        out[2 * i + 1] = ny
        out[CONTACT_SLID + i] = slid
