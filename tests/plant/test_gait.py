"""The trot controller: state machine timing, swing curve, placement, IK round trip, fast == reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant import gait, integrate_fast, kinematics_fast, params_fast
from plant import gait_fast as gf
from plant import kinematics as kin
from plant.exceptions import InputError
from plant.params import GroundParams, HuskyParams
from plant.state import STATE_SIZE, TROT_PAIRS
from tests.support.gait_loops import switch_phases_if_due
from tests.support.states import gait_state, rotation_z


# ---------------------------------------------------------------- state machine
def test_schedule_phases_and_pairs():
    sched = gait.TrotSchedule(step_time_s=0.25, stand_time_s=0.5, n_steps=20)
    assert sched.end_time_s == pytest.approx(5.5)
    assert sched.phase_at(0.0) == -1
    assert sched.phase_at(0.4999) == -1
    assert sched.phase_at(0.5) == 0
    assert sched.phase_at(0.7499) == 0
    assert sched.phase_at(0.75) == 1
    assert sched.phase_at(5.49) == 19
    assert sched.phase_at(7.0) == 19  # clipped at the last step
    assert sched.pair(0) == TROT_PAIRS[0] == (0, 3)
    assert sched.pair(1) == TROT_PAIRS[1] == (1, 2)
    assert sched.pair(2) == (0, 3)
    assert sched.pair(-1) == (-1, -1)
    assert sched.phase_start_s(3) == pytest.approx(1.25)
    assert sched.phase_end_s(3) == pytest.approx(1.5)
    assert sched.phase_end_s(-1) == pytest.approx(0.5)
    np.testing.assert_array_equal(sched.stance_mask(-1), [1, 1, 1, 1])
    np.testing.assert_array_equal(sched.stance_mask(0), [1, 0, 0, 1])
    np.testing.assert_array_equal(sched.stance_mask(1), [0, 1, 1, 0])


@pytest.mark.parametrize("kwargs", [dict(step_time_s=0.0, stand_time_s=0.5, n_steps=2),
                                    dict(step_time_s=0.25, stand_time_s=-1.0, n_steps=2),
                                    dict(step_time_s=0.25, stand_time_s=0.5, n_steps=0),
                                    dict(step_time_s=0.25, stand_time_s=0.5, n_steps=2.5)])
def test_schedule_rejects_bad_input(kwargs):
    with pytest.raises(InputError):
        gait.TrotSchedule(**kwargs)


def test_gait_params_validation_names_the_field():
    with pytest.raises(InputError, match="GaitParams.step_time_s"):
        gait.GaitParams(step_time_s=-0.1)
    with pytest.raises(InputError, match="GaitParams.attitude_control"):
        gait.GaitParams(attitude_control="yes")
    with pytest.raises(InputError, match="GaitParams.attitude_kp_1ps2"):
        gait.GaitParams(attitude_kp_1ps2=float("nan"))


def test_pack_puts_each_field_at_its_index():
    p = gait.GaitParams(step_time_s=0.3, swing_apex_m=0.15, capture_gain_s=0.05, attitude_control=False,
                        neutral_point=False, touchdown_velocity_fix=False).pack()
    assert p.shape == (gf.N_PRM,)
    assert p[gf.P_STEP_TIME] == 0.3 and p[gf.P_SWING_APEX] == 0.15 and p[gf.P_CAPTURE_GAIN] == 0.05
    assert p[gf.P_ATT_ON] == 0.0 and p[gf.P_NEUTRAL_POINT] == 0.0 and p[gf.P_TD_VEL_FIX] == 0.0
    assert p[gf.P_PLACE_VEL_FB] == 1.0


# ---------------------------------------------------------------- swing curve
@pytest.mark.parametrize("apex", [0.2, 0.05])
def test_swing_curve_end_conditions(apex):
    p0 = np.array([0.1, -0.12, -0.002])
    p1 = np.array([0.23, -0.09, 0.0])
    pos0, der0 = gait.swing_curve(p0, p1, apex, 0.0)
    pos1, der1 = gait.swing_curve(p0, p1, apex, 1.0)
    np.testing.assert_allclose(pos0, p0, atol=1e-15)
    np.testing.assert_allclose(pos1, p1, atol=1e-15)
    np.testing.assert_allclose(der0, 0.0, atol=1e-15)
    np.testing.assert_allclose(der1, 0.0, atol=1e-15)
    mid, _ = gait.swing_curve(p0, p1, apex, 0.5)
    assert mid[2] == pytest.approx(0.5 * (p0[2] + p1[2]) + apex, abs=1e-12)
    np.testing.assert_allclose(mid[:2], 0.5 * (p0[:2] + p1[:2]), atol=1e-12)


def test_swing_curve_derivative_matches_finite_difference_and_fast_twin():
    p0 = np.array([0.0, 0.1, 0.0])
    p1 = np.array([0.2, 0.12, -0.001])
    h = 1e-6
    for s in np.linspace(0.05, 0.95, 7):
        pos, der = gait.swing_curve(p0, p1, 0.2, s)
        plus, _ = gait.swing_curve(p0, p1, 0.2, s + h)
        minus, _ = gait.swing_curve(p0, p1, 0.2, s - h)
        np.testing.assert_allclose(der, (plus - minus) / (2 * h), rtol=1e-6, atol=1e-8)
        fpos, fder = gf.swing_curve(p0, p1, 0.2, s)
        np.testing.assert_allclose(fpos, pos, atol=1e-14)
        np.testing.assert_allclose(fder, der, atol=1e-13)


def test_swing_curve_clips_phase():
    p0, p1 = np.zeros(3), np.array([0.1, 0.0, 0.0])
    np.testing.assert_allclose(gait.swing_curve(p0, p1, 0.2, 1.3)[0], p1)
    np.testing.assert_allclose(gait.swing_curve(p0, p1, 0.2, -0.2)[0], p0)


# ---------------------------------------------------------------- placement
def test_touchdown_target_neutral_point_and_prediction():
    husky = HuskyParams()
    x = gait_state(velocity=(0.4, 0.05, 0.0))
    v_ref = np.array([0.5, 0.0, 0.0])
    params = gait.GaitParams()
    t, t_end = 1.0, 1.1
    target = gait.touchdown_target(x, v_ref, husky.hip_offsets[0], params, t, t_end)
    hip = x[33:35] + husky.hip_offsets[0][:2]
    expect = hip + x[36:38] * (t_end - t) + 0.5 * params.step_time_s * x[36:38]
    np.testing.assert_allclose(target[:2], expect, atol=1e-12)
    assert target[2] == 0.0
    # open-loop placement uses the reference velocity instead
    open_loop = gait.GaitParams(placement_velocity_feedback=False)
    target_ol = gait.touchdown_target(x, v_ref, husky.hip_offsets[0], open_loop, t, t_end)
    np.testing.assert_allclose(target_ol[:2], hip + v_ref[:2] * (t_end - t + 0.125), atol=1e-12)
    # the paper's fixed offset, and the capture gain
    paper = gait.GaitParams(neutral_point=False, swing_offset_x_m=0.08, capture_gain_s=0.1)
    target_p = gait.touchdown_target(x, v_ref, husky.hip_offsets[0], paper, t, t_end)
    np.testing.assert_allclose(target_p[:2], hip + [0.08, 0.0] + x[36:38] * 0.1 + 0.1 * (x[36:38] - v_ref[:2]),
                               atol=1e-12)


def test_touchdown_target_turns_with_heading_only():
    husky = HuskyParams()
    yaw = 0.3
    x = gait_state(rotation=rotation_z(yaw) @ _rx(0.2))  # roll must not move the target
    target = gait.touchdown_target(x, np.zeros(3), husky.hip_offsets[1], gait.GaitParams(), 0.0, 0.0)
    expect = rotation_z(yaw)[:2, :2] @ husky.hip_offsets[1][:2]
    np.testing.assert_allclose(target[:2], x[33:35] + expect, atol=1e-12)


# ---------------------------------------------------------------- attitude helpers
def test_rotvec_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(20):
        th = rng.normal(size=3) * 0.5
        R = gait.rotvec_to_matrix(th)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(gait.matrix_to_rotvec(R), th, atol=1e-10)
        np.testing.assert_allclose(gf.rotvec_to_matrix(th), R, atol=1e-14)
        np.testing.assert_allclose(gf.matrix_to_rotvec(R), th, atol=1e-10)


# ---------------------------------------------------------------- controller: IK round trip, fast == reference
def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])



@pytest.mark.parametrize("attitude", [True, False])
@pytest.mark.parametrize("phase", [-1, 0, 1])
def test_fast_controller_equals_reference(attitude, phase):
    rng = np.random.default_rng(7 + phase)
    husky, ground = HuskyParams(), GroundParams(mu_s=0.6)
    body, _ = params_fast.pack_params(husky, ground)
    params = gait.GaitParams(attitude_control=attitude, height_damping_1ps=3.0, capture_gain_s=0.05)
    prm = params.pack()
    sched = gait.TrotSchedule(0.25, 0.5, 4)
    for trial in range(4):
        x = gait_state(velocity=rng.normal(scale=0.3, size=3),
                   rotation=gait.rotvec_to_matrix(rng.normal(scale=0.1, size=3)), rng=rng)
        cs_ref = gait.new_controller_memory()
        cs_ref[gf.C_VREF] = 0.5
        cs_fast = cs_ref.copy()
        t0 = sched.phase_start_s(phase)
        t1 = sched.phase_end_s(phase)
        mask = sched.stance_mask(phase)
        gait.switch_phase(x, cs_ref, mask, t0, t1, husky.hip_offsets, params, husky)
        gf.switch_phase(x, cs_fast, mask, t0, t1, body, prm)
        np.testing.assert_allclose(cs_fast, cs_ref, atol=1e-13)
        a = rng.normal(size=3)
        u_fast = np.empty(12)
        for k, t in enumerate(np.linspace(t0, t1, 5)):
            u_ref = gait.controller_step(x, cs_ref, a, t, 1e-4, husky.hip_offsets, params)
            gf.controller(x, cs_fast, a, t, 1e-4, body, prm, u_fast)
            np.testing.assert_allclose(u_fast, u_ref, rtol=1e-9, atol=1e-6)
            np.testing.assert_allclose(cs_fast, cs_ref, rtol=1e-12, atol=1e-13)


def test_stance_targets_round_trip_through_ik():
    """The joint targets the stance PD tracks reproduce the desired feet (forward kinematics of IK)."""
    husky = HuskyParams()
    params = gait.GaitParams()
    x = gait_state()
    cs = gait.new_controller_memory()
    gait.switch_phase(x, cs, np.ones(4), 0.0, 0.5, husky.hip_offsets, params, husky)
    # desired feet relative to the CoM (world), shifted by a body motion of 2 cm
    d = cs[gf.C_D:gf.C_D + 12].reshape(4, 3) + [0.02, -0.01, 0.015]
    for leg in range(4):
        rel_b = d[leg]  # R = I
        phi, gamma, r, *_ = kin.leg_ik_rates(rel_b - husky.hip_offsets[leg], np.zeros(3))
        back = kin.leg_vector(phi, gamma, r) + husky.hip_offsets[leg]
        np.testing.assert_allclose(back, rel_b, atol=1e-12)


def test_stance_feet_track_their_reference_in_the_loop():
    """In a closed-loop run the stance feet stay where the stance reference says (IK + stiff PD)."""
    husky, ground = HuskyParams(), GroundParams(mu_s=0.6)
    body, gnd = params_fast.pack_params(husky, ground)
    params = gait.GaitParams()
    prm = params.pack()
    from plant.hrom import HROM

    x = HROM(husky, ground).standing_state(0.5, preload=True)
    cs = gait.new_controller_memory()
    work, u = np.empty((integrate_fast.WORK_ROWS, STATE_SIZE)), np.empty(12)
    sched = gait.TrotSchedule(0.25, 0.2, 4)
    dt = 1e-4
    K = np.hstack([np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])])
    x_ref = np.r_[x[33:36], 0.0, 0.0, 0.0]
    gf.switch_phase(x, cs, np.ones(4), 0.0, 0.2, body, prm)
    worst = 0.0
    n = int(round(sched.end_time_s / dt))
    phase = -1
    for i in range(n):
        t = i * dt
        p = sched.phase_at(t + 1e-9)
        if p != phase:
            phase = p
            cs[gf.C_VREF] = 0.5
            gf.switch_phase(x, cs, sched.stance_mask(phase), t, sched.phase_end_s(phase), body, prm)
        if phase >= 0:
            x_ref = np.r_[x[33:36] * 0 + [0.5 * (t - 0.2), 0.0, 0.5], 0.5, 0.0, 0.0]
        a = K @ (x_ref - x[33:39])
        gf.advance(x, cs, a, t, dt, 1, body, gnd, prm, work, u)
        if phase >= 0 and i % 50 == 0:
            feet = np.empty((4, 3))
            kinematics_fast.foot_positions(x, body, feet)
            Rd = gf.rotvec_to_matrix(cs[gf.C_TH:gf.C_TH + 3])
            R = x[24:33].reshape(3, 3)
            for leg in TROT_PAIRS[phase % 2]:
                want = x[33:36] + R @ (Rd.T @ cs[gf.C_D + 3 * leg:gf.C_D + 3 * leg + 3])
                worst = max(worst, float(np.linalg.norm(feet[leg] - want)))
    assert np.all(np.isfinite(x))
    assert worst < 1e-3, f"stance feet left their IK targets by {worst:.2e} m"


def test_fast_closed_loop_equals_the_reference_loop():
    """60 ms of the loop (standing, a switch, 40 ms of trot): NumPy controller + reference HROM vs the kernels."""
    from plant.hrom import HROM

    husky, ground = HuskyParams(), GroundParams(mu_s=0.6)
    body, gnd = params_fast.pack_params(husky, ground)
    params = gait.GaitParams()
    prm = params.pack()
    ref_plant = HROM(husky, ground, backend="reference")
    x_ref = ref_plant.standing_state(0.5, preload=True)
    x_fast = x_ref.copy()
    cs_ref, cs_fast = gait.new_controller_memory(), gait.new_controller_memory()
    sched = gait.TrotSchedule(0.25, 0.02, 2)
    K = np.hstack([np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])])
    work, u = np.empty((integrate_fast.WORK_ROWS, STATE_SIZE)), np.empty(12)
    dt = 1e-4
    phase = None
    for i in range(600):
        t = i * dt
        p = phase = switch_phases_if_due(sched, phase, t, x_ref, cs_ref, x_fast, cs_fast, husky, params, body, prm)
        target = np.r_[0.0, 0.0, 0.5, (0.5 if p >= 0 else 0.0), 0.0, 0.0]
        a_ref = K @ (target - x_ref[33:39])
        a_fast = K @ (target - x_fast[33:39])
        u_ref = gait.controller_step(x_ref, cs_ref, a_ref, t, dt, husky.hip_offsets, params)
        x_ref = ref_plant.step(x_ref, u_ref, dt)
        gf.advance(x_fast, cs_fast, a_fast, t, dt, 1, body, gnd, prm, work, u)
    assert phase == 0
    np.testing.assert_allclose(x_fast, x_ref, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(cs_fast, cs_ref, rtol=1e-7, atol=1e-9)
    assert x_fast[36] > 0.005  # it did start walking forward
