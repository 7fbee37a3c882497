"""Compiled (numba) kernels of the HROM: the fast path behind ``HROM(backend="fast")``.

Every kernel is ``@njit(cache=True)`` and takes plain float64 arrays and
floats, so other compiled code (the walking controller) can call it directly.
Parameters are packed once by :func:`pack_params`:

``body`` (:data:`BODY_SIZE` = 19,): ``[mass, I_x, I_y, I_z, hip_offsets row-major (12), F_ext (3)]``
[kg, kg m^2, m, N] (indices ``B_*``). ``F_ext`` is an external force on the CoM (world; a push), zero
when packed; the mass, inertia and ``F_ext`` may be changed between steps (:func:`set_external_force`,
:func:`set_body_mass`: disturbances and payloads act on the plant's truth only).

``ground`` (:data:`GROUND_SIZE` = 45,): ``[k_gz, k_dz, mu_s, mu_c, mu_v, v_s, v_eps, k_t, d_t, model,
sin(slope), cos(slope), n_patches, patches (MAX_FRICTION_PATCHES x [x_min, x_max, mu_s, mu_c])]``
(indices ``G_*``; ``model`` is :data:`MODEL_STICK_SLIP` or :data:`MODEL_REGULARISED`).

Level ground without patches (``sin(slope) = 0``, ``n_patches = 0``) takes its own branch in the contact
kernels, the arithmetic of the level-only plant (bit-identical to it); a slope or patches take the
surface-frame branch (:func:`_contact_surface`, ref. :mod:`plant.ground`).

The state ``x`` is :data:`plant.state.STATE_SIZE` long: the paper's 42 entries and the contact state
(anchors, odometers). Every step first updates the contact state for the state it starts from
(:func:`_update_contact`, ref. :func:`plant.ground.update_contact_state`), then integrates the
other 42 entries with RK4 while the anchors are held.

Each kernel mirrors a NumPy reference function (named in its docstring); the
tests hold them equal to 1e-12. Nothing here validates its input: the checks
live in :class:`plant.hrom.HROM` (``checked_rk4_step_into`` reports non-finite
input by a status code so the check costs no extra pass in Python).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .params import GRAVITY_MPS2, MAX_FRICTION_PATCHES, GroundParams, HuskyParams
from .state import (
    I_ANCHOR,
    I_GAMMA,
    I_LENGTH,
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

# indices into the packed arrays
B_MASS, B_INERTIA, B_HIPS, B_FORCE = 0, 1, 4, 16
BODY_SIZE = 19
G_K_GZ, G_K_DZ, G_MU_S, G_MU_C, G_MU_V, G_V_S, G_V_EPS, G_K_T, G_D_T, G_MODEL = range(10)
G_SIN, G_COS, G_N_PATCHES, G_PATCHES = 10, 11, 12, 13
PATCH_SIZE = 4
"""Entries per packed patch: ``[x_min, x_max, mu_s, mu_c]``."""
GROUND_SIZE = G_PATCHES + PATCH_SIZE * MAX_FRICTION_PATCHES
MODEL_REGULARISED, MODEL_STICK_SLIP = 0.0, 1.0
I_PHI_RATE, I_GAMMA_RATE, I_LENGTH_RATE = I_QD, I_QD + 4, I_QD + 8
WORK_ROWS = 5
"""Rows of the RK4 scratch ``work`` (WORK_ROWS, STATE_SIZE) that the step kernels take."""

_GRAVITY_Z = float(GRAVITY_MPS2[2])
if GRAVITY_MPS2[0] != 0.0 or GRAVITY_MPS2[1] != 0.0:  # pragma: no cover - the kernels assume g along z
    raise ImportError("plant.fast assumes gravity along world z")

STATUS_OK, STATUS_BAD_STATE, STATUS_BAD_INPUT = 0, 1, 2


def pack_params(husky: HuskyParams, ground: GroundParams) -> tuple[np.ndarray, np.ndarray]:
    """Pack the parameter dataclasses into the kernels' ``(body (BODY_SIZE,), ground (GROUND_SIZE,))`` arrays.

    ``F_ext`` is packed as zero. On level ground ``sin(slope)`` is exactly 0.0 and ``cos(slope)`` 1.0.
    """
    body = np.zeros(BODY_SIZE)
    body[B_MASS] = husky.mass
    body[B_INERTIA:B_INERTIA + 3] = husky.inertia
    body[B_HIPS:B_HIPS + 12] = np.asarray(husky.hip_offsets).ravel()
    model = MODEL_STICK_SLIP if ground.stick_slip else MODEL_REGULARISED
    gnd = np.zeros(GROUND_SIZE)
    gnd[:G_SIN] = [ground.k_gz, ground.k_dz, ground.mu_s, ground.mu_c, ground.mu_v, ground.v_s, ground.v_eps,
                   ground.k_t, ground.d_t, model]
    if ground.level:
        gnd[G_SIN], gnd[G_COS] = 0.0, 1.0
    else:
        gnd[G_SIN], gnd[G_COS] = math.sin(ground.slope_rad), math.cos(ground.slope_rad)
    gnd[G_N_PATCHES] = len(ground.patches)
    for k, patch in enumerate(ground.patches):
        gnd[G_PATCHES + PATCH_SIZE * k:G_PATCHES + PATCH_SIZE * (k + 1)] = [patch.x_min_m, patch.x_max_m, patch.mu_s,
                                                                            patch.mu_c]
    return body, gnd


def set_external_force(body: np.ndarray, force_N) -> None:
    """Set the external force on the CoM in a packed ``body`` (world, [N]); it acts until set again."""
    body[B_FORCE:B_FORCE + 3] = force_N


def set_body_mass(body: np.ndarray, husky: HuskyParams, mass_kg: float) -> None:
    """Set the body mass in a packed ``body`` to ``mass_kg`` with the inertia of ``husky`` scaled by
    ``mass_kg / husky.mass`` (:meth:`plant.params.HuskyParams.with_mass`; the hips and ``F_ext`` stay)."""
    scaled = husky.with_mass(mass_kg)
    body[B_MASS] = scaled.mass
    body[B_INERTIA:B_INERTIA + 3] = scaled.inertia


# --------------------------------------------------------------------------- one leg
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


# --------------------------------------------------------------------------- whole robot
@njit(cache=True)
def _feet_body(x: np.ndarray, body: np.ndarray, lever: np.ndarray, lever_rate: np.ndarray) -> None:
    # lever[i] = l_h + l_f (body frame), lever_rate[i] = dl_f/dt (body frame)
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
def _feet_world(x: np.ndarray, lever: np.ndarray, lever_rate: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> None:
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
def _normal(pos: np.ndarray, vel: np.ndarray, ground: np.ndarray, i: int) -> float:
    """``u_z = max(0, -k_gz z - k_dz zdot)`` of foot ``i`` in contact, level ground (ref. :func:`plant.ground.normal_force`)."""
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
def _friction_at(x_m: float, ground: np.ndarray) -> tuple[float, float]:
    """``(mu_s, mu_c)`` under a point at world ``x_m``: its patch's, else the ground's (ref.
    :func:`plant.ground.friction_coefficients`)."""
    for k in range(int(ground[G_N_PATCHES])):
        b = G_PATCHES + PATCH_SIZE * k
        if ground[b] <= x_m < ground[b + 1]:
            return ground[b + 2], ground[b + 3]
    return ground[G_MU_S], ground[G_MU_C]


@njit(cache=True)
def friction_at(x_m: float, ground: np.ndarray) -> tuple[float, float]:
    """``(mu_s, mu_c)`` under a point at world ``x_m`` (packed ``ground``; ref.
    :meth:`plant.params.GroundParams.friction_at`)."""
    return _friction_at(x_m, ground)


@njit(cache=True)
def patch_at(x_m: float, ground: np.ndarray) -> int:
    """Index (in ``GroundParams.patches``, sorted by ``x_min_m``) of the patch under world ``x_m``, -1 for none."""
    for k in range(int(ground[G_N_PATCHES])):
        b = G_PATCHES + PATCH_SIZE * k
        if ground[b] <= x_m < ground[b + 1]:
            return k
    return -1


@njit(cache=True)
def _uniform_level(ground: np.ndarray) -> bool:
    """True on level ground without patches: the kernels take the level-only branch."""
    return ground[G_SIN] == 0.0 and ground[G_N_PATCHES] == 0.0


@njit(cache=True)
def _contact(pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray, ground: np.ndarray, forces: np.ndarray,
             sliding: np.ndarray) -> None:
    """Ground force per foot (world) into ``forces`` (4, 3) and 1.0/0.0 per sliding foot into ``sliding`` (4,).

    ``anchors`` (8,): the stick-slip anchors, in-plane (x, y) per foot (ignored by the regularised law).
    Dispatches to :func:`_contact_level` (level ground without patches) or :func:`_contact_surface`.
    Ref. :func:`plant.ground.contact_forces_and_sliding`.
    """
    if _uniform_level(ground):
        _contact_level(pos, vel, anchors, ground, forces, sliding)
    else:
        _contact_surface(pos, vel, anchors, ground, forces, sliding)


@njit(cache=True)
def _contact_level(pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray, ground: np.ndarray, forces: np.ndarray,
                   sliding: np.ndarray) -> None:
    """:func:`_contact` on level ground without patches (the arithmetic of the level-only plant)."""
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
def _contact_surface(pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray, ground: np.ndarray,
                     forces: np.ndarray, sliding: np.ndarray) -> None:
    """:func:`_contact` on a slope and/or with friction patches: the law in the surface frame.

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
        mu_s, mu_c = _friction_at(pos[i, 0], ground)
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
def _update_contact(x: np.ndarray, pos: np.ndarray, vel: np.ndarray, ground: np.ndarray, dt: float,
                    out: np.ndarray) -> None:
    """The once-per-step contact update of the state ``x`` (feet at ``pos``, ``vel``) into ``out`` (12,).

    ``out[0:8]``: the new anchors, ``out[8:12]``: the new odometers (ref.
    :func:`plant.ground.update_contact_state`). Dispatches to :func:`_update_contact_level` (level
    ground without patches) or :func:`_update_contact_surface`.
    """
    if _uniform_level(ground):
        _update_contact_level(x, pos, vel, ground, dt, out)
    else:
        _update_contact_surface(x, pos, vel, ground, dt, out)


