"""Equations of motion of the HROM, ``xdot = f(x, u_L, u_g)`` (NumPy reference; docs/plant.md section 1).

Newton-Euler form of the paper's Euler-Lagrange equations (massless legs, all
mass in the body):

* ``m dv_B/dt = m g + sum_i u_gi + F_ext`` (world frame; ``F_ext`` an external force on the CoM, a push,
  zero unless given),
* ``I dw_B/dt + w_B x I w_B = sum_i (l_hi + l_fi) x (R_B^T u_gi)`` (body frame),
* ``dR_B/dt = R_B [w_B]x``, ``dp_B/dt = v_B``, ``d2 q_L/dt2 = u_L``;
* the contact state (anchors, odometers) has zero derivative: it changes only in the once-per-step
  update :func:`plant.ground.update_contact_state` (done by :func:`plant.integrate.rk4_step`).

The paper's generalized-force form (eq. 3), ``M vdot + h = sum_i B_gi^T u_gi``
with ``v = [v_B, w_B]`` and ``B_gi = d(pdot_Fi)/dv``, is given by
:func:`mass_matrix`, :func:`bias_vector` and :func:`contact_jacobian`; the tests
check that both forms agree. The compiled counterpart is
:func:`plant.dynamics_fast.derivative_into`.
"""

from __future__ import annotations

import numpy as np

from . import ground as ground_model
from . import kinematics as kin
from . import state as S
from .params import GRAVITY_MPS2, GroundParams, HuskyParams


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix ``[v]x`` with ``[v]x w = v x w``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def derivative_with_forces(x: np.ndarray, u_L: np.ndarray, u_g: np.ndarray, husky: HuskyParams,
                           external_force_N: np.ndarray | None = None) -> np.ndarray:
    """``xdot`` for given ground forces (Newton-Euler form).

    Parameters
    ----------
    x : ndarray (STATE_SIZE,)
        State (layout :mod:`plant.state`).
    u_L : ndarray (12,)
        Joint accelerations ``[phidd(4), gammadd(4), rdd(4)]`` [rad/s^2, m/s^2].
    u_g : ndarray (4, 3)
        Ground force on each foot, world frame [N].
    husky : HuskyParams
    external_force_N : ndarray (3,), optional
        A force on the body CoM, world frame [N] (a push; no moment about the CoM). None: zero.

    Returns
    -------
    ndarray (STATE_SIZE,)
        Zero over the contact state.
    """
    R = kin.rotation(x)
    w = x[S.OMEGA]
    inertia = husky.inertia
    lever_body = kin.foot_vectors_body(x, husky)  # l_h + l_f, body frame
    forces_body = u_g @ R  # rows R^T u_gi
    torque_body = kin.cross(lever_body, forces_body).sum(axis=0)

    xdot = np.zeros(S.STATE_SIZE)
    xdot[S.Q_LEGS] = x[S.QD_LEGS]
    xdot[S.QD_LEGS] = u_L
    xdot[S.ROTATION] = (R @ skew(w)).ravel()
    xdot[S.POSITION] = x[S.VELOCITY]
    net = u_g.sum(axis=0)
    if external_force_N is not None:
        net = net + np.asarray(external_force_N, dtype=float)
    xdot[S.VELOCITY] = GRAVITY_MPS2 + net / husky.mass
    xdot[S.OMEGA] = (torque_body - kin.cross(w, inertia * w)) / inertia
    return xdot


def anchors(x: np.ndarray) -> np.ndarray:
    """The stick-slip anchors stored in ``x``, in-plane coordinates per foot (4, 2) [m] (a view; world
    (x, y) on level ground, ``(t_1 . p, y)`` on a slope: :func:`plant.ground.anchors_at`)."""
    return x[S.ANCHORS].reshape(S.N_LEGS, 2)


def ground_forces(x: np.ndarray, husky: HuskyParams, ground: GroundParams) -> np.ndarray:
    """Ground reaction force on each foot at state ``x``, world frame (4, 3) [N]."""
    return ground_model.contact_forces(kin.foot_positions(x, husky), kin.foot_velocities(x, husky), ground,
                                       anchors(x))


def sliding_feet(x: np.ndarray, husky: HuskyParams, ground: GroundParams) -> np.ndarray:
    """Which feet slide at state ``x`` (4,) bool (:func:`plant.ground.contact_forces_and_sliding`)."""
    return ground_model.contact_forces_and_sliding(kin.foot_positions(x, husky), kin.foot_velocities(x, husky),
                                                   ground, anchors(x))[1]


