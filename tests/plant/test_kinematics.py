"""Leg and foot kinematics: forward formula, inverse kinematics, Jacobian (reference and numba)."""

from __future__ import annotations

import numpy as np
import pytest

from plant import HROM, HuskyParams, InputError, ShapeError, kinematics_fast
from plant import kinematics as kin
from plant import state as S
from tests.support.states import random_joints, random_state

RNG = np.random.default_rng(20261212)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def test_leg_vector_matches_the_design_formula():
    for _ in range(50):
        phi, gamma, r = RNG.uniform(-3, 3), RNG.uniform(-3, 3), RNG.uniform(0.01, 2)
        expected = rot_x(phi) @ rot_y(gamma) @ np.array([0.0, 0.0, -r])
        np.testing.assert_allclose(kin.leg_vector(phi, gamma, r), expected, atol=1e-14)


def test_foot_positions_match_the_design_formula():
    husky = HuskyParams()
    model = HROM(husky, backend="reference")
    for _ in range(20):
        x = random_state(RNG)
        R = x[S.ROTATION].reshape(3, 3)
        feet = model.foot_positions(x)
        for i in range(4):
            l_f = rot_x(x[i]) @ rot_y(x[4 + i]) @ np.array([0.0, 0.0, -x[8 + i]])
            expected = x[S.POSITION] + R @ (husky.hip_offsets[i] + l_f)
            np.testing.assert_allclose(feet[i], expected, atol=1e-14)


def test_foot_velocities_are_the_time_derivative_of_foot_positions():
    model = HROM(backend="reference")
    for _ in range(10):
        x = random_state(RNG)
        xdot = model.derivative(x + 0.0, np.zeros(12))
        h = 1e-6
        fd = (kin.foot_positions(x + h * xdot, model.husky) - kin.foot_positions(x - h * xdot, model.husky)) / (2 * h)
        # x + h xdot leaves SO(3) by O(h^2): harmless for a central difference
        np.testing.assert_allclose(model.foot_velocities(x), fd, atol=1e-7)


def test_ik_inverts_forward_kinematics_positions_and_rates():
    phi, gamma, r = random_joints(RNG, 200)
    rates = RNG.normal(0, 3, (3, 200))
    l_f = kin.leg_vector(phi, gamma, r)
    l_rate = kin.leg_velocity(phi, gamma, r, *rates)
    p2, g2, r2, pd2, gd2, rd2 = kin.leg_ik_rates(l_f, l_rate)
    np.testing.assert_allclose(p2, phi, atol=1e-10)
    np.testing.assert_allclose(g2, gamma, atol=1e-10)
    np.testing.assert_allclose(r2, r, atol=1e-10)
    np.testing.assert_allclose(np.stack([pd2, gd2, rd2]), rates, atol=1e-10)


def test_ik_of_all_legs_round_trips_through_the_state_layout():
    model = HROM(backend="reference")
    x = random_state(RNG)
    q, qd = model.leg_ik(model.feet_body(x), kin.foot_velocities_body(x))
    np.testing.assert_allclose(q, x[S.Q_LEGS], atol=1e-10)
    np.testing.assert_allclose(qd, x[S.QD_LEGS], atol=1e-10)


def test_leg_jacobian_matches_finite_differences_and_has_orthogonal_columns():
    phi, gamma, r = 0.3, -0.7, 0.45
    J = kin.leg_jacobian(phi, gamma, r)
    h = 1e-6
    for k, e in enumerate(np.eye(3)):
        fd = (kin.leg_vector(phi + h * e[0], gamma + h * e[1], r + h * e[2])
              - kin.leg_vector(phi - h * e[0], gamma - h * e[1], r - h * e[2])) / (2 * h)
        np.testing.assert_allclose(J[:, k], fd, atol=1e-9)
    gram = J.T @ J
    np.testing.assert_allclose(gram, np.diag([(r * np.cos(gamma)) ** 2, r * r, 1.0]), atol=1e-14)