@njit(cache=True)
def _update_contact_level(x: np.ndarray, pos: np.ndarray, vel: np.ndarray, ground: np.ndarray, dt: float,
                          out: np.ndarray) -> None:
    """:func:`_update_contact` on level ground without patches (the level-only plant's update)."""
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
        out[8 + i] = slid


@njit(cache=True)
def _drag(px: float, py: float, ax: float, ay: float, limit: float) -> tuple[float, float]:
    """The anchor ``(ax, ay)`` dragged to within ``limit`` of ``(px, py)`` per axis (ref. ``effective_anchors``)."""
    dx = px - ax
    dy = py - ay
    nx = ax if abs(dx) <= limit else (px - limit if dx > 0.0 else px + limit)
    ny = ay if abs(dy) <= limit else (py - limit if dy > 0.0 else py + limit)
    return nx, ny


@njit(cache=True)
def _update_contact_surface(x: np.ndarray, pos: np.ndarray, vel: np.ndarray, ground: np.ndarray, dt: float,
                            out: np.ndarray) -> None:
    """:func:`_update_contact` in the surface frame (a slope and/or patches; ref. ``update_contact_state``)."""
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
            mu_s, _ = _friction_at(pos[i, 0], ground)
            nx, ny = _drag(p1, p2, ax, ay, mu_s * u_n / k_t)
            slid += math.sqrt((nx - ax) ** 2 + (ny - ay) ** 2)
        else:
            nx, ny = p1, p2
            slid += math.sqrt((nx - ax) ** 2 + (ny - ay) ** 2)
        out[2 * i] = nx
        out[2 * i + 1] = ny
        out[8 + i] = slid


