"""Compliant ground with Stribeck friction (paper eq. 7). NumPy reference.

The ground is a plane through the world origin, level by default or tilted about world y by
``GroundParams.slope_deg`` (uphill toward +x). Everything below works in the **surface frame**: the
in-plane axes ``t_1 = (cos, 0, sin)`` (uphill) and ``t_2 = y`` and the normal ``n = (-sin, 0, cos)``
(:attr:`GroundParams.surface_frame`; the identity on level ground). A foot's height above the surface
is ``h = n . p``, its in-plane coordinates ``(t_1 . p, y)``; the friction coefficients under it are
those of the :class:`~plant.params.FrictionPatch` its world x lies in, else the ground's
(:func:`friction_coefficients`).

For a foot with ``h <= 0`` the normal law is ``u_n = max(0, -k_gz h - k_dz hdot)`` (no adhesion); a
foot with ``h > 0`` gets no force. Friction acts per in-plane axis ``a`` in {t_1, t_2} (eq. 7 is per
axis, so the friction set is the four-face pyramid aligned with the surface, the one the TIP
constraint rows use), with the Stribeck coefficient ``s(v) = mu_c - (mu_c - mu_s) exp(-(v / v_s)^2)``.
Two laws (``GroundParams.model``):

``"stick_slip"`` (default; docs/plant.md section 2b). Each foot has an anchor point ``A`` on the
ground (plant state, :mod:`plant.state`; in-plane coordinates). With the deflection ``d = p_a - A_a``
held within the elastic limit ``|d| <= mu_s u_n / k_t`` (:func:`elastic_deflection`), the stick force
is ``f = -k_t d - d_t adot``. If ``|f| <= mu_s u_n`` the foot sticks and that is the friction force;
otherwise it slides with the paper's kinetic friction,
``u_a = sign(f) s(|adot|) u_n - mu_v adot`` (``sign(f) = -sgn(adot)`` in a slide). Once per
integration step :func:`update_contact_state` drags the anchors to the elastic limit, forgets the
anchor of a foot in the air and puts it at the predicted contact point.

``"regularised"`` (the first milestone's law, kept bit-identical):
``u_a = -s(adot) u_n tanh(adot / v_eps) - mu_v adot``; feet creep under any tangential load
(docs/plant.md section 2).

The force on the foot in the world is ``u_1 t_1 + u_2 t_2 + u_n n`` (on level ground
``(u_x, u_y, u_z)``). The viscous term follows the paper literally: it acts whenever the foot is at or
below the surface, also while the normal force is clipped at zero (a foot leaving the ground fast).
The compiled counterparts are in :mod:`plant.ground_fast` (``contact_forces_into``, ``update_contact_into``).
"""

from __future__ import annotations

import math

import numpy as np

from .exceptions import InputError
from .params import GroundParams


# --------------------------------------------------------------------------- the surface
def to_surface(vectors_world: np.ndarray, ground: GroundParams) -> np.ndarray:
    """World vectors (n, 3) in the surface frame: columns ``(t_1 ., t_2 ., n .)`` (n, 3).

    Applied to positions it gives the in-plane coordinates and the height above the plane (the plane
    passes through the origin); on level ground it returns the input unchanged.
    """
    return np.asarray(vectors_world, dtype=float) @ ground.surface_frame.T


def to_world(vectors_surface: np.ndarray, ground: GroundParams) -> np.ndarray:
    """Surface-frame vectors (n, 3) back in the world frame (n, 3) (inverse of :func:`to_surface`)."""
    return np.asarray(vectors_surface, dtype=float) @ ground.surface_frame


def friction_coefficients(foot_pos_m: np.ndarray, ground: GroundParams) -> tuple[np.ndarray, np.ndarray]:
    """``(mu_s, mu_c)`` under each foot (n,), (n,): the patch's where its world x is in one, else the ground's.

    Parameters
    ----------
    foot_pos_m : ndarray (n, 3)
        Foot positions, **world** frame [m] (the strips are in world x).
    """
    x = np.asarray(foot_pos_m, dtype=float)[:, 0]
    mu_s = np.full(x.shape, ground.mu_s)
    mu_c = np.full(x.shape, ground.mu_c)
    for patch in ground.patches:
        inside = (x >= patch.x_min_m) & (x < patch.x_max_m)
        mu_s[inside] = patch.mu_s
        mu_c[inside] = patch.mu_c
    return mu_s, mu_c


