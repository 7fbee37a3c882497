"""The numba fast path against the NumPy reference, input validation, and a timing ratio."""

from __future__ import annotations

import time

import numpy as np
import pytest

from plant import HROM, GroundParams, HuskyParams, InputError, ShapeError, UnknownNameError
from plant import fast
from plant import state as S

from test_kinematics import random_rotation

RNG = np.random.default_rng(99)
HUSKY = HuskyParams(inertia=[0.03, 0.06, 0.07])
GROUND = GroundParams(mu_s=0.5)
REF = HROM(HUSKY, GROUND, backend="reference")
FAST = HROM(HUSKY, GROUND, backend="fast")


def contact_state(rng) -> np.ndarray:
    """Random state near a stand: some feet in contact, slipping or not, some in the air."""
    x = REF.standing_state(0.48)
    x[S.PHI] = rng.normal(0, 0.15, 4)
    x[S.GAMMA] = rng.normal(0, 0.2, 4)
    x[S.LENGTH] = 0.48 + rng.normal(0, 0.01, 4)
    x[S.QD_LEGS] = rng.normal(0, 0.5, 12)
    tilt = random_rotation(rng)
    small = np.eye(3) + 0.05 * (tilt - tilt.T)
    U, _, Vt = np.linalg.svd(small)
    x[S.ROTATION] = (U @ Vt).ravel()
    x[S.VELOCITY] = rng.normal(0, [0.3, 0.3, 0.1])
    x[S.OMEGA] = rng.normal(0, 0.5, 3)
    x[S.POSITION.start + 2] = 0.48 * rng.uniform(0.95, 1.0)
    return x


def close(a, b, tol=1e-12):
    scale = np.maximum(1.0, np.abs(b))
    assert np.all(np.abs(a - b) <= tol * scale), np.max(np.abs(a - b) / scale)


def test_random_states_cover_contact_and_flight():
    n_contact = [int((REF.ground_forces(contact_state(RNG))[:, 2] > 0).sum()) for _ in range(50)]
    assert min(n_contact) < 4 and max(n_contact) >= 3 and sum(n_contact) > 50


@pytest.mark.parametrize("seed", range(40))
def test_fast_matches_reference(seed):
    rng = np.random.default_rng(seed)
    x = contact_state(rng)
    u = rng.normal(0, 5, 12)
    close(FAST.foot_positions(x), REF.foot_positions(x))
    close(FAST.foot_velocities(x), REF.foot_velocities(x))
    close(FAST.ground_forces(x), REF.ground_forces(x))
    close(FAST.derivative(x, u), REF.derivative(x, u))
    close(FAST.step(x, u, 1e-4), REF.step(x, u, 1e-4))
    close(FAST.step(x, u, 2e-3), REF.step(x, u, 2e-3))


def test_fast_matches_reference_over_a_trajectory():
    x = contact_state(np.random.default_rng(5))
    u = np.zeros(12)
    xr, xf = x.copy(), x.copy()
    for _ in range(200):
        xr = REF.step(xr, u, 1e-4)
        xf = FAST.step(xf, u, 1e-4)
    close(xf, xr, 1e-10)  # rounding differences can grow slowly through the stiff contact


def test_step_into_may_write_in_place_and_matches_step():
    x = contact_state(RNG)
    u = RNG.normal(0, 1, 12)
    expected = FAST.step(x, u, 1e-4)
    buf = x.copy()
    FAST.step_into(buf, u, 1e-4, buf)
    np.testing.assert_array_equal(buf, expected)
    ref_buf = x.copy()
    REF.step_into(ref_buf, u, 1e-4, ref_buf)
    close(ref_buf, expected)


def test_kernels_callable_with_packed_params():
    body, ground = fast.pack_params(HUSKY, GROUND)
    x = contact_state(RNG)
    out = np.empty(42)
    fast.derivative_into(x, np.zeros(12), body, ground, out)
    close(out, REF.derivative(x))
    work = np.empty((5, 42))
    fast.rk4_step_into(x, np.zeros(12), 1e-4, body, ground, work, out)
    close(out, REF.step(x, None, 1e-4))