@njit(cache=True)
def foot_kinematics(x: np.ndarray, body: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> None:
    """Foot positions and velocities, world frame, into ``pos`` and ``vel`` (4, 3), in one pass."""
    lever = np.empty((4, 3))
    lever_rate = np.empty((4, 3))
    _feet_body(x, body, lever, lever_rate)
    _feet_world(x, lever, lever_rate, pos, vel)


@njit(cache=True)
def foot_positions(x: np.ndarray, body: np.ndarray, out: np.ndarray) -> None:
    """Foot positions, world frame, into ``out`` (4, 3) (ref. :func:`plant.kinematics.foot_positions`)."""
    foot_kinematics(x, body, out, np.empty((4, 3)))


@njit(cache=True)
def foot_velocities(x: np.ndarray, body: np.ndarray, out: np.ndarray) -> None:
    """Foot velocities, world frame, into ``out`` (4, 3) (ref. :func:`plant.kinematics.foot_velocities`)."""
    foot_kinematics(x, body, np.empty((4, 3)), out)


@njit(cache=True)
def foot_states(x: np.ndarray, body: np.ndarray, ground: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                forces: np.ndarray, sliding: np.ndarray) -> None:
    """:func:`foot_positions`, :func:`foot_velocities`, :func:`ground_forces` and the sliding flags at
    once, into ``pos``, ``vel``, ``forces`` (4, 3) and ``sliding`` (4,) (1.0 where the foot slides):
    the leg kinematics are evaluated once instead of three times."""
    foot_kinematics(x, body, pos, vel)
    _contact(pos, vel, x[I_ANCHOR:I_SLID], ground, forces, sliding)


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
    contact = np.empty(12)
    _update_contact(x, pos, vel, ground, dt, contact)
    for j in range(RIGID_STATE_SIZE):
        out[j] = x[j]
    for j in range(12):
        out[I_ANCHOR + j] = contact[j]


@njit(cache=True)
def _derivative(x: np.ndarray, u: np.ndarray, body: np.ndarray, ground: np.ndarray, anchors: np.ndarray,
                out: np.ndarray, lever: np.ndarray, lever_rate: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                forces: np.ndarray, sliding: np.ndarray) -> None:
    """``out[0:42]`` = the rigid-body and leg rates at ``x`` with the contact ``anchors`` (8,), level ground
    without patches (:func:`_derivative_surface` otherwise)."""
    _feet_body(x, body, lever, lever_rate)
    _feet_world(x, lever, lever_rate, pos, vel)
    _rates(x, u, body, ground, anchors, out, lever, pos, vel, forces, sliding)


@njit(cache=True)
def _rates(x: np.ndarray, u: np.ndarray, body: np.ndarray, ground: np.ndarray, anchors: np.ndarray,
           out: np.ndarray, lever: np.ndarray, pos: np.ndarray, vel: np.ndarray, forces: np.ndarray,
           sliding: np.ndarray) -> None:
    """:func:`_derivative` after the foot kinematics (``lever``, ``pos``, ``vel``) are known."""
    _contact_level(pos, vel, anchors, ground, forces, sliding)
    _body_rates(x, u, body, forces, lever, out)


@njit(cache=True)
def _derivative_surface(x: np.ndarray, u: np.ndarray, body: np.ndarray, ground: np.ndarray, anchors: np.ndarray,
                        out: np.ndarray, lever: np.ndarray, lever_rate: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                        forces: np.ndarray, sliding: np.ndarray) -> None:
    """:func:`_derivative` on a slope and/or with friction patches (:func:`_contact_surface`)."""
    _feet_body(x, body, lever, lever_rate)
    _feet_world(x, lever, lever_rate, pos, vel)
    _rates_surface(x, u, body, ground, anchors, out, lever, pos, vel, forces, sliding)


@njit(cache=True)
def _rates_surface(x: np.ndarray, u: np.ndarray, body: np.ndarray, ground: np.ndarray, anchors: np.ndarray,
                   out: np.ndarray, lever: np.ndarray, pos: np.ndarray, vel: np.ndarray, forces: np.ndarray,
                   sliding: np.ndarray) -> None:
    """:func:`_rates` on a slope and/or with friction patches."""
    _contact_surface(pos, vel, anchors, ground, forces, sliding)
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
    if _uniform_level(ground):
        _derivative(x, u_L, body, ground, x[I_ANCHOR:I_SLID], out, lever, lever_rate, pos, vel, forces, np.empty(4))
    else:
        _derivative_surface(x, u_L, body, ground, x[I_ANCHOR:I_SLID], out, lever, lever_rate, pos, vel, forces,
                            np.empty(4))
    for j in range(RIGID_STATE_SIZE, STATE_SIZE):
        out[j] = 0.0


@njit(cache=True)
def orthonormalise_rows(out: np.ndarray) -> None:
    """In place on ``out[I_ROT:I_ROT + 9]`` (R_B row-major): ``R <- R (3 I - R^T R) / 2`` (ref. ``integrate.orthonormalise``)."""
    R = np.empty((3, 3))
    for k in range(3):
        for j in range(3):
            R[k, j] = out[I_ROT + 3 * k + j]
    C = np.empty((3, 3))
    for j in range(3):
        for m in range(3):
            s = 0.0
            for k in range(3):
                s += R[k, j] * R[k, m]
            C[j, m] = (1.5 if j == m else 0.0) - 0.5 * s
    for k in range(3):
        for m in range(3):
            out[I_ROT + 3 * k + m] = R[k, 0] * C[0, m] + R[k, 1] * C[1, m] + R[k, 2] * C[2, m]


@njit(cache=True)
def rk4_step_into(x: np.ndarray, u_L: np.ndarray, dt: float, body: np.ndarray, ground: np.ndarray,
                  work: np.ndarray, out: np.ndarray) -> None:
    """Contact update, one RK4 step and re-orthonormalisation into ``out`` (STATE_SIZE,), which may be ``x``.

    The contact state is updated once for ``x`` (:func:`_update_contact`, sharing the first stage's
    foot kinematics) and held over the step. ``work`` is caller-provided scratch of shape
    (WORK_ROWS, STATE_SIZE) (ref. :func:`plant.integrate.rk4_step`).

    Dispatches on the ground's kind: level ground without patches (:func:`uniform_level`) runs
    :func:`rk4_step_level_into`, whose kernels are the level-only plant's, else
    :func:`rk4_step_surface_into`. Hot loops pick the kernel once and call it directly
    (:class:`plant.hrom.HROM`, :func:`plant.gait_fast.advance`): the two are the same RK4 with different
    contact kernels, written out twice, because a branch inside the stages' contact kernel made the level
    step 2-5 % slower and the extra call level of this dispatcher 1.5-3 % (measured, interleaved).
    """
    if _uniform_level(ground):
        rk4_step_level_into(x, u_L, dt, body, ground, work, out)
    else:
        rk4_step_surface_into(x, u_L, dt, body, ground, work, out)


@njit(cache=True)
def uniform_level(ground: np.ndarray) -> bool:
    """True when ``ground`` (packed) is level without patches: :func:`rk4_step_level_into` applies."""
    return _uniform_level(ground)


@njit(cache=True)
def rk4_step_level_into(x: np.ndarray, u_L: np.ndarray, dt: float, body: np.ndarray, ground: np.ndarray,
                        work: np.ndarray, out: np.ndarray) -> None:
    """:func:`rk4_step_into` on level ground without patches (the level-only plant's arithmetic)."""
    lever = np.empty((4, 3))
    lever_rate = np.empty((4, 3))
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    forces = np.empty((4, 3))
    sliding = np.empty(4)
    contact = np.empty(12)
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    n = RIGID_STATE_SIZE
    half = 0.5 * dt
    _feet_body(x, body, lever, lever_rate)
    _feet_world(x, lever, lever_rate, pos, vel)
    _update_contact_level(x, pos, vel, ground, dt, contact)
    anchors = contact[0:8]
    _rates(x, u_L, body, ground, anchors, k1, lever, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + half * k1[j]
    _derivative(xt, u_L, body, ground, anchors, k2, lever, lever_rate, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + half * k2[j]
    _derivative(xt, u_L, body, ground, anchors, k3, lever, lever_rate, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + dt * k3[j]
    _derivative(xt, u_L, body, ground, anchors, k4, lever, lever_rate, pos, vel, forces, sliding)
    _rk4_combine(x, dt, k1, k2, k3, k4, contact, out)


@njit(cache=True)
def rk4_step_surface_into(x: np.ndarray, u_L: np.ndarray, dt: float, body: np.ndarray, ground: np.ndarray,
                          work: np.ndarray, out: np.ndarray) -> None:
    """:func:`rk4_step_into` on a slope and/or with friction patches (the surface-frame kernels; correct on
    any ground, level included, to rounding)."""
    lever = np.empty((4, 3))
    lever_rate = np.empty((4, 3))
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    forces = np.empty((4, 3))
    sliding = np.empty(4)
    contact = np.empty(12)
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    n = RIGID_STATE_SIZE
    half = 0.5 * dt
    _feet_body(x, body, lever, lever_rate)
    _feet_world(x, lever, lever_rate, pos, vel)
    _update_contact_surface(x, pos, vel, ground, dt, contact)
    anchors = contact[0:8]
    _rates_surface(x, u_L, body, ground, anchors, k1, lever, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + half * k1[j]
    _derivative_surface(xt, u_L, body, ground, anchors, k2, lever, lever_rate, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + half * k2[j]
    _derivative_surface(xt, u_L, body, ground, anchors, k3, lever, lever_rate, pos, vel, forces, sliding)
    for j in range(n):
        xt[j] = x[j] + dt * k3[j]
    _derivative_surface(xt, u_L, body, ground, anchors, k4, lever, lever_rate, pos, vel, forces, sliding)
    _rk4_combine(x, dt, k1, k2, k3, k4, contact, out)


@njit(cache=True)
def _rk4_combine(x: np.ndarray, dt: float, k1: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray,
                 contact: np.ndarray, out: np.ndarray) -> None:
    """The RK4 update of the rigid state from the stages, the held contact state and the re-orthonormalisation."""
    sixth = dt / 6.0
    for j in range(RIGID_STATE_SIZE):
        out[j] = x[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    for j in range(12):
        out[I_ANCHOR + j] = contact[j]
    orthonormalise_rows(out)


@njit(cache=True)
def checked_rk4_step_into(x: np.ndarray, u_L: np.ndarray, dt: float, body: np.ndarray, ground: np.ndarray,
                          work: np.ndarray, out: np.ndarray) -> int:
    """:func:`rk4_step_into` after a finiteness check; returns :data:`STATUS_OK`, ``_BAD_STATE`` or ``_BAD_INPUT``."""
    for j in range(x.shape[0]):
        if not math.isfinite(x[j]):
            return STATUS_BAD_STATE
    for j in range(u_L.shape[0]):
        if not math.isfinite(u_L[j]):
            return STATUS_BAD_INPUT
    if _uniform_level(ground):
        rk4_step_level_into(x, u_L, dt, body, ground, work, out)
    else:
        rk4_step_surface_into(x, u_L, dt, body, ground, work, out)
    return STATUS_OK
