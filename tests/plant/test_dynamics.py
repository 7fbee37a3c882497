"""Dynamics: Newton-Euler vs the generalized-force form (eq. 3), free flight, massless legs, bounds."""

from __future__ import annotations

import numpy as np
import pytest

from plant import GRAVITY_MPS2, HROM, GroundParams, HuskyParams
from plant import dynamics as dyn
from plant import kinematics as kin
from plant import state as S
from plant.integrate import orthonormality_error
from tests.support.states import flying_state, random_state

RNG = np.random.default_rng(7)


def fd_contact_jacobian(x, husky, leg, h=1e-6):
    """B_gi = d(pdot_Fi)/dv by central differences of the foot velocity in v = [v_B, w_B]."""
    B = np.empty((3, 6))
    idx = list(range(S.VELOCITY.start, S.VELOCITY.stop)) + list(range(S.OMEGA.start, S.OMEGA.stop))
    for k, j in enumerate(idx):
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        B[:, k] = (kin.foot_velocities(xp, husky)[leg] - kin.foot_velocities(xm, husky)[leg]) / (2 * h)
    return B


def test_newton_euler_matches_generalized_force_form_on_random_states():
    husky = HuskyParams(inertia=[0.03, 0.07, 0.08])
    M = dyn.mass_matrix(husky)
    for _ in range(30):
        x = random_state(RNG)
        u_g = RNG.normal(0, 30, (4, 3))
        xdot = dyn.derivative_with_forces(x, np.zeros(12), u_g, husky)
        vdot = np.concatenate([xdot[S.VELOCITY], xdot[S.OMEGA]])
        rhs = sum(fd_contact_jacobian(x, husky, i).T @ u_g[i] for i in range(4))
        np.testing.assert_allclose(M @ vdot + dyn.bias_vector(x, husky), rhs, atol=1e-7)
        for i in range(4):
            np.testing.assert_allclose(dyn.contact_jacobian(x, husky, i), fd_contact_jacobian(x, husky, i), atol=1e-8)
        np.testing.assert_allclose(dyn.generalized_acceleration(x, u_g, husky), vdot, atol=1e-10)


def test_kinematic_rows_of_the_derivative():
    x = random_state(RNG)
    u = RNG.normal(0, 1, 12)
    xdot = HROM(backend="reference").derivative(x, u)
    np.testing.assert_array_equal(xdot[S.Q_LEGS], x[S.QD_LEGS])
    np.testing.assert_array_equal(xdot[S.QD_LEGS], u)
    np.testing.assert_array_equal(xdot[S.POSITION], x[S.VELOCITY])
    R = x[S.ROTATION].reshape(3, 3)
    np.testing.assert_allclose(xdot[S.ROTATION].reshape(3, 3), R @ dyn.skew(x[S.OMEGA]), atol=1e-15)


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_free_flight_is_ballistic_even_with_moving_legs(backend):
    model = HROM(backend=backend)
    x0 = flying_state(RNG, [0.0, 0.0, 0.0])
    u = RNG.normal(0, 3, 12)  # massless legs: swinging them does not move the body
    dt = 1e-3 if backend == "reference" else 1e-4
    n = int(round(1.0 / dt))
    traj = model.simulate(x0, u, dt, n)
    t = n * dt
    expected = x0[S.POSITION] + x0[S.VELOCITY] * t + 0.5 * GRAVITY_MPS2 * t * t
    np.testing.assert_allclose(traj[-1, S.POSITION], expected, atol=1e-9)
    np.testing.assert_allclose(traj[-1, S.Q_LEGS], x0[S.Q_LEGS] + x0[S.QD_LEGS] * t + 0.5 * u * t * t, atol=1e-9)


def test_tumbling_body_conserves_angular_momentum_and_energy_and_stays_in_so3():
    husky = HuskyParams(inertia=[0.03, 0.05, 0.07])  # distinct moments (the default box has I_y = I_z)
    model = HROM(husky)
    x0 = flying_state(RNG, [2.0, 0.3, -5.0])  # near the unstable intermediate axis: strong tumbling
    x0[S.OMEGA] = [0.6, 6.0, 0.6]
    traj = model.simulate(x0, np.zeros(12), 1e-4, 20000)  # 2 s
    L0 = dyn.angular_momentum_world(x0, husky)
    E0 = dyn.rotational_kinetic_energy(x0, husky)
    omegas = traj[:, S.OMEGA]
    assert np.ptp(omegas[:, 1]) > 6.0  # it really tumbled (the intermediate axis flipped)
    worst_L = max(np.linalg.norm(dyn.angular_momentum_world(x, husky) - L0) for x in traj[::100])
    worst_E = max(abs(dyn.rotational_kinetic_energy(x, husky) - E0) for x in traj[::100])
    assert worst_L / np.linalg.norm(L0) < 1e-6
    assert worst_E / E0 < 1e-6
    assert max(orthonormality_error(x[S.ROTATION].reshape(3, 3)) for x in traj[::50]) < 1e-9
    assert np.linalg.det(traj[-1, S.ROTATION].reshape(3, 3)) == pytest.approx(1.0, abs=1e-9)


def test_torque_uses_body_frame_levers_and_rotated_forces():
    # one vertical force at a foot straight below the CoM gives no torque; at a hip offset it does
    husky = HuskyParams()
    x = HROM(husky).standing_state()
    u_g = np.zeros((4, 3))
    u_g[0] = [0.0, 0.0, 10.0]
    wdot = dyn.derivative_with_forces(x, np.zeros(12), u_g, husky)[S.OMEGA]
    lever = husky.hip_offsets[0] + [0.0, 0.0, -husky.leg_length]
    np.testing.assert_allclose(wdot, np.cross(lever, u_g[0]) / husky.inertia, atol=1e-14)


def test_min_stable_v_eps_matches_the_linearised_plant():
    # the stiffest eigenvalue of the full linearisation at a stand on one foot vs the one-foot bound
    husky = HuskyParams()
    ground = GroundParams(mu_s=0.6, model="regularised")
    model = HROM(husky, ground)
    W = husky.weight_N
    x = model.standing_state()
    x[S.LENGTH] = [husky.leg_length + W / ground.k_gz, 0.49, 0.49, 0.49]  # FR carries the weight
    h = 1e-8
    J = np.empty((42, 42))
    for j in range(42):
        e = np.zeros(S.STATE_SIZE)
        e[j] = h
        J[:, j] = (model.derivative(x + e) - model.derivative(x - e))[S.RIGID] / (2 * h)
    lam = np.abs(np.linalg.eigvals(J)).max()
    predicted = ground.mu_s * W / ground.v_eps * np.linalg.eigvalsh(dyn.foot_mobility(x, husky, 0)[:2, :2])[-1]
    assert lam == pytest.approx(predicted, rel=0.05)
