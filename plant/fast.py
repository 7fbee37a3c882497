"""Compiled (numba) kernels of the HROM: the fast path behind ``HROM(backend="fast")``.

Every kernel is ``@njit(cache=True)`` and takes plain float64 arrays and
floats, so other compiled code (the walking controller) can call it directly.
Parameters are packed once by :func:`pack_params`:

``body`` (16,): ``[mass, I_x, I_y, I_z, hip_offsets row-major (12)]`` [kg, kg m^2, m]

``ground`` (10,): ``[k_gz, k_dz, mu_s, mu_c, mu_v, v_s, v_eps, k_t, d_t, model]`` (indices ``G_*``;
``model`` is :data:`MODEL_STICK_SLIP` or :data:`MODEL_REGULARISED`)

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

from .params import GRAVITY_MPS2, GroundParams, HuskyParams
from .state import I_ANCHOR, I_SLID, RIGID_STATE_SIZE, STATE_SIZE

# indices into the packed arrays
B_MASS, B_INERTIA, B_HIPS = 0, 1, 4
BODY_SIZE = 16
G_K_GZ, G_K_DZ, G_MU_S, G_MU_C, G_MU_V, G_V_S, G_V_EPS, G_K_T, G_D_T, G_MODEL = range(10)
GROUND_SIZE = 10
MODEL_REGULARISED, MODEL_STICK_SLIP = 0.0, 1.0
WORK_ROWS = 5
"""Rows of the RK4 scratch ``work`` (WORK_ROWS, STATE_SIZE) that the step kernels take."""

_GRAVITY_Z = float(GRAVITY_MPS2[2])
if GRAVITY_MPS2[0] != 0.0 or GRAVITY_MPS2[1] != 0.0:  # pragma: no cover - the kernels assume g along z
    raise ImportError("plant.fast assumes gravity along world z")

STATUS_OK, STATUS_BAD_STATE, STATUS_BAD_INPUT = 0, 1, 2


def pack_params(husky: HuskyParams, ground: GroundParams) -> tuple[np.ndarray, np.ndarray]:
    """Pack the parameter dataclasses into the kernels' ``(body (16,), ground (10,))`` arrays."""
    body = np.empty(BODY_SIZE)
    body[B_MASS] = husky.mass
    body[B_INERTIA:B_INERTIA + 3] = husky.inertia
    body[B_HIPS:] = np.asarray(husky.hip_offsets).ravel()
    model = MODEL_STICK_SLIP if ground.stick_slip else MODEL_REGULARISED
    gnd = np.array([ground.k_gz, ground.k_dz, ground.mu_s, ground.mu_c, ground.mu_v, ground.v_s, ground.v_eps,
                    ground.k_t, ground.d_t, model])
    return body, gnd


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
        phi, gamma, r = x[i], x[4 + i], x[8 + i]
        pd, gd, rd = x[12 + i], x[16 + i], x[20 + i]
        sp, cp, sg, cg = math.sin(phi), math.cos(phi), math.sin(gamma), math.cos(gamma)
        lever[i, 0] = body[B_HIPS + 3 * i] - r * sg
        lever[i, 1] = body[B_HIPS + 3 * i + 1] + r * sp * cg
        lever[i, 2] = body[B_HIPS + 3 * i + 2] - r * cp * cg
        lever_rate[i, 0] = -r * cg * gd - sg * rd
        lever_rate[i, 1] = r * cp * cg * pd - r * sp * sg * gd + sp * cg * rd
        lever_rate[i, 2] = r * sp * cg * pd + r * cp * sg * gd - cp * cg * rd