# --------------------------------------------------------------------------- the laws (surface frame)
def stribeck_coefficient(slip_speed_mps: np.ndarray | float, ground: GroundParams,
                         mu_s: np.ndarray | float | None = None, mu_c: np.ndarray | float | None = None) -> np.ndarray:
    """Friction coefficient ``s(v) = mu_c - (mu_c - mu_s) exp(-(v / v_s)^2)`` [-].

    Equal to ``mu_s`` at zero slip and tends to ``mu_c`` at high slip speed. ``mu_s``, ``mu_c``:
    the coefficients under the foot (default: the ground's; broadcast against ``slip_speed_mps``).
    """
    v = np.asarray(slip_speed_mps, dtype=float)
    mu_s = ground.mu_s if mu_s is None else mu_s
    mu_c = ground.mu_c if mu_c is None else mu_c
    return mu_c - (mu_c - mu_s) * np.exp(-(v / ground.v_s) ** 2)


def regularised_sign(v_mps: np.ndarray | float, ground: GroundParams) -> np.ndarray:
    """``tanh(v / v_eps)``, the smooth stand-in for ``sgn(v)`` [-]."""
    return np.tanh(np.asarray(v_mps, dtype=float) / ground.v_eps)


def normal_force(height_m: np.ndarray, height_rate_mps: np.ndarray, ground: GroundParams) -> np.ndarray:
    """Normal force ``max(0, -k_gz h - k_dz hdot)`` for feet at or below the surface (``h <= 0``), else 0 [N].

    ``height_m``: the height above the surface (``n . p``; world z on level ground).
    """
    z = np.asarray(height_m, dtype=float)
    zd = np.asarray(height_rate_mps, dtype=float)
    push = np.maximum(0.0, -ground.k_gz * z - ground.k_dz * zd)
    return np.where(z <= 0.0, push, 0.0)


def friction_force(slip_velocity_mps: np.ndarray, normal_force_N: np.ndarray, ground: GroundParams,
                   mu_s: np.ndarray | None = None, mu_c: np.ndarray | None = None) -> np.ndarray:
    """Friction along one in-plane axis, ``-s(v) u_n tanh(v / v_eps) - mu_v v`` [N] (regularised law).

    Apply only to feet in contact (the caller zeroes feet above ground). ``mu_s``, ``mu_c``: as in
    :func:`stribeck_coefficient`.
    """
    v = np.asarray(slip_velocity_mps, dtype=float)
    s = stribeck_coefficient(v, ground, mu_s, mu_c)
    return -s * normal_force_N * regularised_sign(v, ground) - ground.mu_v * v


def _static_limit(normal_force_N: np.ndarray, ground: GroundParams, mu_s: np.ndarray | None) -> np.ndarray:
    mu = ground.mu_s if mu_s is None else np.asarray(mu_s, dtype=float)
    return mu * np.asarray(normal_force_N, dtype=float)


def elastic_deflection(foot_pos_m: np.ndarray, anchors_m: np.ndarray, normal_force_N: np.ndarray,
                       ground: GroundParams, mu_s: np.ndarray | None = None) -> np.ndarray:
    """Deflection ``clip(p - A, -mu_s u_n / k_t, mu_s u_n / k_t)`` per foot and in-plane axis (n, 2) [m].

    The spring of a sticking foot never stores more than the static friction limit. ``foot_pos_m``
    (n, 3) in the surface frame (its first two columns are the in-plane coordinates; on level ground the
    world positions); ``mu_s`` (n,) the coefficient under each foot (default the ground's).
    """
    limit = (_static_limit(normal_force_N, ground, mu_s) / ground.k_t)[:, None]
    return np.clip(foot_pos_m[:, :2] - anchors_m, -limit, limit)


