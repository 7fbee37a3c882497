"""The numba fast path against the NumPy reference, input validation, and a timing ratio."""

from __future__ import annotations

import time

import numpy as np
import pytest

from plant import (
    HROM,
    GroundParams,
    HuskyParams,
    InputError,
    ShapeError,
    UnknownNameError,
    dynamics_fast,
    integrate_fast,
    params_fast,
)
from plant import state as S
from tests.support.states import random_rotation

RNG = np.random.default_rng(99)
HUSKY = HuskyParams(inertia=[0.03, 0.06, 0.07])
GROUND = GroundParams(mu_s=0.5)
REF = HROM(HUSKY, GROUND, backend="reference")
FAST = HROM(HUSKY, GROUND, backend="fast")
GROUND_REG = GroundParams(mu_s=0.5, model="regularised")
PAIRS = {  # both friction laws, fast and reference
    "stick_slip": (FAST, REF),
    "regularised": (HROM(HUSKY, GROUND_REG, backend="fast"), HROM(HUSKY, GROUND_REG, backend="reference")),
}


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
    # anchors near the feet: within the elastic limit (~6e-4 m here) for some feet/axes, beyond it for others
    x = REF.with_contact_at_feet(x)
    x[S.ANCHORS] += rng.normal(0, 6e-4, 8)
    x[S.SLID] = rng.uniform(0, 0.01, 4)
    return x


def test_random_states_cover_sticking_and_sliding_feet():
    sliding = np.array([REF.sliding_feet(contact_state(np.random.default_rng(s))) for s in range(40)])
    in_contact = np.array([REF.ground_forces(contact_state(np.random.default_rng(s)))[:, 2] > 0 for s in range(40)])
    assert sliding.sum() > 10 and (in_contact & ~sliding).sum() > 10


def close(a, b, tol=1e-12):
    scale = np.maximum(1.0, np.abs(b))
    assert np.all(np.abs(a - b) <= tol * scale), np.max(np.abs(a - b) / scale)


def test_random_states_cover_contact_and_flight():
    n_contact = [int((REF.ground_forces(contact_state(RNG))[:, 2] > 0).sum()) for _ in range(50)]
    assert min(n_contact) < 4 and max(n_contact) >= 3 and sum(n_contact) > 50


@pytest.mark.parametrize("law", sorted(PAIRS))
@pytest.mark.parametrize("seed", range(40))
def test_fast_matches_reference(seed, law):
    FAST, REF = PAIRS[law]
    rng = np.random.default_rng(seed)
    x = contact_state(rng)
    u = rng.normal(0, 5, 12)
    np.testing.assert_array_equal(FAST.sliding_feet(x), REF.sliding_feet(x))
    close(FAST.foot_positions(x), REF.foot_positions(x))
    close(FAST.foot_velocities(x), REF.foot_velocities(x))
    close(FAST.ground_forces(x), REF.ground_forces(x))
    close(FAST.derivative(x, u), REF.derivative(x, u))
    close(FAST.step(x, u, 1e-4), REF.step(x, u, 1e-4))
    close(FAST.step(x, u, 2e-3), REF.step(x, u, 2e-3))


@pytest.mark.parametrize("law", sorted(PAIRS))
def test_fast_matches_reference_over_a_trajectory(law):
    FAST, REF = PAIRS[law]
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
    body, ground = params_fast.pack_params(HUSKY, GROUND)
    x = contact_state(RNG)
    out = np.empty(S.STATE_SIZE)
    dynamics_fast.derivative_into(x, np.zeros(12), body, ground, out)
    close(out, REF.derivative(x))
    assert np.all(out[S.CONTACT] == 0.0)
    work = np.empty((integrate_fast.WORK_ROWS, S.STATE_SIZE))
    integrate_fast.rk4_step_into(x, np.zeros(12), 1e-4, body, ground, work, out)
    close(out, REF.step(x, None, 1e-4))


