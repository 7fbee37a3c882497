"""The trot controller on a slope, and the target reference with speed changes (docs/gait.md).

Compiled twin against the NumPy reference for the slope's touchdown targets, the speed profile and the
reference; the profile's distance against its integral; and a closed loop on a slope with friction
patches and a push, reference against compiled.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant import gait, integrate_fast, kinematics_fast, params_fast
from plant import gait_fast as gf
from plant import state as S
from plant.exceptions import InputError
from plant.hrom import HROM
from plant.params import GroundParams, HuskyParams
from tests.support.gait_loops import switch_phases_if_due


def _walking_state(rng) -> np.ndarray:
    x = HROM().standing_state(0.5)
    x[S.VELOCITY] = rng.normal(scale=0.3, size=3)
    x[S.POSITION] = [0.3, -0.02, 0.55]
    x[S.ROTATION] = gait.rotvec_to_matrix(rng.normal(scale=0.1, size=3)).ravel()
    return x


@pytest.mark.parametrize("slope_deg", [8.0, -12.0])
def test_touchdown_targets_lie_on_the_slope_and_the_twin_agrees(slope_deg):
    rng = np.random.default_rng(4)
    husky = HuskyParams()
    body, _ = params_fast.pack_params(husky, GroundParams(slope_deg=slope_deg))
    ground = GroundParams(slope_deg=slope_deg)
    for depth in (0.0, 0.003):
        params = gait.GaitParams(touchdown_depth_m=depth)
        prm = params.pack(slope_deg)
        cs = gait.new_controller_memory()
        cs[gf.C_VREF] = 0.3
        for leg in range(4):
            x = _walking_state(rng)
            ref = gait.touchdown_target(x, cs[gf.C_VREF:gf.C_VREF + 3], husky.hip_offsets[leg], params, 1.0, 1.1,
                                        slope_deg)
            np.testing.assert_allclose(gf.touchdown_target(x, cs, body, prm, leg, 1.0, 1.1), ref, atol=1e-14)
            level = gait.touchdown_target(x, cs[gf.C_VREF:gf.C_VREF + 3], husky.hip_offsets[leg], params, 1.0, 1.1)
            np.testing.assert_array_equal(ref[:2], level[:2])  # the slope moves the target along z only
            # on the surface, ``depth`` below it along the normal
            height = gm_height(ref, ground)
            assert height == pytest.approx(-depth, abs=1e-15)


def gm_height(point: np.ndarray, ground: GroundParams) -> float:
    return float(ground.surface_normal @ point)


def test_level_packing_keeps_the_level_branch():
    prm = gait.GaitParams().pack()
    assert prm[gf.P_SLOPE_TAN] == 0.0 and prm[gf.P_SLOPE_SEC] == 1.0
    prm = gait.GaitParams().pack(10.0)
    assert prm[gf.P_SLOPE_TAN] == pytest.approx(math.tan(math.radians(10.0)))
    with pytest.raises(InputError, match="slope_deg"):
        gait.GaitParams().pack(80.0)


@pytest.mark.parametrize("phase", [-1, 0, 1])
def test_fast_controller_equals_reference_on_a_slope(phase):
    rng = np.random.default_rng(17 + phase)
    husky = HuskyParams()
    body, _ = params_fast.pack_params(husky, GroundParams(slope_deg=9.0))
    params = gait.GaitParams()
    prm = params.pack(9.0)
    sched = gait.TrotSchedule(0.25, 0.5, 4)
    x = _walking_state(rng)
    cs_ref = gait.new_controller_memory()
    cs_ref[gf.C_VREF] = 0.4
    cs_fast = cs_ref.copy()
    t0, t1 = sched.phase_start_s(phase), sched.phase_end_s(phase)
    mask = sched.stance_mask(phase)
    gait.switch_phase(x, cs_ref, mask, t0, t1, husky.hip_offsets, params, husky)
    gf.switch_phase(x, cs_fast, mask, t0, t1, body, prm)
    a = rng.normal(size=3)
    u_fast = np.empty(12)
    for t in np.linspace(t0, t1, 5):
        u_ref = gait.controller_step(x, cs_ref, a, t, 1e-4, husky.hip_offsets, params, 9.0)
        gf.controller(x, cs_fast, a, t, 1e-4, body, prm, u_fast)
        np.testing.assert_allclose(u_fast, u_ref, rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(cs_fast, cs_ref, rtol=1e-12, atol=1e-13)


# ---------------------------------------------------------------- speed profile and target reference
def test_the_profile_distance_is_the_integral_of_its_speed():
    points = gait.speed_breakpoints(0.2, 0.5, [(1.5, 0.6, 0.0), (3.0, 0.1, 0.5)])
    np.testing.assert_allclose(points, [[0.5, 0.2], [1.5, 0.2], [1.5, 0.6], [3.0, 0.6], [3.5, 0.1]])
    packed = gf.pack_speed_profile(points)
    times = np.linspace(0.0, 5.0, 50001)
    speeds = np.array([gait.distance_along(points, t)[1] for t in times])
    assert speeds[times < 0.5].max() == 0.2 and speeds[(times > 1.5) & (times < 3.0)].min() == 0.6
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (speeds[1:] + speeds[:-1]) * np.diff(times))])
    integral -= integral[np.searchsorted(times, 0.5)]  # from the start of walking
    walking = times >= 0.5
    for t, expect in zip(times[walking][::997], integral[walking][::997]):
        dist, speed, accel = gait.distance_along(points, t)
        # the trapezoid rule is exact on linear pieces; the sample interval across the step misses 0.4 m/s x 1e-4 s / 2
        assert dist == pytest.approx(expect + (2e-5 if t > 1.5 else 0.0), abs=1e-10)
        assert gf.distance_along(packed, t) == pytest.approx((dist, speed, accel), abs=1e-15)
    # the ramp's acceleration
    assert gait.distance_along(points, 3.2)[2] == pytest.approx(-1.0)
    assert gait.distance_along(points, 4.0) == pytest.approx((0.2 + 0.6 * 1.5 + 0.5 * 0.35 + 0.1 * 0.5, 0.1, 0.0))


def test_a_single_speed_reproduces_the_level_reference_exactly():
    points = gait.speed_breakpoints(0.2, 0.5)
    packed = gf.pack_speed_profile(points)
    p0 = np.array([0.0, 0.01, 0.5])
    xr, rate = np.empty(6), np.empty(6)
    for t in (0.0, 0.4999, 0.5, 0.73, 5.49):
        walking = t >= 0.5
        gf.target_reference(t, walking, p0, 0.48, packed, 0.0, 1.0, xr, rate)
        tw = max(0.0, t - 0.5)
        expect = [p0[0] + (0.2 * tw if walking else 0.0), p0[1], 0.48, 0.2 if walking else 0.0, 0.0, 0.0]
        np.testing.assert_array_equal(xr, expect)  # the harness's formula of the level-only code, bit for bit
        np.testing.assert_array_equal(rate, [0.2 if walking else 0.0, 0, 0, 0, 0, 0])
        ref_xr, ref_rate = gait.target_reference(t, walking, p0, 0.48, points)
        np.testing.assert_array_equal(ref_xr, xr)
        np.testing.assert_array_equal(ref_rate, rate)


@pytest.mark.parametrize("slope_deg", [10.0, -8.0])
def test_the_reference_climbs_with_the_surface(slope_deg):
    ground = GroundParams(slope_deg=slope_deg)
    _, gnd = params_fast.pack_params(HuskyParams(), ground)
    points = gait.speed_breakpoints(0.3, 0.5, [(2.0, 0.5, 0.4)])
    packed = gf.pack_speed_profile(points)
    p0 = np.array([0.0, 0.0, 0.5])
    xr, rate = np.empty(6), np.empty(6)
    for t in (0.7, 2.1, 3.0):
        gf.target_reference(t, True, p0, 0.5, packed, gnd[params_fast.G_SIN], gnd[params_fast.G_COS], xr, rate)
        ref_xr, ref_rate = gait.target_reference(t, True, p0, 0.5, points, slope_deg)
        np.testing.assert_allclose(xr, ref_xr, atol=1e-15)
        np.testing.assert_allclose(rate, ref_rate, atol=1e-15)
        assert xr[2] - float(ground.surface_height_m(xr[0])) == pytest.approx(0.5, abs=1e-14)  # height above it
        dist, speed, accel = gait.distance_along(points, t)
        np.testing.assert_allclose(xr[3:], speed * ground.surface_frame[0], atol=1e-15)  # along the surface
        assert np.linalg.norm(xr[:3] - [0.0, 0.0, 0.5]) == pytest.approx(dist, rel=1e-12)
        np.testing.assert_allclose(rate[3:], accel * ground.surface_frame[0], atol=1e-15)


def test_speed_changes_are_checked():
    with pytest.raises(InputError, match="speed change 0"):
        gait.speed_breakpoints(0.2, 0.5, [(0.3, 0.5, 0.0)])  # before walking starts
    with pytest.raises(InputError, match="speed change 1"):
        gait.speed_breakpoints(0.2, 0.5, [(1.0, 0.5, 1.0), (1.5, 0.2, 0.0)])  # inside the previous ramp
    with pytest.raises(InputError, match="speed change 0"):
        gait.speed_breakpoints(0.2, 0.5, [(1.0, 0.5, -0.1)])
    with pytest.raises(InputError, match="breakpoints"):
        gf.pack_speed_profile(np.zeros((40, 2)))


# ---------------------------------------------------------------- closed loop on a slope, reference == compiled
def test_fast_closed_loop_equals_the_reference_loop_on_a_slope_with_patches_and_a_push():
    slope = 9.0
    husky = HuskyParams()
    ground = GroundParams(mu_s=0.5, slope_deg=slope, patches=[{"x_min_m": 0.1, "x_max_m": 1.0, "mu_s": 0.15}])
    body, gnd = params_fast.pack_params(husky, ground)
    params = gait.GaitParams()
    prm = params.pack(slope)
    ref_plant = HROM(husky, ground, backend="reference")
    ref_plant.set_external_force([0.0, 6.0, 0.0])
    params_fast.set_external_force(body, [0.0, 6.0, 0.0])
    x_ref = ref_plant.standing_state(0.5, preload=True)
    x_fast = x_ref.copy()
    cs_ref, cs_fast = gait.new_controller_memory(), gait.new_controller_memory()
    sched = gait.TrotSchedule(0.25, 0.02, 2)
    K = np.hstack([np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])])
    work, u = np.empty((integrate_fast.WORK_ROWS, S.STATE_SIZE)), np.empty(12)
    points = gait.speed_breakpoints(0.5, 0.02)
    packed = gf.pack_speed_profile(points)
    xr, rate = np.empty(6), np.empty(6)
    dt = 1e-4
    phase = None
    for i in range(600):
        t = i * dt
        p = phase = switch_phases_if_due(sched, phase, t, x_ref, cs_ref, x_fast, cs_fast, husky, params, body, prm)
        gf.target_reference(t, p >= 0, np.zeros(3), 0.5, packed, gnd[params_fast.G_SIN], gnd[params_fast.G_COS], xr,
                            rate)
        ref_target, _ = gait.target_reference(t, p >= 0, np.zeros(3), 0.5, points, slope)
        a_ref = K @ (ref_target - x_ref[S.POSITION.start:S.VELOCITY.stop])
        a_fast = K @ (xr - x_fast[S.POSITION.start:S.VELOCITY.stop])
        u_ref = gait.controller_step(x_ref, cs_ref, a_ref, t, dt, husky.hip_offsets, params, slope)
        x_ref = ref_plant.step(x_ref, u_ref, dt)
        gf.advance(x_fast, cs_fast, a_fast, t, dt, 1, body, gnd, prm, work, u)
    assert phase == 0
    np.testing.assert_allclose(x_fast, x_ref, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(cs_fast, cs_ref, rtol=1e-7, atol=1e-9)
    assert x_fast[S.VELOCITY.start] > 0.005  # it started walking (up the slope)
    assert x_fast[S.VELOCITY.start + 1] > 0.0  # and the push acts


def test_the_trot_walks_up_and_down_a_slope():
    """Five seconds of trot on 10 deg (mu_s = 0.6) with the body PD on the climbing reference: no fall, the body
    keeps its height above the surface, and the touchdowns land on it."""
    for slope in (10.0, -10.0):
        husky, ground = HuskyParams(), GroundParams(mu_s=0.6, slope_deg=slope)
        body, gnd = params_fast.pack_params(husky, ground)
        prm = gait.GaitParams().pack(slope)
        x = HROM(husky, ground).standing_state(0.5, preload=True)
        cs = gait.new_controller_memory()
        work, u = np.empty((integrate_fast.WORK_ROWS, S.STATE_SIZE)), np.empty(12)
        sched = gait.TrotSchedule(0.25, 0.5, 20)
        K = np.hstack([np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])])
        packed = gf.pack_speed_profile(gait.speed_breakpoints(0.2, 0.5))
        xr, rate = np.empty(6), np.empty(6)
        dt, phase, heights = 1e-4, None, []
        for i in range(int(round(sched.end_time_s / dt))):
            t = i * dt
            p = sched.phase_at(t + 1e-9)
            if p != phase:
                phase = p
                cs[gf.C_VREF] = 0.0 if p < 0 else 0.2 * math.cos(math.radians(slope))
                gf.switch_phase(x, cs, sched.stance_mask(p), t, sched.phase_end_s(p), body, prm)
                if p >= 1:  # the feet that just touched down stand on the surface
                    feet = np.empty((4, 3))
                    kinematics_fast.foot_positions(x, body, feet)
                    for leg in sched.pair(p):
                        assert abs(gm_height(feet[leg], ground)) < 2e-3
            gf.target_reference(t, p >= 0, np.zeros(3), 0.5, packed, gnd[params_fast.G_SIN], gnd[params_fast.G_COS],
                                xr, rate)
            gf.advance(x, cs, K @ (xr - x[S.POSITION.start:S.VELOCITY.stop]), t, dt, 1, body, gnd, prm, work, u)
            heights.append(x[S.POSITION.start + 2] - float(ground.surface_height_m(x[S.POSITION.start])))
        assert np.all(np.isfinite(x))
        assert np.max(np.abs(np.array(heights) - 0.5)) < 0.04
        distance = np.linalg.norm(x[S.POSITION] - [0.0, 0.0, 0.5])
        assert 0.8 < distance < 1.0  # 0.2 m/s for 5 s, less the start from rest (as on level ground)