def update_contact_state(x: np.ndarray, husky: HuskyParams, ground: GroundParams, dt_s: float) -> np.ndarray:
    """A copy of ``x`` with the contact state updated for a step of ``dt_s``
    (:func:`plant.ground.update_contact_state`)."""
    out = np.array(x, dtype=float)
    new_anchors, slid = ground_model.update_contact_state(kin.foot_positions(x, husky), kin.foot_velocities(x, husky),
                                                          anchors(x), x[S.SLID], ground, dt_s)
    out[S.ANCHORS] = new_anchors.ravel()
    out[S.SLID] = slid
    return out


def contact_state_at_feet(x: np.ndarray, husky: HuskyParams, ground: GroundParams | None = None) -> np.ndarray:
    """A copy of ``x`` whose anchors sit at the feet and whose odometers are zero (a fresh contact state).

    The anchors are the feet's in-plane coordinates on ``ground`` (default: level ground, world (x, y)).
    """
    out = np.array(x, dtype=float)
    feet = kin.foot_positions(x, husky)
    out[S.ANCHORS] = (feet[:, :2] if ground is None else ground_model.anchors_at(feet, ground)).ravel()
    out[S.SLID] = 0.0
    return out


def derivative(x: np.ndarray, u_L: np.ndarray, husky: HuskyParams, ground: GroundParams,
               external_force_N: np.ndarray | None = None) -> np.ndarray:
    """The paper's ``xdot = f(x, u_L, u_g(x))`` with ``u_g`` from the ground model (STATE_SIZE,).

    ``external_force_N`` (3,): a force on the CoM, world [N] (:func:`derivative_with_forces`)."""
    return derivative_with_forces(x, u_L, ground_forces(x, husky, ground), husky, external_force_N)


# --------------------------------------------------------------------------- generalized-force form (eq. 3)
def mass_matrix(husky: HuskyParams) -> np.ndarray:
    """``M = diag(m I_3, I_B)`` (6, 6) [kg, kg m^2]; constant because the legs are massless."""
    return np.diag(np.concatenate([np.full(3, husky.mass), husky.inertia]))


def bias_vector(x: np.ndarray, husky: HuskyParams) -> np.ndarray:
    """``h = [-m g, w_B x I w_B]`` (6,) [N, N m]: gravity and the gyroscopic term."""
    w = x[S.OMEGA]
    return np.concatenate([-husky.mass * GRAVITY_MPS2, np.cross(w, husky.inertia * w)])


def contact_jacobian(x: np.ndarray, husky: HuskyParams, leg: int) -> np.ndarray:
    """``B_gi = d(pdot_Fi)/dv`` (3, 6) for ``v = [v_B, w_B]``: ``[I_3, -R_B [l_hi + l_fi]x]``."""
    R = kin.rotation(x)
    lever = kin.foot_vectors_body(x, husky)[leg]
    return np.hstack([np.eye(3), -R @ skew(lever)])


def generalized_acceleration(x: np.ndarray, u_g: np.ndarray, husky: HuskyParams) -> np.ndarray:
    """Solve eq. 3, ``M vdot = sum_i B_gi^T u_gi - h``, for ``vdot = [dv_B/dt, dw_B/dt]`` (6,)."""
    rhs = -bias_vector(x, husky)
    for leg in range(S.N_LEGS):
        rhs += contact_jacobian(x, husky, leg).T @ u_g[leg]
    return np.linalg.solve(mass_matrix(husky), rhs)


# --------------------------------------------------------------------------- conserved quantities
def angular_momentum_world(x: np.ndarray, husky: HuskyParams) -> np.ndarray:
    """Angular momentum about the CoM, world frame, ``R_B I w_B`` (3,) [kg m^2/s]."""
    return kin.rotation(x) @ (husky.inertia * x[S.OMEGA])


def rotational_kinetic_energy(x: np.ndarray, husky: HuskyParams) -> float:
    """``w^T I w / 2`` [J]."""
    w = x[S.OMEGA]
    return 0.5 * float(w @ (husky.inertia * w))


# --------------------------------------------------------------------------- friction stiffness (docs/plant.md)
RK4_REAL_STABILITY_LIMIT = 2.785293563405282
"""``|z|`` where classical RK4's stability interval on the negative real axis ends: ``|R(-z)| = 1``."""


def foot_mobility(x: np.ndarray, husky: HuskyParams, leg: int) -> np.ndarray:
    """Mobility of the free body at one foot, world frame (3, 3) [1/kg].

    The foot acceleration caused by a force ``F`` at the foot (legs held, no other force) is
    ``G F`` with ``G = I_3 / m + R_B [l]x^T I_B^{-1} [l]x R_B^T``, ``l = l_hi + l_fi``.
    ``1 / lambda_max`` of its horizontal block is the smallest effective mass a horizontal
    friction force at that foot acts on.
    """
    R = kin.rotation(x)
    lever = skew(kin.foot_vectors_body(x, husky)[leg])
    return np.eye(3) / husky.mass + R @ lever.T @ np.diag(1.0 / husky.inertia) @ lever @ R.T


