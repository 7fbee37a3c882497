"""The MuJoCo plant (plant/mujoco): the model is the HROM's robot, the state mapping is right, the
contact behaves as measured in docs/mujoco.md. Closed-loop runs on MuJoCo: tests/bench/loop/test_mujoco.py."""

from __future__ import annotations

import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from plant import state as S
from plant.exceptions import InputError
from plant.gait import GaitParams
from plant.hrom import HROM
from plant.mujoco import MujocoParams, MujocoPlant, build_mjcf, convert, servo_inertias
from plant.mujoco import fast as mf
from plant.mujoco import model as M
from plant.params import GroundParams, HuskyParams
from tests.support import REPO_ROOT as ROOT

RNG = np.random.default_rng(11)


@pytest.fixture(scope="module")
def plant() -> MujocoPlant:
    return MujocoPlant()


def _random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    return convert.quaternion_to_rotation(q / np.linalg.norm(q))


def _random_state(rng) -> np.ndarray:
    x = np.zeros(S.STATE_SIZE)
    x[S.PHI] = rng.uniform(-0.4, 0.4, 4)
    x[S.GAMMA] = rng.uniform(-0.4, 0.4, 4)
    x[S.LENGTH] = rng.uniform(0.3, 0.6, 4)
    x[S.QD_LEGS] = rng.normal(size=12)
    x[S.ROTATION] = _random_rotation(rng).ravel()
    x[S.POSITION] = rng.normal(size=3) + [0.0, 0.0, 1.0]
    x[S.VELOCITY] = rng.normal(size=3)
    x[S.OMEGA] = rng.normal(size=3)
    return x


# ---------------------------------------------------------------- the model is the HROM's robot
def test_whole_robot_at_the_nominal_pose_has_the_hrom_mass_com_and_inertia(plant):
    """Joint-space inertia of the free joint at the nominal pose = blockdiag(m I, I_B): same mass, CoM at
    the trunk origin (no coupling block), same inertia about it in the body frame."""
    x = plant.standing_state(plant.husky.leg_length, preload=False)
    x[S.LENGTH] = plant.husky.leg_length
    plant.reset(x)
    full = np.zeros((plant.model.nv, plant.model.nv))
    mujoco.mj_fullM(plant.model, plant.data, full)
    expected = np.zeros((6, 6))
    expected[:3, :3] = plant.husky.mass * np.eye(3)
    expected[3:, 3:] = np.diag(plant.husky.inertia)
    assert np.abs(full[:6, :6] - expected).max() < 1e-12
    assert plant.total_mass_kg() == pytest.approx(plant.husky.mass, rel=1e-12)
    # the servo inertias are the leg joints' diagonal entries of the same matrix
    diag = np.diag(full)[6:].reshape(4, 3)
    assert np.abs(diag - servo_inertias(plant.husky, plant.params)[None, :]).max() < 1e-12


def test_the_compensation_works_for_uneven_hips_too():
    hips = np.array([[0.25, -0.12, 0.01], [0.2, 0.1, 0.0], [-0.18, -0.1, -0.02], [-0.2, 0.13, 0.0]])
    husky = HuskyParams(hip_offsets=hips, inertia=np.array([0.03, 0.07, 0.08]))
    p = MujocoPlant(husky=husky)
    x = p.standing_state(husky.leg_length, preload=False)
    x[S.LENGTH] = husky.leg_length
    p.reset(x)
    full = np.zeros((p.model.nv, p.model.nv))
    mujoco.mj_fullM(p.model, p.data, full)
    assert np.abs(full[:3, 3:6]).max() < 1e-12  # CoM at the trunk origin
    assert np.abs(full[3:6, 3:6] - np.diag(husky.inertia)).max() < 1e-12


def test_links_too_heavy_for_the_hrom_inertia_are_refused():
    with pytest.raises(InputError, match="link_mass_kg"):
        build_mjcf(HuskyParams(), GroundParams(), GaitParams(), 1e-4, MujocoParams(link_mass_kg=0.02))


@pytest.mark.parametrize("field, value", [("foot_radius_m", 0.0), ("impratio", -1.0), ("noslip_iterations", -1),
                                          ("noslip_iterations", 2.5), ("cone", "round"),
                                          ("solref_timeconst_s", float("nan")), ("solver_iterations", True)])
