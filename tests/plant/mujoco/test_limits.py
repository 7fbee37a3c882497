"""Actuator limits on the MuJoCo plant (docs/mujoco.md section 8): a joint driven at its stop stays within the
documented overshoot, a leg loaded past its force limit carries no more than the limit (to the documented
tolerance), the rate and acceleration limits clip ``u_L`` with the HROM's own kernel, and without limits the model
is the one of before."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from plant import actuators as A
from plant import state as S
from plant.gait import GaitParams
from plant.mujoco import MujocoParams, MujocoPlant, build_mjcf
from plant.params import ActuatorParams, GroundParams, HuskyParams
from tests.support import REPO_ROOT

STOP_OVERSHOOT_RAD = 2e-3
"""Most a hip joint driven into its stop at 5-10 rad/s goes past it (measured 0.27 mrad phi, 0.95 mrad gamma)."""
STOP_OVERSHOOT_M = 5e-4
"""Most the leg length driven into its stop at 2 m/s goes past it [m] (measured 0.26 mm)."""
STOP_HELD_RAD, STOP_HELD_M = 3e-4, 1e-4
"""How far past the bound the servo, still driving into it, holds a hip / the leg at rest (measured 0.14 / 0.11 mrad,
0.05 mm)."""
FORCE_TOLERANCE = 0.02
"""The axial ground force of a yielding leg above ``leg_force_max_N``, relative (measured 1.7 % standing: the foot
link's weight and the inertia of the link and the slide's armature, between the servo and the floor)."""

FR, FL, HR = 0, 1, 2
RANGES = ActuatorParams(hip_frontal_rad=(-0.05, 0.05), hip_sagittal_rad=(-0.1, 0.1), leg_length_m=(0.2, 0.52))


def _drive_into_stops(plant: MujocoPlant, n: int = 3000) -> tuple[np.ndarray, np.ndarray, int]:
    """Servo FR's gamma to 0.3 rad (10 rad/s ramp), FL's phi to -0.2 rad (5 rad/s) and HR's leg to 0.6 m (2 m/s),
    all past their stops; returns the largest overshoot of each (3,), the last state and the steps with bit 2."""
    x0 = plant.state()
    worst = np.zeros(3)
    stopped = 0
    for k in range(n):
        t = k * plant.dt_s
        q = x0[S.Q_LEGS].copy()
        q[4 + FR] = min(0.3, 10.0 * t)
        q[FL] = max(-0.2, -5.0 * t)
        q[8 + HR] = min(0.6, x0[8 + HR] + 2.0 * t)
        plant.step(plant.hold_joints(q))
        x = plant.state()
        stopped += bool((plant.limits_hit[[FR, FL, HR]] & 2).all())
        worst = np.maximum(worst, [-0.05 - x[FL], x[4 + FR] - 0.1, x[8 + HR] - 0.52])
    return worst, plant.state(), stopped


def test_joints_driven_at_their_stops_stay_within_the_documented_overshoot():
    worst, x, stopped = _drive_into_stops(MujocoPlant(actuators=RANGES))
    assert worst[0] < STOP_OVERSHOOT_RAD and worst[1] < STOP_OVERSHOOT_RAD and worst[2] < STOP_OVERSHOOT_M, worst
    assert worst.min() > 0.0  # the stops were reached (the limits are soft: a joint always goes a little past)
    assert x[FL] - -0.05 > -STOP_HELD_RAD and x[4 + FR] - 0.1 < STOP_HELD_RAD and x[8 + HR] - 0.52 < STOP_HELD_M
    assert abs(x[S.I_QD + 4 + FR]) < 1e-6 and abs(x[S.I_QD + FL]) < 1e-6 and abs(x[S.I_QD + 8 + HR]) < 1e-6
    assert stopped > 2000  # bit 2 on each driven leg while its joint is past the bound


def test_mujocos_default_soft_limit_would_not_hold_the_stops():  # why MujocoParams.limit_timeconst_s is 2 dt
    worst, _, _ = _drive_into_stops(MujocoPlant(actuators=RANGES, params=MujocoParams(limit_timeconst_s=0.02,
                                                                                         limit_impedance=0.95)))
    assert worst[1] > 50 * STOP_OVERSHOOT_RAD and worst[2] > 50 * STOP_OVERSHOOT_M, worst


def test_a_leg_loaded_past_its_force_limit_carries_no_more_than_the_limit():
    weight = MujocoPlant().total_mass_kg() * 9.81
    f_max = 0.8 * weight / 4  # standing: every leg loaded past its limit
    plant = MujocoPlant(actuators=ActuatorParams(leg_force_max_N=f_max))
    x0 = plant.state()
    axial, servo, bits = [], [], []
    for _ in range(1000):
        plant.step(plant.hold_joints(x0[S.Q_LEGS]))
        axial.append(A.axial_forces(plant.contact_forces(), A.leg_axes(plant.state())))
        servo.append(plant.servo_forces()[8:])
        bits.append(plant.limits_hit)
    axial, servo, bits = np.array(axial)[50:], np.array(servo)[50:], np.array(bits)[50:]  # after the first 5 ms
    assert servo == pytest.approx(np.full_like(servo, f_max), rel=1e-12)  # forcerange holds the servo at F_max
    assert (bits & 1).all()
    assert axial.max() <= f_max * (1.0 + FORCE_TOLERANCE), axial.max() / f_max
    assert axial.min() >= f_max  # the floor pushes the foot link and armature past the servo by their weight
    assert (plant.state()[S.Q_LEGS][8:] < x0[S.Q_LEGS][8:] - 0.01).all()  # the legs yield: they shortened


def test_a_leg_within_its_force_limit_is_not_marked():
    plant = MujocoPlant(actuators=ActuatorParams(leg_force_max_N=1.2 * MujocoPlant().total_mass_kg() * 9.81 / 4))
    x0 = plant.state()
    for k in range(2000):
        plant.step(plant.hold_joints(x0[S.Q_LEGS]))
        # from the HROM's standing state the contacts settle over 0.03 s, the legs then carrying 1.0 W/4
        assert k < 500 or not plant.limits_hit.any(), k


def test_rate_and_acceleration_limits_clip_the_motion_beyond_the_load_with_the_hroms_kernel():
    act = ActuatorParams(leg_accel_max_mps2=50.0, hip_rate_max_radps=0.5)
    plant = MujocoPlant(actuators=act)
    x0 = plant.state()
    for _ in range(300):  # settle: the stance legs carry the weight, S u = their load
        plant.step(plant.hold_joints(x0[S.Q_LEGS]))
    u = plant.hold_joints(x0[S.Q_LEGS])
    x, loads, servo = plant.state(), plant.joint_loads(), np.repeat(plant.servo_inertias, 4)
    assert (np.abs(u[8:] + loads[8:] / servo[8:]) < 0.05 * 50.0).all()  # holding: little motion beyond the load
    assert (np.abs(servo[8:] * u[8:]) > servo[8:] * 50.0).all()  # a naive clip of u would drop the legs' load
    u[8 + FR] += 400.0  # leg FR: 400 m/s^2 more than holding, above the acceleration limit
    u[4 + FL] += 1e4  # gamma FL: qd + u dt = 1 rad/s above the rate limit
    motion = u + loads / servo
    expected = u + (A.clip_input(x, motion, act, plant.dt_s)[0] - motion)  # the HROM's clip of the motion
    bits = A.clip_input(x, motion, act, plant.dt_s)[1]
    plant.step(u)
    assert plant.limits_hit[FR] == 8 and plant.limits_hit[FL] == 4 and not plant.limits_hit[[HR, 3]].any()
    assert list(bits) == list(plant.limits_hit)
    assert plant.servo_forces() == pytest.approx(servo * expected, rel=1e-9, abs=1e-9)
    assert plant.servo_forces()[8 + FR] == pytest.approx(servo[8] * 50.0 - loads[8 + FR], rel=1e-9)


def test_the_shipped_profile_walks_on_mujoco_with_the_load_held():
    """With the HROM's clip on ``u_L`` itself the profile's 200 m/s^2 would cap a stance leg's servo at 11 N and
    the robot would fall (measured on ``short``: it did, at 0.30 m); on the motion beyond the load it walks."""
    import bench
    from plant.params import HUSKY_ACTUATOR_PROFILE
    overrides = {f"actuators.{k}": list(v) if isinstance(v, tuple) else v for k, v in HUSKY_ACTUATOR_PROFILE.items()}
    r = bench.run("short", "none", **{"plant.backend": "mujoco"}, **overrides)
    assert not r.summary["fell"]
    assert r.summary["actuator_saturated_fraction"] < 0.01 and r.summary["joint_stop_steps"] == 0


def test_without_limits_the_model_is_the_one_before_them():
    digest = json.loads((REPO_ROOT / "tests/bench/loop/data/mujoco_short_before_limits.json").read_text())
    args = (HuskyParams(), GroundParams(), GaitParams(), 1e-4)
    for act in (None, ActuatorParams()):  # no table, or a table whose limits are all infinite
        assert hashlib.sha256(build_mjcf(*args, actuators=act).encode()).hexdigest() == digest["mjcf_sha256"]
        assert not MujocoPlant(actuators=act).limited
    limited = build_mjcf(*args, actuators=RANGES)
    assert limited.count('limited="true"') == 12 and "forcerange" not in limited
    assert build_mjcf(*args, actuators=ActuatorParams(leg_force_max_N=20.0)).count('forcerange="-20.0 20.0"') == 4


@pytest.mark.parametrize("field, value", [("limit_impedance", 1.0), ("limit_impedance", 0.0),
                                          ("limit_impedance", True), ("limit_timeconst_s", -1e-4)])
def test_bad_joint_limit_options_are_refused(field, value):
    from plant.exceptions import InputError
    with pytest.raises(InputError, match=f"MujocoParams.{field}"):
        MujocoParams(**{field: value})
