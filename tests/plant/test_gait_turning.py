"""The trot controller's turning terms (issue 21; docs/gait.md "Paths and heading"): the placement law and the
attitude reference's yaw, each on and off, and the compiled twin equal to the readable reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant import gait, params_fast
from plant import gait_fast as gf
from plant.params import GroundParams, HuskyParams
from tests.support.states import gait_state, rotation_z

T0, T1 = 0.5, 0.75
STEER = (0.3, 0.4, T0)  # the heading reference at the phase start [rad], its rate [rad/s], the phase start [s]



def _cs(steer=STEER):
    cs = gait.new_controller_memory()
    cs[gf.C_HEADING], cs[gf.C_YAW_RATE], cs[gf.C_T0], cs[gf.C_T1] = steer[0], steer[1], steer[2], T1
    cs[gf.C_VREF] = 0.3
    return cs


def test_placement_off_keeps_todays_yaw():
    x = gait_state(rotation=rotation_z(0.2))
    params = gait.GaitParams(heading_placement=False)
    assert gait.touchdown_yaw(x, STEER, params, 0.6, T1) == pytest.approx(0.2)


def test_placement_rotates_the_hip_by_the_turn_during_the_swing_and_half_the_stance():
    """Zero heading error: the hip offset turns by ``omega (t_end - t + T / 2)`` (Raibert's neutral point for
    rotation); with the reference yaw rate (open loop) and the gain 0 the heading error is ignored."""
    x = gait_state(rotation=rotation_z(0.2))
    params = gait.GaitParams(placement_velocity_feedback=False, heading_gain=0.0)
    assert gait.touchdown_yaw(x, STEER, params, 0.6, T1) == pytest.approx(0.2 + 0.4 * (0.15 + 0.125))
    wanted = 0.3 + 0.4 * (T1 - T0 + 0.125)  # the heading reference at mid-stance of the next phase
    full = gait.GaitParams(placement_velocity_feedback=False, heading_gain=1.0)
    assert gait.touchdown_yaw(x, STEER, full, 0.6, T1) == pytest.approx(wanted)
    x[39:42] = [0.0, 0.0, 1.0]  # measured yaw rate 1 rad/s (body z = world z)
    fb = gait.GaitParams(heading_gain=0.0)
    assert gait.touchdown_yaw(x, STEER, fb, 0.6, T1) == pytest.approx(0.2 + 1.0 * (0.15 + 0.125))


def test_placement_wraps_the_heading_error():
    x = gait_state(rotation=rotation_z(math.pi - 0.05))
    params = gait.GaitParams(placement_velocity_feedback=False, heading_gain=1.0)
    steer = (-math.pi + 0.05, 0.0, T0)  # 0.1 rad ahead across the +-pi cut
    assert gait.wrap_angle(gait.touchdown_yaw(x, steer, params, 0.6, T1) - (math.pi + 0.05)) == pytest.approx(0.0)


@pytest.mark.parametrize("placement", [True, False])
@pytest.mark.parametrize("feedback", [True, False])
def test_fast_touchdown_target_equals_reference(placement, feedback):
    rng = np.random.default_rng(3)
    husky = HuskyParams()
    body, _ = params_fast.pack_params(husky, GroundParams())
    params = gait.GaitParams(heading_placement=placement, placement_velocity_feedback=feedback, heading_gain=0.7)
    prm = params.pack(steering=True)
    for _ in range(5):
        x = gait_state(velocity=rng.normal(scale=0.3, size=3), rotation=gait.rotvec_to_matrix(rng.normal(size=3)),
                       rng=rng)
        cs = _cs((rng.normal(), rng.normal(), T0))
        for leg in range(4):
            want = gait.touchdown_target(x, cs[gf.C_VREF:gf.C_VREF + 3], husky.hip_offsets[leg], params, 0.6, T1,
                                         steer=(cs[gf.C_HEADING], cs[gf.C_YAW_RATE], T0))
            np.testing.assert_allclose(gf.touchdown_target(x, cs, body, prm, leg, 0.6, T1), want, atol=1e-13)


def test_without_steering_the_turning_terms_are_not_read():
    husky = HuskyParams()
    body, _ = params_fast.pack_params(husky, GroundParams())
    x = gait_state(rotation=rotation_z(0.2))
    cs = _cs()
    params = gait.GaitParams()
    plain = gf.touchdown_target(x, cs, body, params.pack(), 0, 0.6, T1)
    want = gait.touchdown_target(x, cs[gf.C_VREF:gf.C_VREF + 3], husky.hip_offsets[0], params, 0.6, T1)
    np.testing.assert_array_equal(plain, want)
    assert not np.allclose(gf.touchdown_target(x, cs, body, params.pack(steering=True), 0, 0.6, T1), plain)


@pytest.mark.parametrize("heading", [True, False])
def test_attitude_yaw_follows_the_heading_reference_when_on(heading):
    """One second of the attitude reference alone: on, its yaw tracks ``psi_r0 + omega_r t`` (a ramp, tracked
    without lag thanks to the feed-forward); off, it returns to zero as on a straight run."""
    params = gait.GaitParams(attitude_heading=heading)
    th, thd = np.array([0.02, -0.01, 0.0]), np.zeros(3)
    steer = (0.0, 0.5, 0.0)
    for k in range(10000):
        gait.attitude_reference_step(th, thd, params, 1e-4, steer if heading else None, k * 1e-4)
    assert abs(th[0]) < 1e-3 and abs(th[1]) < 1e-3
    assert th[2] == pytest.approx(0.5 if heading else 0.0, abs=1e-3)


@pytest.mark.parametrize("attitude_heading", [True, False])
@pytest.mark.parametrize("phase", [0, 1])
def test_fast_controller_equals_reference_while_steering(attitude_heading, phase):
    rng = np.random.default_rng(11 + phase)
    husky = HuskyParams()
    body, _ = params_fast.pack_params(husky, GroundParams(mu_s=0.6))
    params = gait.GaitParams(attitude_heading=attitude_heading, heading_gain=0.6)
    prm = params.pack(steering=True)
    sched = gait.TrotSchedule(0.25, 0.5, 4)
    t0, t1, mask = sched.phase_start_s(phase), sched.phase_end_s(phase), sched.stance_mask(phase)
    for _ in range(3):
        x = gait_state(velocity=rng.normal(scale=0.3, size=3), rotation=gait.rotvec_to_matrix(rng.normal(size=3)),
                       rng=rng)
        cs_ref = _cs((rng.normal(), rng.normal(), t0))
        cs_fast = cs_ref.copy()
        gait.switch_phase(x, cs_ref, mask, t0, t1, husky.hip_offsets, params, husky)
        gf.switch_phase(x, cs_fast, mask, t0, t1, body, prm)
        a, u_fast = rng.normal(size=3), np.empty(12)
        for t in np.linspace(t0, t1, 5):
            u_ref = gait.controller_step(x, cs_ref, a, t, 1e-4, husky.hip_offsets, params, steering=True)
            gf.controller(x, cs_fast, a, t, 1e-4, body, prm, u_fast)
            np.testing.assert_allclose(u_fast, u_ref, rtol=1e-9, atol=1e-6)
            np.testing.assert_allclose(cs_fast, cs_ref, rtol=1e-12, atol=1e-13)