def test_bad_mujoco_params_raise_input_error_naming_the_field(field, value):
    with pytest.raises(InputError, match=f"MujocoParams.{field}"):
        MujocoParams(**{field: value})


def test_mjcf_carries_the_measured_contact_and_solver_options():
    text = build_mjcf(HuskyParams(), GroundParams(mu_s=0.3), GaitParams(), 1e-4, MujocoParams())
    model = mujoco.MjModel.from_xml_string(text)
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert model.opt.noslip_iterations == 10
    assert model.opt.impratio == 10.0
    assert model.opt.timestep == 1e-4
    pair = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PAIR, "FR_floor")
    assert model.pair_friction[pair, 0] == 0.3 and model.pair_friction[pair, 1] == 0.3
    assert tuple(model.pair_solref[pair]) == (0.019, 1.0)
    assert tuple(model.pair_solreffriction[pair]) == (0.002, 1.0)
    assert model.nsensordata == 4 * M.SENSOR_SIZE


# ---------------------------------------------------------------- the state mapping
def test_quaternion_convention_is_mujocos():
    for _ in range(20):
        q = RNG.normal(size=4)
        q /= np.linalg.norm(q)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q)
        assert np.abs(convert.quaternion_to_rotation(q) - R.reshape(3, 3)).max() < 1e-14
        back = convert.rotation_to_quaternion(R.reshape(3, 3))
        assert np.abs(back - q * np.sign(q[0])).max() < 1e-12


def test_state_round_trip_and_compiled_twins():
    for _ in range(20):
        x = _random_state(RNG)
        qpos, qvel = convert.mujoco_coordinates(x)
        back = convert.hrom_state(qpos, qvel, x[S.CONTACT])
        assert np.abs(back - x).max() < 1e-12
        fast = x.copy()
        fast[:S.RIGID_STATE_SIZE] = 0.0
        mf.hrom_state_into(qpos, qvel, fast)
        assert np.abs(fast - back).max() < 1e-12
        u = RNG.normal(size=12) * 1e3
        c = np.empty(12)
        mf.servo_setpoints_into(x, u, 1.5e6, 2500.0, c)
        assert np.abs(c - convert.servo_setpoints(x, u, 1.5e6, 2500.0)).max() < 1e-14


def test_servo_force_is_the_joint_inertia_times_the_controllers_acceleration(plant):
    """At the set-points of convert.servo_setpoints, MuJoCo's actuator force = S u_L on every joint."""
    x = _random_state(RNG)
    plant.reset(x)
    u = RNG.normal(size=12) * 100.0
    plant.ctrl[:] = convert.servo_setpoints(x, u, plant.gait.joint_kp_1ps2, plant.gait.joint_kd_1ps)
    mujoco.mj_forward(plant.model, plant.data)
    S_j = servo_inertias(plant.husky, plant.params)
    expected = np.array([S_j[j] * u[4 * j + leg] for leg in range(4) for j in range(3)])
    assert np.abs(plant.data.actuator_force - expected).max() < 1e-9 * np.abs(expected).max()


def test_contact_extraction_twins():
    for _ in range(20):
        block = RNG.normal(size=(4, M.SENSOR_SIZE))
        block[:, M.S_FOUND] = RNG.integers(0, 2, 4)
        for i in range(4):  # a unit normal and a unit tangent orthogonal to it
            n = RNG.normal(size=3)
            n /= np.linalg.norm(n)
            t = np.cross(n, RNG.normal(size=3))
            block[i, M.S_NORMAL:M.S_NORMAL + 3] = n
            block[i, M.S_TANGENT:M.S_TANGENT + 3] = t / np.linalg.norm(t)
        ref = convert.contact_data(block.ravel())
        out = np.empty((4, mf.N_CONTACT))
        mf.contact_into(block.ravel(), out)
        assert np.array_equal(out[:, mf.C_FOUND] > 0, ref["found"])
        assert np.abs(out[:, mf.C_FORCE:mf.C_FORCE + 3] - ref["force_N"]).max() < 1e-12
        assert np.abs(out[:, mf.C_SLIP:mf.C_SLIP + 3] - ref["slip_mps"]).max() < 1e-12
        assert np.abs(out[:, mf.C_POINT:mf.C_POINT + 3] - ref["point_m"]).max() < 1e-12
        assert np.abs(out[:, mf.C_DEPTH] - ref["depth_m"]).max() < 1e-12
        # the force's size and its normal part survive the frame change
        for i in np.flatnonzero(ref["found"]):
            f = block[i, M.S_FORCE:M.S_FORCE + 3]
            assert np.linalg.norm(ref["force_N"][i]) == pytest.approx(np.linalg.norm(f))
            assert ref["force_N"][i] @ block[i, M.S_NORMAL:M.S_NORMAL + 3] == pytest.approx(f[0])