@pytest.mark.parametrize("model", [FAST, REF], ids=["fast", "reference"])
class TestValidation:
    def test_wrong_shapes(self, model):
        x = model.standing_state()
        with pytest.raises(ShapeError, match="x"):
            model.step(x[:41], None, 1e-4)
        with pytest.raises(ShapeError, match="u_L"):
            model.step(x, np.zeros(11), 1e-4)
        with pytest.raises(ShapeError, match="x"):
            model.derivative(x.reshape(6, 7))

    def test_non_finite_entries_are_named(self, model):
        x = model.standing_state()
        bad = x.copy()
        bad[37] = np.nan
        with pytest.raises(InputError, match=r"x\[37\]"):
            model.step(bad, None, 1e-4)
        with pytest.raises(InputError, match=r"u_L\[3\]"):
            model.step(x, [0, 0, 0, np.inf] + [0] * 8, 1e-4)
        with pytest.raises(InputError, match=r"x\[37\]"):
            model.ground_forces(bad)

    @pytest.mark.parametrize("dt", [0.0, -1e-4, np.nan, np.inf, "a", None])
    def test_bad_dt(self, model, dt):
        with pytest.raises(InputError, match="dt"):
            model.step(model.standing_state(), None, dt)

    def test_lists_and_ints_are_accepted(self, model):
        x = model.standing_state()
        np.testing.assert_array_equal(model.step(list(x), [0] * 12, 1), model.step(x, np.zeros(12), 1.0))

    def test_bad_standing_height(self, model):
        with pytest.raises(InputError, match="height"):
            model.standing_state(-0.1)


def test_bad_constructor_arguments():
    with pytest.raises(UnknownNameError, match="fast, reference"):
        HROM(backend="gpu")
    with pytest.raises(InputError, match="husky"):
        HROM(husky=GroundParams())
    with pytest.raises(InputError, match="ground"):
        HROM(ground=HuskyParams())


def _median_step_ns(model, x, u, n):
    times = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter_ns()
        model.step(x, u, 1e-4)
        times[k] = time.perf_counter_ns() - t0
    return float(np.median(times))


def test_fast_step_is_much_faster_than_reference():
    x = contact_state(RNG)
    u = np.zeros(12)
    FAST.step(x, u, 1e-4)
    ratio = _median_step_ns(REF, x, u, 100) / _median_step_ns(FAST, x, u, 2000)
    assert ratio > 20.0  # measured ~200x on the dev machine (2 cores, under load)


@pytest.mark.slow
def test_fast_step_meets_the_5_us_median_budget():
    x = contact_state(RNG)
    u = np.zeros(12)
    FAST.step(x, u, 1e-4)
    best = min(_median_step_ns(FAST, x, u, 20000) for _ in range(5))
    assert best < 5000.0


def test_kernels_are_callable_from_other_compiled_code():
    from numba import njit

    @njit
    def run(x, u, dt, body, ground, n):
        work = np.empty((5, 42))
        forces = np.empty((4, 3))
        for _ in range(n):
            fast.rk4_step_into(x, u, dt, body, ground, work, x)
        fast.ground_forces(x, body, ground, forces)
        return forces

    body, ground = fast.pack_params(HUSKY, GROUND)
    x0 = contact_state(np.random.default_rng(1))
    x = x0.copy()
    forces = run(x, np.zeros(12), 1e-4, body, ground, 20)
    expected = REF.simulate(x0, None, 1e-4, 20)[-1]
    close(x, expected, 1e-10)
    close(forces, REF.ground_forces(expected), 1e-9)


def test_read_only_and_strided_inputs_work():
    x = contact_state(RNG)
    expected = FAST.step(x, None, 1e-4)
    ro = x.copy()
    ro.setflags(write=False)
    np.testing.assert_array_equal(FAST.step(ro, None, 1e-4), expected)
    strided = np.empty((42, 2))
    strided[:, 0] = x
    np.testing.assert_array_equal(FAST.step(strided[:, 0], None, 1e-4), expected)


def test_max_stable_dt_is_consistent_with_the_v_eps_bound():
    from plant.dynamics import min_stable_v_eps

    model = HROM(ground=GroundParams(mu_s=0.6))
    dt = model.max_stable_dt()
    x = model.standing_state()
    assert min_stable_v_eps(x, model.husky, 0.6, model.husky.weight_N, dt) == pytest.approx(model.ground.v_eps)
    assert 1.2e-4 < dt < 1.6e-4  # the default v_eps leaves a margin at dt = 1e-4 s for mu_s = 0.6
    assert model.max_stable_dt(load_N=model.husky.weight_N / 2) == pytest.approx(2 * dt)
    with pytest.raises(InputError, match="load_N"):
        model.max_stable_dt(load_N=0.0)
