"""Observations and problems of the force-distribution QP (governors/qp/) with independently computed answers.

Trotting observations (the authors' gains, the (FR, HL) diagonal), an SLSQP solution written on the body
acceleration, and the problem every QP backend solves written out in the standard form of
:mod:`tests.support.kkt` from :mod:`governors.tip` (not from :mod:`governors.qp.problem`), with two cases whose
solution has a closed form.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.optimize import minimize

from governors import tip
from governors.base import Command, Observation
from governors.qp import QpEnforcer
from plant.params import GRAVITY_MPS2
from tests.support.kkt import StandardQp

MASS_KG = 4.3
MU_S = 0.2
U_MIN_N = 2.0
K = np.hstack((np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])))
FEET_FR_HL = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])


def make_obs(x_p, x_r=None, feet=FEET_FR_HL, mu_s=MU_S, u_min=U_MIN_N, time_s=0.0) -> Observation:
    """A trotting observation: CoM at ~0.5 m over the (FR, HL) diagonal, the authors' gains."""
    x_r = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) if x_r is None else np.asarray(x_r, float)
    feet = np.asarray(feet, float)
    return Observation(
        time_s=time_s, x_p=np.asarray(x_p, float), x_r=x_r, x_r_rate=np.array([0.2, 0, 0, 0, 0, 0.0]),
        stance_pair=(0, 3), stance_feet=feet, K=K, mass=MASS_KG, mu_s=mu_s, u_min=u_min, dt=1e-3,
        schedule_times_s=np.array([0.25, 0.5]), schedule_pairs=((0, 3), (1, 2)),
        schedule_feet=np.stack([feet, feet * [1, -1, 1]]),
    )