@njit(cache=True)
def _feet_world(x: np.ndarray, lever: np.ndarray, lever_rate: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> None:
    wx, wy, wz = x[39], x[40], x[41]
    for i in range(4):
        a0, a1, a2 = lever[i, 0], lever[i, 1], lever[i, 2]
        b0 = wy * a2 - wz * a1 + lever_rate[i, 0]
        b1 = wz * a0 - wx * a2 + lever_rate[i, 1]
        b2 = wx * a1 - wy * a0 + lever_rate[i, 2]
        for k in range(3):
            r0, r1, r2 = x[24 + 3 * k], x[25 + 3 * k], x[26 + 3 * k]
            pos[i, k] = x[33 + k] + r0 * a0 + r1 * a1 + r2 * a2
            vel[i, k] = x[36 + k] + r0 * b0 + r1 * b1 + r2 * b2


@njit(cache=True)
def _normal(pos: np.ndarray, vel: np.ndarray, ground: np.ndarray, i: int) -> float:
    """``u_z = max(0, -k_gz z - k_dz zdot)`` of foot ``i`` in contact (ref. :func:`plant.ground.normal_force`)."""
    u_z = -ground[G_K_GZ] * pos[i, 2] - ground[G_K_DZ] * vel[i, 2]
    return u_z if u_z > 0.0 else 0.0


@njit(cache=True)
def _contact(pos: np.ndarray, vel: np.ndarray, anchors: np.ndarray, ground: np.ndarray, forces: np.ndarray,
             sliding: np.ndarray) -> None:
    """Ground force per foot into ``forces`` (4, 3) and 1.0/0.0 per sliding foot into ``sliding`` (4,).

    ``anchors`` (8,): the stick-slip anchors, (x, y) per foot (ignored by the regularised law).
    Ref. :func:`plant.ground.contact_forces_and_sliding`.
    """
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
                # deflection held within the elastic limit cap / k_t (effective anchor), then the stick force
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
                if at_limit:  # the anchor is being dragged: the contact point slides over the ground
                    sliding[i] = 1.0
            else:
                q = v / v_s
                s = mu_c - (mu_c - mu_s) * math.exp(-(q * q))
                forces[i, k] = -s * u_z * math.tanh(v / v_eps) - mu_v * v
                if abs(v) > v_eps:
                    sliding[i] = 1.0


@njit(cache=True)
def _update_contact(x: np.ndarray, pos: np.ndarray, vel: np.ndarray, ground: np.ndarray, dt: float,
                    out: np.ndarray) -> None:
    """The once-per-step contact update of the state ``x`` (feet at ``pos``, ``vel``) into ``out`` (12,).

    ``out[0:8]``: the new anchors, ``out[8:12]``: the new odometers (ref.
    :func:`plant.ground.update_contact_state`).
    """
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
            dx = px - ax
            dy = py - ay
            nx = ax if abs(dx) <= limit else (px - limit if dx > 0.0 else px + limit)
            ny = ay if abs(dy) <= limit else (py - limit if dy > 0.0 else py + limit)
            slid += math.sqrt((nx - ax) ** 2 + (ny - ay) ** 2)
        else:
            nx, ny = px, py
            slid += math.sqrt((nx - ax) ** 2 + (ny - ay) ** 2)
        out[2 * i] = nx
        out[2 * i + 1] = ny
        out[8 + i] = slid


@njit(cache=True)
def _foot_kinematics(x: np.ndarray, body: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> None:
    """Foot positions and velocities, world frame, into ``pos`` and ``vel`` (4, 3), in one pass."""
    lever = np.empty((4, 3))
    lever_rate = np.empty((4, 3))
    _feet_body(x, body, lever, lever_rate)
    _feet_world(x, lever, lever_rate, pos, vel)


@njit(cache=True)
def foot_positions(x: np.ndarray, body: np.ndarray, out: np.ndarray) -> None:
    """Foot positions, world frame, into ``out`` (4, 3) (ref. :func:`plant.kinematics.foot_positions`)."""
    _foot_kinematics(x, body, out, np.empty((4, 3)))


@njit(cache=True)
def foot_velocities(x: np.ndarray, body: np.ndarray, out: np.ndarray) -> None:
    """Foot velocities, world frame, into ``out`` (4, 3) (ref. :func:`plant.kinematics.foot_velocities`)."""
    _foot_kinematics(x, body, np.empty((4, 3)), out)


@njit(cache=True)
def foot_states(x: np.ndarray, body: np.ndarray, ground: np.ndarray, pos: np.ndarray, vel: np.ndarray,
                forces: np.ndarray, sliding: np.ndarray) -> None:
    """:func:`foot_positions`, :func:`foot_velocities`, :func:`ground_forces` and the sliding flags at
    once, into ``pos``, ``vel``, ``forces`` (4, 3) and ``sliding`` (4,) (1.0 where the foot slides):
    the leg kinematics are evaluated once instead of three times."""
    _foot_kinematics(x, body, pos, vel)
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
    _foot_kinematics(x, body, pos, vel)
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
    """``out[0:42]`` = the rigid-body and leg rates at ``x`` with the contact ``anchors`` (8,)."""
    _feet_body(x, body, lever, lever_rate)
    _feet_world(x, lever, lever_rate, pos, vel)
    _rates(x, u, body, ground, anchors, out, lever, pos, vel, forces, sliding)


@njit(cache=True)
def _rates(x: np.ndarray, u: np.ndarray, body: np.ndarray, ground: np.ndarray, anchors: np.ndarray,
           out: np.ndarray, lever: np.ndarray, pos: np.ndarray, vel: np.ndarray, forces: np.ndarray,
           sliding: np.ndarray) -> None:
    """:func:`_derivative` after the foot kinematics (``lever``, ``pos``, ``vel``) are known."""
    _contact(pos, vel, anchors, ground, forces, sliding)
    mass = body[B_MASS]
    ix, iy, iz = body[B_INERTIA], body[B_INERTIA + 1], body[B_INERTIA + 2]
    wx, wy, wz = x[39], x[40], x[41]
    fx = fy = fz = 0.0
    tx = ty = tz = 0.0
    for i in range(4):
        ux, uy, uz = forces[i, 0], forces[i, 1], forces[i, 2]
        fx += ux
        fy += uy
        fz += uz
        # R^T u (R row-major: R[k, j] = x[24 + 3k + j])
        b0 = x[24] * ux + x[27] * uy + x[30] * uz
        b1 = x[25] * ux + x[28] * uy + x[31] * uz
        b2 = x[26] * ux + x[29] * uy + x[32] * uz
        a0, a1, a2 = lever[i, 0], lever[i, 1], lever[i, 2]
        tx += a1 * b2 - a2 * b1
        ty += a2 * b0 - a0 * b2
        tz += a0 * b1 - a1 * b0
    for j in range(12):
        out[j] = x[12 + j]
        out[12 + j] = u[j]
    # dR/dt = R [w]x: row k of R times [w]x
    for k in range(3):
        r0, r1, r2 = x[24 + 3 * k], x[25 + 3 * k], x[26 + 3 * k]
        out[24 + 3 * k] = r1 * wz - r2 * wy
        out[25 + 3 * k] = r2 * wx - r0 * wz
        out[26 + 3 * k] = r0 * wy - r1 * wx
    out[33] = x[36]
    out[34] = x[37]
    out[35] = x[38]
    out[36] = fx / mass
    out[37] = fy / mass
    out[38] = _GRAVITY_Z + fz / mass
    # I dw/dt = tau - w x (I w)
    hx, hy, hz = ix * wx, iy * wy, iz * wz
    out[39] = (tx - (wy * hz - wz * hy)) / ix
    out[40] = (ty - (wz * hx - wx * hz)) / iy
    out[41] = (tz - (wx * hy - wy * hx)) / iz


@njit(cache=True)
def derivative_into(x: np.ndarray, u_L: np.ndarray, body: np.ndarray, ground: np.ndarray, out: np.ndarray) -> None:
    """``xdot = f(x, u_L, u_g(x))`` into ``out`` (STATE_SIZE,), zero over the contact state (ref.
    :func:`plant.dynamics.derivative`)."""
    lever = np.empty((4, 3))
    lever_rate = np.empty((4, 3))
    pos = np.empty((4, 3))
    vel = np.empty((4, 3))
    forces = np.empty((4, 3))
    _derivative(x, u_L, body, ground, x[I_ANCHOR:I_SLID], out, lever, lever_rate, pos, vel, forces, np.empty(4))
    for j in range(RIGID_STATE_SIZE, STATE_SIZE):
        out[j] = 0.0


@njit(cache=True)
def orthonormalise_rows(out: np.ndarray) -> None:
    """In place on ``out[24:33]`` (R_B row-major): ``R <- R (3 I - R^T R) / 2`` (ref. ``integrate.orthonormalise``)."""
    R = np.empty((3, 3))
    for k in range(3):
        for j in range(3):
            R[k, j] = out[24 + 3 * k + j]
    C = np.empty((3, 3))
    for j in range(3):
        for m in range(3):
            s = 0.0
            for k in range(3):
                s += R[k, j] * R[k, m]
            C[j, m] = (1.5 if j == m else 0.0) - 0.5 * s
    for k in range(3):
        for m in range(3):
            out[24 + 3 * k + m] = R[k, 0] * C[0, m] + R[k, 1] * C[1, m] + R[k, 2] * C[2, m]


@njit(cache=True)
def rk4_step_into(x: np.ndarray, u_L: np.ndarray, dt: float, body: np.ndarray, ground: np.ndarray,
                  work: np.ndarray, out: np.ndarray) -> None:
    """Contact update, one RK4 step and re-orthonormalisation into ``out`` (STATE_SIZE,), which may be ``x``.

    The contact state is updated once for ``x`` (:func:`_update_contact`, sharing the first stage's
    foot kinematics) and held over the step. ``work`` is caller-provided scratch of shape
    (WORK_ROWS, STATE_SIZE) (ref. :func:`plant.integrate.rk4_step`).
    """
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
    _update_contact(x, pos, vel, ground, dt, contact)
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
    sixth = dt / 6.0
    for j in range(n):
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
    rk4_step_into(x, u_L, dt, body, ground, work, out)
    return STATUS_OK