def test_jacobian_rate_term_matches_second_derivative_along_a_trajectory():
    q0 = np.array([0.2, -0.4, 0.5])
    qd = np.array([1.3, -0.8, 0.6])
    qdd = np.array([-2.0, 0.7, 1.5])
    traj = lambda t: q0 + qd * t + 0.5 * qdd * t * t  # noqa: E731
    h = 1e-4
    accel_fd = (kin.leg_vector(*traj(h)) - 2 * kin.leg_vector(*traj(0.0)) + kin.leg_vector(*traj(-h))) / h**2
    accel = kin.leg_jacobian(*q0) @ qdd + kin.leg_jacobian_rate_term(*q0, *qd)
    np.testing.assert_allclose(accel, accel_fd, atol=1e-6)
    # and the inverse: the joint accelerations that realise that foot acceleration
    l_f, l_rate = kin.leg_vector(*q0), kin.leg_velocity(*q0, *qd)
    np.testing.assert_allclose(kin.leg_ik_accelerations(l_f, l_rate, accel), qdd, atol=1e-10)


def test_fast_leg_kernels_match_the_reference():
    J = np.empty((3, 3))
    v = np.empty(3)
    six = np.empty(6)
    for _ in range(50):
        q = np.array([RNG.uniform(-1.2, 1.2), RNG.uniform(-1.2, 1.2), RNG.uniform(0.1, 0.9)])
        qd = RNG.normal(0, 2, 3)
        kinematics_fast.leg_vector(*q, v)
        np.testing.assert_allclose(v, kin.leg_vector(*q), atol=1e-15)
        kinematics_fast.leg_jacobian(*q, J)
        np.testing.assert_allclose(J, kin.leg_jacobian(*q), atol=1e-15)
        kinematics_fast.leg_jacobian_rate_term(*q, *qd, v)
        np.testing.assert_allclose(v, kin.leg_jacobian_rate_term(*q, *qd), atol=1e-12)
        l_f, l_rate = kin.leg_vector(*q), kin.leg_velocity(*q, *qd)
        np.testing.assert_allclose(kinematics_fast.leg_ik(*l_f), q, atol=1e-12)
        kinematics_fast.leg_ik_rates(l_f, l_rate, six)
        np.testing.assert_allclose(six, np.concatenate([q, qd]), atol=1e-10)
        accel = RNG.normal(0, 1, 3)
        kinematics_fast.leg_ik_accelerations(l_f, l_rate, accel, v)
        np.testing.assert_allclose(v, kin.leg_ik_accelerations(l_f, l_rate, accel), atol=1e-10)


@pytest.mark.parametrize("bad", [[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
def test_ik_rejects_degenerate_feet(bad):
    with pytest.raises(InputError, match="l_f"):
        kin.leg_ik(bad)


def test_ik_rejects_bad_shapes_and_nan():
    model = HROM(backend="reference")
    with pytest.raises(ShapeError, match="feet_body"):
        model.leg_ik(np.zeros((3, 3)))
    with pytest.raises(InputError, match="l_f"):
        kin.leg_ik([np.nan, 0.0, -0.5])
    with pytest.raises(ShapeError):
        kin.leg_ik([1.0, 2.0])


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_angle = st.floats(-3.0, 3.0)
_sagittal = st.floats(-1.5, 1.5)
_length = st.floats(1e-3, 2.0)
_rate = st.floats(-50.0, 50.0)


@settings(max_examples=300, deadline=None)
@given(_angle, _sagittal, _length, _rate, _rate, _rate)
def test_ik_round_trip_property(phi, gamma, r, pd, gd, rd):
    l_f = kin.leg_vector(phi, gamma, r)
    l_rate = kin.leg_velocity(phi, gamma, r, pd, gd, rd)
    p2, g2, r2, pd2, gd2, rd2 = kin.leg_ik_rates(l_f, l_rate)
    # forward kinematics of the IK solution reproduces the foot (the angles may differ by 2 pi)
    np.testing.assert_allclose(kin.leg_vector(p2, g2, r2), l_f, atol=1e-12)
    np.testing.assert_allclose(kin.leg_velocity(p2, g2, r2, pd2, gd2, rd2), l_rate, atol=1e-9)
    assert abs(np.angle(np.exp(1j * (p2 - phi)))) < 1e-9
    assert abs(g2 - gamma) < 1e-9 and abs(r2 - r) < 1e-12
