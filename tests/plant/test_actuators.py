"""plant/actuators.py and plant/actuators_fast.py: the actuator limits (docs/plant.md 2d).

The leg yields at its force limit (the axial force held there, the body sinking), joints stop at their ranges, the
input clipping is exact, limits off is today's plant bit for bit, and the reference equals the compiled twin with
every limit active.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant import actuators as act_model
from plant import integrate_fast
from plant import state as S
from plant.exceptions import InputError
from plant.hrom import HROM
from plant.params import ActuatorParams
from tests.support.gait_loops import switch_phases_if_due

DT = 1e-4
BACKENDS = ("reference", "fast")


def _airborne(hrom: HROM) -> np.ndarray:
    """A standing state lifted 0.2 m: no foot touches the ground (no yield)."""
    x = hrom.standing_state()
    x[S.POSITION.start + 2] += 0.2
    return x


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_leg_loaded_past_its_limit_yields_at_the_limit_and_the_body_sinks(backend):
    f_max = 8.0  # each foot carries ~ W / 4 = 10.5 N standing
    limited = HROM(actuators=ActuatorParams(leg_force_max_N=f_max), backend=backend)
    free = HROM(backend=backend)
    x0 = limited.standing_state(preload=True)
    assert np.all(free.leg_forces(x0) > f_max + 2.0)
    x, y = x0.copy(), x0.copy()
    u = np.zeros(S.INPUT_SIZE)  # the legs commanded to hold their rates
    for _ in range(200):
        x = limited.step(x, u, DT)
        y = free.step(y, u, DT)
        forces = limited.leg_forces(x)  # the public force function applies the yield rule at the post-step state
        assert np.all(limited.limits_hit & act_model.LIMIT_YIELD)
        np.testing.assert_allclose(forces, f_max, rtol=0.0, atol=1e-9)
    assert np.all(x[S.LENGTH_RATE] < -1e-3)  # the stored rate is the yield rate: the legs shorten
    assert np.all(x[S.LENGTH] < x0[S.LENGTH] - 1e-4) and np.array_equal(y[S.LENGTH_RATE], np.zeros(4))
    assert x[S.POSITION][2] < y[S.POSITION][2] - 1e-4  # the body sinks below the unlimited one
    np.testing.assert_allclose(limited.ground_forces(x)[:, 2].sum(), 4 * f_max, rtol=1e-6)  # legs vertical here


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_leg_whose_commanded_rate_keeps_it_below_the_limit_does_not_yield(backend):
    limited = HROM(actuators=ActuatorParams(leg_force_max_N=8.0), backend=backend)
    free = HROM(backend=backend)
    x = limited.standing_state(preload=True)
    x[S.LENGTH_RATE] = -0.05  # retracting fast enough: F_a < F_max at the leg's own rate
    assert np.all(free.leg_forces(x) < 8.0)
    nxt = limited.step(x, np.zeros(S.INPUT_SIZE), DT)
    assert not np.any(limited.limits_hit & act_model.LIMIT_YIELD)
    np.testing.assert_allclose(nxt, free.step(x, np.zeros(S.INPUT_SIZE), DT), rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_joint_driven_at_its_stop_stays_in_range_with_no_outward_rate(backend):
    act = ActuatorParams(leg_length_m=(0.45, 0.52), hip_sagittal_rad=(-0.1, 0.1))
    hrom = HROM(actuators=act, backend=backend)
    x = _airborne(hrom)
    u = np.zeros(S.INPUT_SIZE)
    u[S.GAMMA] = 40.0  # hips driven forward, legs driven longer
    u[S.LENGTH] = 30.0
    stopped = 0
    for _ in range(800):
        x = hrom.step(x, u, DT)
        assert np.all(x[S.LENGTH] <= 0.52) and np.all(x[S.GAMMA] <= 0.1)
        at_stop = x[S.LENGTH] == 0.52
        if at_stop.any():
            stopped += 1
            assert np.all(hrom.limits_hit[at_stop] & act_model.LIMIT_STOP)
            assert np.all(x[S.LENGTH_RATE][at_stop] == 0.0)
    assert stopped > 100 and np.all(x[S.GAMMA] == 0.1) and np.all(x[S.GAMMA_RATE] == 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_acceleration_and_rate_clipping_is_exact(backend):
    act = ActuatorParams(hip_accel_max_radps2=100.0, leg_accel_max_mps2=50.0, hip_rate_max_radps=0.3,
                         leg_rate_max_mps=0.2)
    hrom = HROM(actuators=act, backend=backend)
    x = _airborne(hrom)
    x[S.PHI_RATE] = 0.295
    u = np.full(S.INPUT_SIZE, 1e6)
    u[S.LENGTH] = -1e6
    nxt = hrom.step(x, u, DT)
    # phi: the rate bound (0.3 - 0.295) / dt = 50 rad/s^2 binds; gamma: the acceleration bound; r: -50 m/s^2
    np.testing.assert_allclose(nxt[S.PHI_RATE], 0.3, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(nxt[S.GAMMA_RATE], 100.0 * DT, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(nxt[S.LENGTH_RATE], -50.0 * DT, rtol=0.0, atol=1e-12)
    assert np.all(hrom.limits_hit & act_model.LIMIT_ACCEL) and np.all(hrom.limits_hit & act_model.LIMIT_RATE)
    for _ in range(100):  # held at the rate limit
        nxt = hrom.step(nxt, u, DT)
    np.testing.assert_allclose(nxt[S.QD_LEGS], [0.3] * 8 + [-0.2] * 4, rtol=0.0, atol=1e-12)


def test_clip_input_against_its_definition():
    act = ActuatorParams(hip_accel_max_radps2=100.0, leg_accel_max_mps2=50.0, hip_rate_max_radps=0.3,
                         leg_rate_max_mps=0.2)
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = np.zeros(S.STATE_SIZE)
        x[S.QD_LEGS] = rng.uniform(-0.35, 0.35, 12)
        u_L = rng.normal(0.0, 200.0, 12)
        u, bits = act_model.clip_input(x, u_L, act, DT)
        accel = np.repeat([100.0, 100.0, 50.0], 4)
        rate = np.repeat([0.3, 0.3, 0.2], 4)
        expect = np.clip(np.clip(u_L, -accel, accel), (-rate - x[S.QD_LEGS]) / DT, (rate - x[S.QD_LEGS]) / DT)
        assert np.array_equal(u, expect)
        expect_bits = np.zeros(4, dtype=int)
        for j in range(12):
            expect_bits[j % 4] |= (8 if abs(u_L[j]) > accel[j] else 0) | (4 if u[j] != np.clip(u_L[j], -accel[j],
                                                                                               accel[j]) else 0)
        assert np.array_equal(bits, expect_bits)


@pytest.mark.parametrize("backend", BACKENDS)
def test_limits_off_is_todays_plant_bit_for_bit(backend):
    free, off = HROM(backend=backend), HROM(actuators=ActuatorParams(), backend=backend)
    assert not ActuatorParams().enabled
    rng = np.random.default_rng(1)
    x = y = free.standing_state(preload=True)
    for _ in range(50):
        u = rng.normal(0.0, 20.0, S.INPUT_SIZE)
        x, y = free.step(x, u, DT), off.step(y, u, DT)
        assert np.array_equal(x, y) and np.array_equal(free.ground_forces(x), off.ground_forces(y))
    assert np.array_equal(off.limits_hit, np.zeros(4))


def test_reference_equals_compiled_with_every_limit_active():
    act = ActuatorParams(leg_force_max_N=9.0, leg_length_m=(0.5005, 0.5016), hip_frontal_rad=(-0.002, 0.002),
                         hip_rate_max_radps=0.2, leg_rate_max_mps=0.05, hip_accel_max_radps2=60.0,
                         leg_accel_max_mps2=40.0)
    ref, fast = HROM(actuators=act, backend="reference"), HROM(actuators=act)
    rng = np.random.default_rng(0)
    x = y = fast.standing_state(preload=True)
    seen, flickers = 0, 0
    for _ in range(300):
        u = rng.normal(0.0, 40.0, S.INPUT_SIZE)
        x, y = ref.step(x, u, DT), fast.step(y, u, DT)
        np.testing.assert_allclose(y, x, rtol=0.0, atol=1e-11)
        differ = ref.limits_hit ^ fast.limits_hit
        # the stop, rate and acceleration bits agree; the yield bit may differ by rounding for a leg held at the
        # limit (its stored yield rate gives F_a = F_max to rounding, so "F_a > F_max" is a coin toss there)
        assert not np.any(differ & ~act_model.LIMIT_YIELD)
        flickers += int(np.count_nonzero(differ))
        seen |= int(np.bitwise_or.reduce(fast.limits_hit))
    assert flickers < 30
    np.testing.assert_allclose(fast.ground_forces(y), ref.ground_forces(x), rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(fast.derivative(y), ref.derivative(x), rtol=0.0, atol=1e-8)
    assert seen == 1 | 2 | 4 | 8  # yield, stops, rate and acceleration limits all acted


@pytest.mark.parametrize("kwargs, field", [
    ({"leg_force_max_N": 0.0}, "ActuatorParams.leg_force_max_N"),
    ({"leg_force_max_N": math.nan}, "ActuatorParams.leg_force_max_N"),
    ({"hip_rate_max_radps": -1.0}, "ActuatorParams.hip_rate_max_radps"),
    ({"leg_accel_max_mps2": True}, "ActuatorParams.leg_accel_max_mps2"),
    ({"leg_length_m": (0.6, 0.3)}, "ActuatorParams.leg_length_m"),
    ({"hip_frontal_rad": (0.1, 0.1)}, "ActuatorParams.hip_frontal_rad"),
    ({"hip_sagittal_rad": "ab"}, "ActuatorParams.hip_sagittal_rad"),
    ({"hip_sagittal_rad": (0.0, math.nan)}, "ActuatorParams.hip_sagittal_rad"),
    ({"leg_length_m": (0.1, 0.2, 0.3)}, "ActuatorParams.leg_length_m"),
])
def test_bad_actuator_params_name_the_field(kwargs, field):
    with pytest.raises(InputError) as info:
        ActuatorParams(**kwargs)
    assert info.value.field == field


def test_the_profile_is_valid_and_hrom_refuses_a_non_params_actuators():
    profile = ActuatorParams.husky_profile()
    assert profile.enabled and profile.leg_force_max_N == 58.0
    with pytest.raises(InputError):
        HROM(actuators={"leg_force_max_N": 10.0})


@pytest.mark.parametrize("backend", BACKENDS)
def test_without_ground_damping_the_rate_cannot_hold_the_force_and_the_leg_keeps_its_rate(backend):
    from plant.params import GroundParams

    ground = GroundParams(k_dz=0.0, d_t=0.0)
    hrom = HROM(ground=ground, actuators=ActuatorParams(leg_force_max_N=8.0), backend=backend)
    x = hrom.standing_state(preload=True)
    nxt = hrom.step(x, np.zeros(S.INPUT_SIZE), DT)
    np.testing.assert_allclose(nxt, HROM(ground=ground, backend=backend).step(x, np.zeros(S.INPUT_SIZE), DT),
                               rtol=0.0, atol=1e-12)


def test_the_compiled_closed_loop_with_limits_equals_the_reference_loop():
    """60 ms of the gait (standing, a switch, 40 ms of trot) with limits acting: NumPy controller + reference HROM
    with limits against ``plant.gait_fast.advance_limited`` on the packed limits."""
    from plant import gait, params_fast
    from plant import gait_fast as gf
    from plant.params import GroundParams, HuskyParams

    act = ActuatorParams(leg_force_max_N=14.0, leg_length_m=(0.4995, 0.5017), hip_rate_max_radps=0.05,
                         leg_accel_max_mps2=30.0)
    husky, ground = HuskyParams(), GroundParams(mu_s=0.6)
    body, gnd = params_fast.pack_params(husky, ground, act)
    params = gait.GaitParams()
    prm = params.pack()
    ref_plant = HROM(husky, ground, backend="reference", actuators=act)
    x_ref = ref_plant.standing_state(0.5, preload=True)
    x_fast = x_ref.copy()
    cs_ref, cs_fast = gait.new_controller_memory(), gait.new_controller_memory()
    sched = gait.TrotSchedule(0.25, 0.02, 2)
    K = np.hstack([np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])])
    work, u = np.empty((integrate_fast.WORK_ROWS, S.STATE_SIZE)), np.empty(12)
    dt, phase, seen_ref = 1e-4, None, 0
    for i in range(600):
        t = i * dt
        p = phase = switch_phases_if_due(sched, phase, t, x_ref, cs_ref, x_fast, cs_fast, husky, params, body, prm)
        target = np.r_[0.0, 0.0, 0.5, (0.5 if p >= 0 else 0.0), 0.0, 0.0]
        u_ref = gait.controller_step(x_ref, cs_ref, K @ (target - x_ref[33:39]), t, dt, husky.hip_offsets, params)
        x_ref = ref_plant.step(x_ref, u_ref, dt)
        seen_ref |= int(np.bitwise_or.reduce(ref_plant.limits_hit))
        gf.advance_limited(x_fast, cs_fast, K @ (target - x_fast[33:39]), t, dt, 1, body, gnd, prm, work, u)
    np.testing.assert_allclose(x_fast, x_ref, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(cs_fast, cs_ref, rtol=1e-7, atol=1e-9)
    seen_fast = int(np.bitwise_or.reduce(body[params_fast.B_LIMITS:params_fast.B_LIMITS + 4].astype(np.int64)))
    assert seen_fast == seen_ref and seen_ref & 1 and seen_ref & 2 and seen_ref & 4 and seen_ref & 8
