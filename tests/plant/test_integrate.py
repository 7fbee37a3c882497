"""RK4 step and SO(3) re-orthonormalisation."""

from __future__ import annotations

import numpy as np
import pytest

from plant import HROM, HuskyParams
from plant import integrate as integ
from plant import state as S
from tests.support.states import flying_state, random_rotation

RNG = np.random.default_rng(11)


def test_rk4_is_fourth_order_on_a_linear_system():
    A = np.array([[0.0, 1.0], [-4.0, -0.3]])
    x0 = np.array([1.0, 0.0])
    w, V = np.linalg.eig(A)
    exact = (V @ np.diag(np.exp(w * 1.0)) @ np.linalg.solve(V, x0)).real
    errors = []
    for n in (20, 40, 80):
        x = x0.copy()
        for _ in range(n):
            x = integ.rk4(lambda z: A @ z, x, 1.0 / n)
        errors.append(np.linalg.norm(x - exact))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 16.0, rtol=0.1)


def test_orthonormalise_squares_the_error_and_matches_the_polar_factor():
    R = random_rotation(RNG)
    E = RNG.normal(size=(3, 3))
    for eps in (1e-4, 1e-6):
        P = R + eps * E
        Q = integ.orthonormalise(P)
        assert integ.orthonormality_error(P) > 0.1 * eps
        assert integ.orthonormality_error(Q) < 10 * eps**2 + 1e-15
        np.testing.assert_allclose(Q, integ.polar_factor(P), atol=10 * eps**2 + 1e-15)


def test_step_reorthonormalises_a_drifted_rotation():
    model = HROM(backend="reference")
    x = flying_state(RNG, [1.0, -2.0, 3.0])
    x[S.ROTATION] = (x[S.ROTATION].reshape(3, 3) * (1 + 1e-7)).ravel()  # scaled off SO(3)
    for backend in ("reference", "fast"):
        nxt = HROM(backend=backend).step(x, None, 1e-4)
        assert integ.orthonormality_error(nxt[S.ROTATION].reshape(3, 3)) < 1e-13
    del model


def test_rotation_stays_in_so3_over_a_long_spin():
    model = HROM(HuskyParams(inertia=[0.03, 0.05, 0.07]))
    x = flying_state(RNG, [8.0, -11.0, 20.0])
    traj = model.simulate(x, None, 1e-4, 30000)
    errs = [integ.orthonormality_error(row[S.ROTATION].reshape(3, 3)) for row in traj[::300]]
    assert max(errs) < 1e-9


@pytest.mark.parametrize("dt", [4e-3, 2e-3])
def test_step_halving_converges_at_fourth_order_on_the_full_plant(dt):
    # tumbling body in flight with moving legs, 0.2 s: error vs a fine reference drops ~16x per halving
    model = HROM()
    x0 = flying_state(np.random.default_rng(3), [3.0, -4.0, 5.0])
    u = np.random.default_rng(4).normal(0, 2, 12)
    T = 0.2
    fine = model.simulate(x0, u, T / 3200, 3200)[-1]
    # the rigid-body part only: the anchors of feet in the air sit at the contact point predicted one step ahead
    err = lambda h: np.abs(model.simulate(x0, u, h, int(round(T / h)))[-1, S.RIGID] - fine[S.RIGID]).max()  # noqa: E731
    ratio = err(dt) / err(dt / 2)
    assert 10.0 < ratio < 22.0