def random_observations(n: int, seed: int, spread: float = 1.0) -> list[Observation]:
    """Plant states scattered around a 0.2 m/s trot; ``spread`` scales the errors (1: often constrained)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        x_p = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) + spread * rng.normal(0, [0.02, 0.06, 0.02, 0.2, 0.3, 0.3])
        x_p[0:2] += rng.uniform(-0.05, 0.05, 2)
        out.append(make_obs(x_p))
    return out


def solve(solver: str, obs: Observation, **options) -> Command:
    enforcer = QpEnforcer(solver=solver, **options)
    enforcer.reset(obs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return enforcer.command(obs)


def reference_solution(obs: Observation, u_max: float = 200.0) -> np.ndarray:
    """Independent solution on the body acceleration: min |m(a - g) - F_des|^2 s.t. tip rows >= 0, u_z <= u_max."""
    F_des = obs.mass * (obs.K @ (obs.x_r - obs.x_p) - GRAVITY_MPS2)
    J_a, d_a = tip.acceleration_rows(obs.x_p[0:3], obs.stance_feet, obs.mass, obs.mu_s, obs.u_min)
    M = tip.force_split(obs.x_p[0:3], obs.stance_feet)
    uz = M[[2, 5]] * obs.mass
    cons = [
        {"type": "ineq", "fun": lambda a: J_a @ a + d_a, "jac": lambda a: J_a},
        {"type": "ineq", "fun": lambda a: u_max - uz @ (a - GRAVITY_MPS2), "jac": lambda a: -uz},
    ]
    a_des = F_des / obs.mass + GRAVITY_MPS2  # same minimiser, objective in (m/s^2)^2
    obj = lambda a: 0.5 * np.sum((a - a_des) ** 2)  # noqa: E731
    jac = lambda a: a - a_des  # noqa: E731
    res = minimize(obj, np.zeros(3), jac=jac, constraints=cons, method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
    assert res.success, res.message
    return res.x


# ------------------------------------------------------------------ the backends' problem, written out
UNIT_GAINS = np.hstack((np.eye(3), np.zeros((3, 3))))
"""``K = [I, 0]``: with a 1 kg body, ``F_des = x_r - x_p - g`` (position rows only)."""
MIDPOINT_FEET = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
"""Stance feet symmetric about the CoM at ``(0, 0, 0.5)``: the TIP split gives each foot half the net force."""
REGULARIZATION = 1e-6
"""``eps`` of :class:`governors.qp.problem.QpSettings` (its default)."""
U_MAX_N = 200.0
"""The normal-force bound of :class:`governors.qp.QpEnforcer` (its default) [N]."""


def net_force_obs(F_N, p_com=(0.0, 0.0, 0.5), feet=MIDPOINT_FEET, mu_s: float = MU_S, u_min: float = U_MIN_N
                  ) -> Observation:
    """An observation whose desired net contact force ``F_des = m (K (x_r - x_p) - g)`` is ``F_N`` (3,) [N]
    (1 kg body, :data:`UNIT_GAINS`, CoM at rest at ``p_com``)."""
    x_p = np.array([*p_com, 0.0, 0.0, 0.0])
    F = np.asarray(F_N, float)
    x_r = x_p + np.concatenate((F + GRAVITY_MPS2, np.zeros(3)))
    feet = np.asarray(feet, float)
    return Observation(
        time_s=0.0, x_p=x_p, x_r=x_r, x_r_rate=np.zeros(6), stance_pair=(0, 3), stance_feet=feet, K=UNIT_GAINS,
        mass=1.0, mu_s=mu_s, u_min=u_min, dt=1e-3, schedule_times_s=np.array([0.25]), schedule_pairs=((0, 3),),
        schedule_feet=feet[None],
    )


def unconstrained_midpoint_grf(F_N, eps: float = REGULARIZATION) -> np.ndarray:
    """The QP's forces ``[u_1; u_2]`` (6,) [N] for the desired net force ``F_N`` with the CoM midway between the
    feet and no row active: ``u_i = F / (2 + eps)`` (the minimiser of ``1/2 |2u - F|^2 + eps |u|^2``)."""
    return np.tile(np.asarray(F_N, float) / (2.0 + eps), 2)


def sliding_midpoint_grf(F_x_N: float, F_z_N: float, mu_s: float = MU_S, eps: float = REGULARIZATION
                         ) -> np.ndarray:
    """The QP's forces (6,) [N] for ``F = (F_x, 0, F_z)`` with ``F_x > mu_s F_z``, CoM midway between the feet:
    both feet on the face ``u_x = mu_s u_z``, ``u_i = t (mu_s, 0, 1)`` with ``t`` minimising
    ``1/2 |2 t (mu_s, 1) - (F_x, F_z)|^2 + eps (1 + mu_s^2) t^2``."""
    t = 2.0 * (mu_s * F_x_N + F_z_N) / (4.0 * (1.0 + mu_s**2) + 2.0 * eps * (1.0 + mu_s**2))
    return np.tile(t * np.array([mu_s, 0.0, 1.0]), 2)


def bounded_midpoint_grf(u_z_N: float) -> np.ndarray:
    """The QP's forces (6,) [N] for ``F = (0, 0, F_z)`` with ``F_z / 2`` outside ``[u_min, u_max]``, CoM midway
    between the feet: both feet at the bound ``u_z_N``, no tangential force."""
    return np.array([0.0, 0.0, u_z_N, 0.0, 0.0, u_z_N])


def force_qp(obs: Observation, u_max: float = U_MAX_N, eps: float = REGULARIZATION, soft_weight: float | None = None
             ) -> StandardQp:
    """The QP of ``obs`` on ``u = [u_1; u_2]`` (6,) [N] in standard form (the paper's four-face pyramid).

    ``minimise 1/2 |u_1 + u_2 - F_des|^2 + 1/2 eps |u|^2`` subject to the distribution rows ``D u = 0``,
    ``mu_s u_iz -+ u_ix >= 0``, ``mu_s u_iz -+ u_iy >= 0``, ``u_min <= u_iz <= u_max`` (``obs.mu_s``,
    ``obs.u_min``). ``D``: rows 3-5 of :func:`governors.tip.distribution_matrix`, the last two divided by the
    support length. With ``soft_weight`` ``w`` the rows are the penalty ``1/2 w |D u|^2`` instead.
    """
    mu_s, u_min = obs.mu_s, obs.u_min
    F = obs.mass * (obs.K @ (obs.x_r - obs.x_p) - GRAVITY_MPS2)
    S = np.hstack((np.eye(3), np.eye(3)))
    D = tip.distribution_matrix(obs.x_p[0:3], obs.stance_feet)[3:6]
    D[1:] /= np.hypot(*(obs.stance_feet[0, :2] - obs.stance_feet[1, :2]))
    rows, bounds = [], []
    for foot in range(2):
        for axis in (0, 1):
            for sign in (-1.0, 1.0):
                row = np.zeros(6)
                row[3 * foot + 2] = mu_s
                row[3 * foot + axis] = sign
                rows.append(row)
                bounds.append(0.0)
    for foot in range(2):
        row = np.zeros(6)
        row[3 * foot + 2] = 1.0
        rows += [row, -row]
        bounds += [u_min, -u_max]
    P = S.T @ S + eps * np.eye(6)
    if soft_weight is not None:
        P, D = P + soft_weight * D.T @ D, np.zeros((0, 6))
    return StandardQp(P=P, q=-S.T @ F, A_eq=D, b_eq=np.zeros(D.shape[0]), A_in=np.array(rows), b_in=np.array(bounds))