def min_stable_v_eps(x: np.ndarray, husky: HuskyParams, mu_s: float, load_N: float, dt_s: float,
                     leg: int | None = None) -> float:
    """Smallest ``v_eps`` [m/s] for which RK4 at ``dt_s`` is stable on the stick-phase friction mode.

    Near zero slip, ``-s u_z tanh(v / v_eps)`` is a damper of coefficient ``mu_s u_z / v_eps``
    acting on the horizontal mobility ``G_xy`` of the foot (:func:`foot_mobility`); the mode's
    eigenvalue is ``-mu_s u_z lambda_max(G_xy) / v_eps`` and RK4 needs
    ``dt |lambda| <= RK4_REAL_STABILITY_LIMIT``. So
    ``v_eps >= dt mu_s u_z lambda_max(G_xy) / 2.785``. One loaded foot at a time (``leg=None``: the
    worst leg at ``x``); the tests check the bound against the eigenvalues of the full linearised plant.
    """
    legs = range(S.N_LEGS) if leg is None else (leg,)
    lam = max(np.linalg.eigvalsh(foot_mobility(x, husky, i)[:2, :2])[-1] for i in legs)
    return float(dt_s * mu_s * load_N * lam / RK4_REAL_STABILITY_LIMIT)


# --------------------------------------------------------------------------- stick-slip stiffness (docs/plant.md 2b)
def stick_mode_eigenvalues(x: np.ndarray, husky: HuskyParams, ground: GroundParams,
                           feet: tuple[int, ...] = (0, 1, 2, 3)) -> np.ndarray:
    """Eigenvalues [1/s] of the body held by sticking feet (their tangential springs and dampers).

    Linearisation about ``x`` with the legs held by their joints: the body's velocity ``v = [v_B, w_B]``
    moves foot ``i`` in the ground plane by ``P B_gi v`` (``B_gi``: :func:`contact_jacobian`, ``P`` the
    projection on the plane, horizontal on level ground), and each sticking foot pushes back with ``-k_t`` and
    ``-d_t`` times that.
    Returns the 12 eigenvalues of ``[[0, I], [-M^-1 K, -M^-1 D]]`` with
    ``K = k_t sum_i B_gi^T P B_gi``, ``D = d_t sum_i B_gi^T P B_gi`` (6 of them are 0: the vertical
    and roll/pitch-about-the-feet directions the horizontal springs do not hold give 0).
    """
    in_plane = ground.surface_frame[:2]
    P = in_plane.T @ in_plane  # the projection on the ground plane (diag(1, 1, 0) on level ground)
    S_sum = np.zeros((6, 6))
    for leg in feet:
        B = contact_jacobian(x, husky, leg)
        S_sum += B.T @ P @ B
    M_inv = np.linalg.inv(mass_matrix(husky))
    A = np.zeros((12, 12))
    A[:6, 6:] = np.eye(6)
    A[6:, :6] = -ground.k_t * M_inv @ S_sum
    A[6:, 6:] = -ground.d_t * M_inv @ S_sum
    return np.linalg.eigvals(A)


def rk4_amplification(z: np.ndarray) -> np.ndarray:
    """``|R(z)|`` of classical RK4, ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24``."""
    z = np.asarray(z, dtype=complex)
    return np.abs(1.0 + z + z * z / 2.0 + z ** 3 / 6.0 + z ** 4 / 24.0)


def max_stable_dt_for(eigenvalues: np.ndarray) -> float:
    """Largest step [s] with ``|R(lambda dt)| <= 1`` for every eigenvalue (bisection; inf if all are 0).

    Eigenvalues below 1e-6 of the largest in magnitude are taken as the zero modes they stand for
    (the rounding of a defective zero eigenvalue, not dynamics).
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    if lam.size == 0 or not np.any(np.abs(lam) > 0.0):
        return float("inf")
    lam = lam[np.abs(lam) > 1e-6 * np.max(np.abs(lam))]  # keeps at least the largest
    hi = 3.0 / float(np.max(np.abs(lam)))  # |z| <= 2.83 inside RK4's region; 3 is outside for real z
    lo = 0.0
    while np.all(rk4_amplification(lam * hi) <= 1.0 + 1e-12):
        lo, hi = hi, 2.0 * hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if np.all(rk4_amplification(lam * mid) <= 1.0 + 1e-12):
            lo = mid
        else:
            hi = mid
    return lo