@pytest.mark.parametrize("model", [FAST, REF], ids=["fast", "reference"])
class TestValidation:
    def test_wrong_shapes(self, model):
        x = model.standing_state()
        with pytest.raises(ShapeError, match="x"):
            model.step(x[:41], None, 1e-4)
        with pytest.raises(ShapeError, match="x"):
            model.step(x[:S.RIGID_STATE_SIZE], None, 1e-4)  # the paper's 42 entries without the contact state
        with pytest.raises(ShapeError, match="u_L"):
            model.step(x, np.zeros(11), 1e-4)
        with pytest.raises(ShapeError, match="x"):
            model.derivative(x.reshape(6, 9))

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
        work = np.empty((integrate_fast.WORK_ROWS, S.STATE_SIZE))
        forces = np.empty((4, 3))
        for _ in range(n):
            integrate_fast.rk4_step_into(x, u, dt, body, ground, work, x)
        dynamics_fast.ground_forces(x, body, ground, forces)
        return forces

    body, ground = params_fast.pack_params(HUSKY, GROUND)
    x0 = contact_state(np.random.default_rng(1))
    x = x0.copy()
    forces = run(x, np.zeros(12), 1e-4, body, ground, 20)
    expected = REF.simulate(x0, None, 1e-4, 20)[-1]
    close(x, expected, 1e-10)
    close(forces, REF.ground_forces(expected), 1e-9)


@pytest.mark.slow  # compiles another signature set / a whole reproduce: ~10-20 s cold
def test_read_only_and_strided_inputs_work():
    x = contact_state(RNG)
    expected = FAST.step(x, None, 1e-4)
    ro = x.copy()
    ro.setflags(write=False)
    np.testing.assert_array_equal(FAST.step(ro, None, 1e-4), expected)
    strided = np.empty((S.STATE_SIZE, 2))
    strided[:, 0] = x
    np.testing.assert_array_equal(FAST.step(strided[:, 0], None, 1e-4), expected)


def test_max_stable_dt_is_consistent_with_the_v_eps_bound():
    from plant.dynamics import min_stable_v_eps

    model = HROM(ground=GroundParams(mu_s=0.6, model="regularised"))
    dt = model.max_stable_dt()
    x = model.standing_state()
    assert min_stable_v_eps(x, model.husky, 0.6, model.husky.weight_N, dt) == pytest.approx(model.ground.v_eps)
    assert 1.2e-4 < dt < 1.6e-4  # the default v_eps leaves a margin at dt = 1e-4 s for mu_s = 0.6
    assert model.max_stable_dt(load_N=model.husky.weight_N / 2) == pytest.approx(2 * dt)
    with pytest.raises(InputError, match="load_N"):
        model.max_stable_dt(load_N=0.0)


def test_stick_slip_max_stable_dt_matches_simulated_stability():
    """The stick-mode bound: RK4 just below it damps a perturbation of a standing body; just above it grows."""
    ground = GroundParams(mu_s=0.6, k_t=8e5)
    model = HROM(ground=ground)
    dt_max = model.max_stable_dt()
    assert 1.3e-4 < dt_max < 1.7e-4  # 8e5 N/m, critical damping: about 1.5e-4 s
    assert model.max_stable_dt(load_N=1.0) == dt_max  # a spring's stiffness does not depend on the load
    x0 = model.standing_state(preload=True)
    x0[S.VELOCITY] = [1e-4, 1e-4, 0.0]
    x0[S.OMEGA] = [1e-3, 1e-3, 1e-3]
    for factor, grows in ((0.9, False), (1.05, True), (1.2, True)):
        x = x0.copy()
        for _ in range(400):
            x = model.step(x, None, factor * dt_max)
        # below the bound the perturbation decays; above it grows until the friction cap bounds it
        rate = np.abs(x[S.VELOCITY.start:S.OMEGA.stop]).max()
        assert (rate > 3e-3) == grows and (rate < 1e-3) != grows, (factor, rate)
    assert HROM().max_stable_dt() > 4e-4  # the default k_t = 8e4 N/m leaves a factor > 4 at dt = 1e-4 s