def test_mujoco_feet_are_the_hrom_forward_kinematics(plant):
    """Sphere centres and their velocities from MuJoCo = the HROM's p_F = p_B + R_B (l_h + l_f) and its rate."""
    hrom = HROM(plant.husky, plant.ground)
    ids = [mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot") for leg in S.LEG_NAMES]
    for _ in range(20):
        x = _random_state(RNG)
        plant.reset(x)
        pos = np.array([plant.data.geom_xpos[g] for g in ids])
        vel = np.empty((4, 3))
        for i, g in enumerate(ids):
            res = np.zeros(6)
            mujoco.mj_objectVelocity(plant.model, plant.data, mujoco.mjtObj.mjOBJ_GEOM, g, res, 0)
            vel[i] = res[3:]
        assert np.abs(pos - hrom.foot_positions(x)).max() < 1e-12
        assert np.abs(vel - hrom.foot_velocities(x)).max() < 1e-11
        assert np.abs(plant.foot_positions() - pos).max() < 1e-12


# ---------------------------------------------------------------- free flight
def _free_flight_errors(dt_s: float, duration_s: float = 0.3) -> dict[str, float]:
    plant = MujocoPlant(dt_s=dt_s)
    hrom = HROM(plant.husky, plant.ground)
    x = hrom.standing_state(plant.husky.leg_length, preload=False)
    x[S.POSITION] = [0.1, -0.2, 2.0]  # far above the floor
    x[S.ROTATION] = convert.quaternion_to_rotation([0.9, 0.2, -0.3, 0.1]).ravel()
    x[S.VELOCITY] = [0.3, -0.2, 1.0]
    x[S.OMEGA] = [1.5, -0.7, 2.0]  # about every axis: the free rigid body precesses
    plant.reset(x)
    q_locked = x[S.Q_LEGS].copy()
    xh = x.copy()
    zero = np.zeros(12)
    for _ in range(int(round(duration_s / dt_s))):
        xh = hrom.step(xh, zero, dt_s)
        plant.step(plant.hold_joints(q_locked))
    xm = plant.state()
    return {name: float(np.abs(xm[sl] - xh[sl]).max())
            for name, sl in (("p", S.POSITION), ("v", S.VELOCITY), ("R", S.ROTATION), ("w", S.OMEGA), ("q", S.Q_LEGS))}


def test_free_flight_with_locked_legs_is_the_hroms_rigid_body_motion():
    """Ballistic CoM and torque-free precession agree to MuJoCo's first-order integration error: the
    errors halve with the step (a mapping error -- quaternion, angular-velocity frame -- would not)."""
    coarse = _free_flight_errors(1e-4)
    fine = _free_flight_errors(5e-5)
    duration = 0.3
    assert coarse["p"] < 0.6 * 9.81 * duration * 1e-4  # semi-implicit Euler on a ballistic path: g t dt / 2
    assert coarse["v"] < 1e-7
    assert coarse["R"] < 1e-4 and coarse["w"] < 1e-4
    assert coarse["q"] < 1e-5  # the servos hold the legs
    for name in ("p", "R", "w"):
        assert 1.6 < coarse[name] / fine[name] < 2.4, (name, coarse[name], fine[name])


# ---------------------------------------------------------------- standing and friction
def _stand(plant: MujocoPlant, seconds: float) -> None:
    q0 = plant.state()[S.Q_LEGS].copy()
    for _ in range(int(round(seconds / plant.dt_s))):
        plant.step(plant.hold_joints(q0))


def test_standing_forces_carry_the_weight_evenly_and_penetrate_like_the_hrom():
    plant = MujocoPlant()
    plant.reset(plant.standing_state())
    _stand(plant, 0.5)
    c = plant.contacts()
    weight = plant.husky.weight_N
    assert c["found"].all()
    assert c["force_N"][:, 2].sum() == pytest.approx(weight, rel=1e-3)
    assert np.abs(c["force_N"][:, 2] / (weight / 4) - 1.0).max() < 0.02
    assert np.abs(c["force_N"][:, :2]).max() < 1e-3
    hrom_depth = weight / (4.0 * plant.ground.k_gz)
    assert np.abs(c["depth_m"] / hrom_depth - 1.0).max() < 0.3
    assert abs(plant.state()[S.I_VEL + 2]) < 1e-5  # at rest


def _pushed(fraction: float, settle_s: float, watch_s: float) -> tuple[np.ndarray, np.ndarray, MujocoPlant]:
    """Stand, then push the trunk sideways with ``fraction`` of the friction limit mu_s m g, the force acting at
    the contact points' height (a force at the CoM plus the torque that moves it down there), so that it
    does not tip the robot. Returns, per step of the watch window, the largest contact-point slip speed and
    the body's position."""
    plant = MujocoPlant(ground=GroundParams(mu_s=0.2))
    plant.reset(plant.standing_state())
    _stand(plant, 0.2)
    q0 = plant.state()[S.Q_LEGS].copy()
    force = fraction * plant.ground.mu_s * plant.husky.weight_N
    height = plant.state()[S.I_POS + 2] + plant.params.foot_radius_m  # CoM above the floor plane
    plant.push([0.0, force, 0.0], [height * force, 0.0, 0.0])
    for _ in range(int(round(settle_s / plant.dt_s))):
        plant.step(plant.hold_joints(q0))
    slip, body = [], []
    for _ in range(int(round(watch_s / plant.dt_s))):
        plant.step(plant.hold_joints(q0))
        c = plant.contacts()
        slip.append(np.hypot(c["slip_mps"][:, 0], c["slip_mps"][:, 1]).max())
        body.append(plant.state()[S.POSITION])
    return np.array(slip), np.array(body), plant


def test_pushed_below_the_friction_limit_the_feet_stick():
    """After the push's transient (the body rocks on the soft contacts, decaying over about 0.5 s) the contact
    points do not move and the body does not drift: both below 1e-4 m/s."""
    watch = 0.3
    slip, body, plant = _pushed(0.5, settle_s=0.5, watch_s=watch)
    assert slip.max() < 1e-4
    assert np.linalg.norm(body[-1] - body[0]) / watch < 1e-4
    assert not plant.sliding_feet().any()
    assert plant.contacts()["found"].all()


def test_pushed_above_the_friction_limit_the_feet_slide():
    """At 1.1 of the limit the net force 0.1 mu_s m g accelerates the robot sideways over the floor: it covers
    about 0.1 mu_s g T^2 / 2 in T (the feet chatter as they slide, so the check is on the distance), and the
    feet's contact points slide for most of the time."""
    watch = 0.2
    slip, body, plant = _pushed(1.1, settle_s=0.0, watch_s=watch)
    expected = 0.5 * 0.1 * plant.ground.mu_s * 9.81 * watch**2
    covered = body[-1, 1] - body[0, 1]
    assert 0.6 * expected < covered < 1.4 * expected
    assert np.mean(slip > plant.params.sliding_speed_mps) > 0.6


def test_no_viewer_or_display_is_needed(tmp_path):
    """The plant builds and steps in a process without a display (no DISPLAY, no MUJOCO_GL) and never loads
    MuJoCo's viewer."""
    code = ("import sys\nfrom plant.mujoco import MujocoPlant\np = MujocoPlant()\n"
            "[p.step(p.hold_joints()) for _ in range(10)]\n"
            "assert 'mujoco.viewer' not in sys.modules\nprint('ok', p.contact_forces()[:, 2].sum())\n")
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["PYTHONPATH"] = str(ROOT)
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("ok")