def effective_anchors(foot_pos_m: np.ndarray, anchors_m: np.ndarray, normal_force_N: np.ndarray,
                      ground: GroundParams, mu_s: np.ndarray | None = None) -> np.ndarray:
    """Anchors dragged to the elastic limit ``|p - A| <= mu_s u_n / k_t`` per axis (n, 2) [m].

    An anchor within the limit stays where it is; one beyond it moves to ``p -+ mu_s u_n / k_t``.
    Idempotent; the anchors of feet in the air (``h > 0``, the third column) come back unchanged (they
    carry no force). Arguments in the surface frame, as :func:`elastic_deflection`.
    """
    limit = (_static_limit(normal_force_N, ground, mu_s) / ground.k_t)[:, None]
    deflection = foot_pos_m[:, :2] - anchors_m
    dragged = np.where(deflection > 0.0, foot_pos_m[:, :2] - limit, foot_pos_m[:, :2] + limit)
    moved = np.where(np.abs(deflection) <= limit, anchors_m, dragged)
    return np.where((foot_pos_m[:, 2] <= 0.0)[:, None], moved, anchors_m)


def stick_slip_friction(foot_pos_m: np.ndarray, foot_vel_mps: np.ndarray, anchors_m: np.ndarray,
                        normal_force_N: np.ndarray, ground: GroundParams, mu_s: np.ndarray | None = None,
                        mu_c: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Stick-slip friction per foot and in-plane axis, and which axes slide.

    Parameters
    ----------
    foot_pos_m, foot_vel_mps : ndarray (n, 3)
        Foot positions [m] and velocities [m/s], surface frame (world on level ground).
    anchors_m : ndarray (n, 2)
        Anchor points, in-plane coordinates [m].
    normal_force_N : ndarray (n,)
        ``u_n`` of each foot [N].
    ground : GroundParams
    mu_s, mu_c : ndarray (n,), optional
        Friction coefficients under each foot (:func:`friction_coefficients`); default the ground's.

    Returns
    -------
    u_xy : ndarray (n, 2)
        Friction force along ``t_1``, ``t_2`` [N] (apply only to feet in contact).
    sliding : ndarray (n, 2) of bool
        True where the foot slides along that axis: the force is on the kinetic branch (the stick
        force would exceed ``mu_s u_n``) and the deflection is at the elastic limit, so the anchor
        is dragged and the contact point moves over the ground. (On the kinetic branch with the
        deflection still inside the limit, the damper alone exceeds the cap, typically for a few
        0.1 ms after a touchdown: the force is at the limit while the pad takes up the motion.)
    """
    u_z = np.asarray(normal_force_N, dtype=float)[:, None]
    mu_s_col = None if mu_s is None else np.asarray(mu_s, dtype=float)[:, None]
    mu_c_col = None if mu_c is None else np.asarray(mu_c, dtype=float)[:, None]
    v = foot_vel_mps[:, :2]
    cap = (ground.mu_s if mu_s_col is None else mu_s_col) * u_z
    at_limit = np.abs(foot_pos_m[:, :2] - anchors_m) >= cap / ground.k_t
    stick = -ground.k_t * elastic_deflection(foot_pos_m, anchors_m, normal_force_N, ground, mu_s) - ground.d_t * v
    kinetic_branch = np.abs(stick) > cap
    s = stribeck_coefficient(v, ground, mu_s_col, mu_c_col)
    kinetic = np.where(stick > 0.0, 1.0, -1.0) * s * u_z - ground.mu_v * v
    return np.where(kinetic_branch, kinetic, stick), kinetic_branch & at_limit


# --------------------------------------------------------------------------- world-frame entry points
def contact_forces(foot_pos_m: np.ndarray, foot_vel_mps: np.ndarray, ground: GroundParams,
                   anchors_m: np.ndarray | None = None) -> np.ndarray:
    """Ground reaction force on each foot, world frame.

    Parameters
    ----------
    foot_pos_m : ndarray (n, 3)
        Foot positions, world frame [m].
    foot_vel_mps : ndarray (n, 3)
        Foot velocities, world frame [m/s].
    ground : GroundParams
    anchors_m : ndarray (n, 2), optional
        Stick-slip anchors, in-plane coordinates ``(t_1 . p, y)`` [m] (world (x, y) on level ground);
        required by the ``"stick_slip"`` law, ignored by ``"regularised"``.

    Returns
    -------
    ndarray (n, 3)
        ``u_g`` per foot [N]; zero rows for feet above the surface (h > 0).
    """
    return contact_forces_and_sliding(foot_pos_m, foot_vel_mps, ground, anchors_m)[0]


def surface_contact_forces_and_sliding(foot_pos_m: np.ndarray, foot_vel_mps: np.ndarray, ground: GroundParams,
                                       anchors_m: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`contact_forces_and_sliding` with the forces in the surface frame ``(u_1, u_2, u_n)`` (n, 3) [N].

    Arguments in the world frame, as :func:`contact_forces`.
    """
    p = to_surface(foot_pos_m, ground)
    v = to_surface(foot_vel_mps, ground)
    mu_s, mu_c = friction_coefficients(foot_pos_m, ground)
    h = p[:, 2]
    in_contact = h <= 0.0
    u_n = normal_force(h, v[:, 2], ground)
    if ground.stick_slip:
        if anchors_m is None:
            raise InputError("anchors_m", None, "the (n, 2) anchor points the stick_slip friction law needs")
        u_t, sliding_axes = stick_slip_friction(p, v, anchors_m, u_n, ground, mu_s, mu_c)
    else:
        u_t = friction_force(v[:, :2], u_n[:, None], ground, mu_s[:, None], mu_c[:, None])
        sliding_axes = np.abs(v[:, :2]) > ground.v_eps
    forces = np.concatenate([u_t, u_n[:, None]], axis=1)
    return np.where(in_contact[:, None], forces, 0.0), in_contact & sliding_axes.any(axis=1)


def contact_forces_and_sliding(foot_pos_m: np.ndarray, foot_vel_mps: np.ndarray, ground: GroundParams,
                               anchors_m: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`contact_forces` and, per foot, whether it slides (n,) bool.

    A foot slides when either in-plane axis slides: under ``"stick_slip"``, the force is on the
    kinetic branch and the anchor is being dragged (:func:`stick_slip_friction`); under
    ``"regularised"`` (which has no stick), its speed along the axis exceeds ``v_eps`` (the foot is
    past the tanh ramp, on the kinetic branch).
    Feet in the air do not slide.
    """
    forces, sliding = surface_contact_forces_and_sliding(foot_pos_m, foot_vel_mps, ground, anchors_m)
    return to_world(forces, ground), sliding


def update_contact_state(foot_pos_m: np.ndarray, foot_vel_mps: np.ndarray, anchors_m: np.ndarray,
                         slid_m: np.ndarray, ground: GroundParams, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The once-per-step contact update, at the state that starts a step (docs/plant.md 2b).

    * A foot in the air forgets its anchor: the new one is the point where it would touch the ground
      within this step at its current velocity (``a + adot min(dt, h / -hdot)`` per in-plane
      coordinate ``a`` if ``hdot < 0``, else ``a``), so that at touchdown the anchor is the contact
      point.
    * A foot in contact: ``"stick_slip"`` drags its anchor to the elastic limit
      (:func:`effective_anchors`, with the static coefficient under the foot); ``"regularised"`` puts
      it at the foot (no stick). The distance the anchor moved is added to the foot's odometer ``slid``.

    Parameters
    ----------
    foot_pos_m, foot_vel_mps : ndarray (n, 3)
        At the start of the step, world frame [m, m/s].
    anchors_m : ndarray (n, 2)
        Anchors before the update, in-plane coordinates [m].
    slid_m : ndarray (n,)
        Odometers before the update [m].
    ground : GroundParams
    dt_s : float
        The step about to be taken [s].

    Returns
    -------
    anchors : ndarray (n, 2)
    slid : ndarray (n,)
    """
    p = to_surface(foot_pos_m, ground)
    v = to_surface(foot_vel_mps, ground)
    z = p[:, 2]
    zdot = v[:, 2]
    in_contact = z <= 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(zdot < 0.0, np.minimum(dt_s, z / -zdot), 0.0)
    predicted = p[:, :2] + v[:, :2] * tau[:, None]
    if ground.stick_slip:
        u_z = normal_force(z, zdot, ground)
        mu_s, _ = friction_coefficients(foot_pos_m, ground)
        touching = effective_anchors(p, anchors_m, u_z, ground, mu_s)
    else:
        touching = p[:, :2].copy()
    moved = np.sqrt(((touching - anchors_m) ** 2).sum(axis=1))
    anchors = np.where(in_contact[:, None], touching, predicted)
    slid = slid_m + np.where(in_contact, moved, 0.0)
    return anchors, slid


def anchors_at(foot_pos_m: np.ndarray, ground: GroundParams) -> np.ndarray:
    """In-plane coordinates ``(t_1 . p, y)`` of world points (n, 2) [m]: the anchor of a foot placed there."""
    return to_surface(foot_pos_m, ground)[:, :2]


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
