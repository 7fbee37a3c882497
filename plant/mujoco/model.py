"""The MJCF model of the robot, generated from :class:`plant.params.HuskyParams` (docs/mujoco.md).

Tree (per leg, in the HROM's leg order FR, FL, HR, HL)::

    trunk (free joint; frame origin = the HROM's CoM p_B, axes = R_B)
      <leg>_hip_frontal   at the hip l_h, hinge <leg>_phi about trunk x
        <leg>_hip_sagittal   hinge <leg>_gamma about the (rotated) y
          <leg>_foot        slide <leg>_r along -z: the foot at R_x(phi) R_y(gamma) [0, 0, -r]
                            from the hip, a sphere geom centred there

so that MuJoCo's joint values are the HROM's ``(phi, gamma, r)`` and the sphere centre is the HROM's
foot point (``p_F = p_B + R_B (l_h + l_f)``). The floor plane lies one foot radius below z = 0.

Mass: the trunk carries the robot's mass minus the twelve light leg links, with its centre of mass
and inertia chosen so that the whole robot, legs straight under the hips at ``leg_length``, has
exactly the HROM's mass, centre of mass (the trunk frame origin) and inertia (:func:`trunk_inertial`).

Each joint has a servo (a MuJoCo ``general`` actuator with an affine bias): force
``S (kp (c - q) - kd qd)`` with the set-point ``c`` the controller's target (``plant.mujoco.fast``),
``kp``, ``kd`` the controller's joint gains [1/s^2, 1/s] and ``S`` the joint's inertia at the
nominal pose (:func:`servo_inertias`), so the servo gives the joint the acceleration the controller
asks of the HROM's massless leg.

With actuator limits (:class:`plant.params.ActuatorParams`, docs/plant.md 2d; docs/mujoco.md section 8) the joints
with a finite range get MuJoCo's ``range`` (``limited="true"``, a soft limit constraint with
``solreflimit`` / ``solimplimit`` from :class:`MujocoParams`) and the leg-length servos a finite ``leg_force_max_N``
as their ``forcerange`` (``forcelimited="true"``, symmetric); without limits the text is the one of before, byte for
byte.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError
from ..gait import GaitParams
from ..layout import Layout
from ..params import GRAVITY_MPS2, ActuatorParams, GroundParams, HuskyParams
from ..state import LEG_NAMES
from .params import MujocoParams

N_LINKS_PER_LEG = 3
JOINTS = ("phi", "gamma", "r")
"""Joint names per leg, in MuJoCo's order within a leg (``<leg>_<joint>``)."""

SENSOR = Layout([("found", 1), ("force", 3), ("dist", 1), ("pos", 3), ("normal", 3), ("tangent", 3), ("linvel", 3)])
"""One foot's block of ``mjData.sensordata``: the data of its contact sensor, in MuJoCo's order (the field names
are MuJoCo's ``data`` keywords)."""
SENSOR_FIELDS = SENSOR.names
"""Data of each foot's contact sensor, in MuJoCo's order."""
SENSOR_SIZE = SENSOR.size
"""Numbers per foot in ``mjData.sensordata`` (17)."""
S_FOUND, S_FORCE, S_DIST = SENSOR.offset("found"), SENSOR.offset("force"), SENSOR.offset("dist")
S_POS, S_NORMAL = SENSOR.offset("pos"), SENSOR.offset("normal")
S_TANGENT, S_LINVEL = SENSOR.offset("tangent"), SENSOR.offset("linvel")
"""Offsets of the fields within one foot's block."""


@dataclass(frozen=True)
class TrunkInertial:
    """Mass properties of the trunk body (trunk frame) that make the whole robot the HROM's body.

    Attributes
    ----------
    mass_kg : float
    com_m : ndarray (3,)
        Trunk centre of mass in the trunk frame [m].
    inertia_kgm2 : ndarray (3, 3)
        Trunk inertia about its own centre of mass, trunk axes [kg m^2].
    """

    mass_kg: float
    com_m: np.ndarray
    inertia_kgm2: np.ndarray


def _nominal_link_positions(husky: HuskyParams) -> np.ndarray:
    """Centres of the leg links at the nominal pose (legs straight down, length ``leg_length``), trunk frame
    (12, 3) [m]."""
    out = []
    for hip in np.asarray(husky.hip_offsets):
        foot = hip + np.array([0.0, 0.0, -husky.leg_length])
        out.extend([hip, hip, foot])
    return np.array(out)


def _point_inertia(mass: float, d: np.ndarray) -> np.ndarray:
    return mass * (float(d @ d) * np.eye(3) - np.outer(d, d))


def trunk_inertial(husky: HuskyParams, params: MujocoParams) -> TrunkInertial:
    """The trunk's mass, CoM and inertia for which the whole robot at the nominal pose is the HROM's body.

    Raises
    ------
    InputError
        If the leg links are too heavy for that (the trunk would need a non-positive mass or an
        inertia that is not physical).
    """
    links = _nominal_link_positions(husky)
    m_l = params.link_mass_kg
    mass = husky.mass - m_l * len(links)
    if mass <= 0.0:
        raise InputError("MujocoParams.link_mass_kg", m_l,
                         f"links lighter than {husky.mass / len(links):.4g} kg in total per link")
    com = -m_l * links.sum(axis=0) / mass
    target = np.diag(np.asarray(husky.inertia, dtype=float))
    legs = sum(params.link_inertia_kgm2 * np.eye(3) + _point_inertia(m_l, d) for d in links)
    inertia = target - legs - _point_inertia(mass, com)
    inertia = 0.5 * (inertia + inertia.T)
    moments = np.linalg.eigvalsh(inertia)
    if moments[0] <= 0.0 or 2.0 * moments.max() > moments.sum() + 1e-12:
        raise InputError("MujocoParams.link_mass_kg", m_l,
                         "leg links light enough that the trunk keeps a physical inertia "
                         f"(the HROM inertia {np.asarray(husky.inertia).tolist()} kg m^2 "
                         f"minus the legs' leaves moments {moments.tolist()})")
    return TrunkInertial(mass_kg=float(mass), com_m=com, inertia_kgm2=inertia)


def servo_inertias(husky: HuskyParams, params: MujocoParams) -> np.ndarray:
    """Joint inertia ``S`` of ``(phi, gamma, r)`` at the nominal pose, trunk held (3,) [kg m^2, kg m^2, kg].

    ``phi`` turns all three links (the foot link at ``leg_length`` from the axis), ``gamma`` the
    sagittal and foot links, ``r`` the foot link; each plus its armature. These are the diagonal
    entries of MuJoCo's joint-space inertia for the leg joints at that pose (tested).
    """
    m_l, i_l, length = params.link_mass_kg, params.link_inertia_kgm2, husky.leg_length
    return np.array([params.hinge_armature_kgm2 + 3.0 * i_l + m_l * length**2,
                     params.hinge_armature_kgm2 + 2.0 * i_l + m_l * length**2,
                     params.slide_armature_kg + m_l])


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _joint_limit(joint: int, actuators: ActuatorParams | None, params: MujocoParams) -> str:
    """The attributes of joint kind ``joint`` (0 phi, 1 gamma, 2 r) for its range in ``actuators`` ('' without a
    finite range: an unlimited joint, as without actuator limits)."""
    if actuators is None or not actuators.enabled:
        return ""
    low, high = (actuators.hip_frontal_rad, actuators.hip_sagittal_rad, actuators.leg_length_m)[joint]
    if not (np.isfinite(low) or np.isfinite(high)):
        return ""
    low = low if np.isfinite(low) else -1e10  # MuJoCo's range takes no inf: one side open
    high = high if np.isfinite(high) else 1e10
    return (f' limited="true" range="{float(low)!r} {float(high)!r}" '
            f'solreflimit="{params.limit_timeconst_s!r} 1.0" '
            f'solimplimit="{params.limit_impedance!r} {params.limit_impedance!r} 0.001 0.5 2"')


def _servo_limit(joint: int, actuators: ActuatorParams | None) -> str:
    """The leg-length servo's force range for a finite ``leg_force_max_N`` ('' otherwise, and for the hips)."""
    if joint != 2 or actuators is None or not actuators.enabled or not np.isfinite(actuators.leg_force_max_N):
        return ""
    f = float(actuators.leg_force_max_N)
    return f' forcelimited="true" forcerange="{-f!r} {f!r}"'


def _leg_lines(leg: str, hip: np.ndarray, params: MujocoParams, link_inertial: str,
               actuators: ActuatorParams | None) -> list[str]:
    """The MJCF lines of leg ``leg``'s three bodies (hinge phi, hinge gamma, slide r and the foot sphere)."""
    return [
        f'      <body name="{leg}_hip_frontal" pos="{_fmt(hip)}">',
        f'        <joint name="{leg}_phi" type="hinge" axis="1 0 0" armature="{params.hinge_armature_kgm2!r}"'
        f'{_joint_limit(0, actuators, params)}/>',
        f'        {link_inertial}',
        f'        <body name="{leg}_hip_sagittal">',
        f'          <joint name="{leg}_gamma" type="hinge" axis="0 1 0" '
        f'armature="{params.hinge_armature_kgm2!r}"{_joint_limit(1, actuators, params)}/>',
        f'          {link_inertial}',
        f'          <body name="{leg}_foot">',
        f'            <joint name="{leg}_r" type="slide" axis="0 0 -1" armature="{params.slide_armature_kg!r}"'
        f'{_joint_limit(2, actuators, params)}/>',
        f'            {link_inertial}',
        f'            <geom name="{leg}_foot" type="sphere" size="{params.foot_radius_m!r}" '
        'contype="0" conaffinity="0"/>',
        '          </body>',
        '        </body>',
        '      </body>',
    ]


def build_mjcf(husky: HuskyParams, ground: GroundParams, gait: GaitParams, dt_s: float,
               params: MujocoParams | None = None, actuators: ActuatorParams | None = None) -> str:
    """MJCF text of the robot on a flat floor.

    Parameters
    ----------
    husky : HuskyParams
        Body and leg geometry (mass, inertia, hips, nominal leg length).
    ground : GroundParams
        Only ``mu_s`` is used: MuJoCo's Coulomb coefficient (one coefficient for sticking and sliding).
    gait : GaitParams
        ``joint_kp_1ps2``, ``joint_kd_1ps``: the controller's joint gains, scaled into the servos.
    dt_s : float
        Physics step [s].
    params : MujocoParams, optional
    actuators : ActuatorParams, optional
        The joint ranges (MuJoCo's soft joint limits) and the leg force limit (the leg servos' ``forcerange``);
        None or without a finite limit: the model without limits.

    Returns
    -------
    str
    """
    params = MujocoParams() if params is None else params
    trunk = trunk_inertial(husky, params)
    S = servo_inertias(husky, params)
    kp, kd = gait.joint_kp_1ps2, gait.joint_kd_1ps
    inertia = trunk.inertia_kgm2
    full_inertia_kgm2 = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    mu = ground.mu_s
    rf = params.foot_radius_m
    # the floor-foot contacts are explicit pairs (the geoms themselves collide with nothing), so that the
    # friction rows get their own solref (solreffriction) besides the normal row's
    pair = (f'condim="3" friction="{mu!r} {mu!r} 0 0 0" '
            f'solref="{params.solref_timeconst_s!r} {params.solref_dampratio!r}" '
            f'solreffriction="{params.friction_timeconst_s!r} 1.0"')
    link_inertial = (f'<inertial pos="0 0 0" mass="{params.link_mass_kg!r}" '
                     f'diaginertia="{_fmt([params.link_inertia_kgm2] * 3)}"/>')
    lines = [
        '<mujoco model="husky_hrom">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{float(dt_s)!r}" gravity="{_fmt(GRAVITY_MPS2)}" integrator="{params.integrator}" '
        f'cone="{params.cone}" impratio="{params.impratio!r}" noslip_iterations="{params.noslip_iterations}" '
        f'noslip_tolerance="{params.noslip_tolerance!r}" '
        f'iterations="{params.solver_iterations}" tolerance="{params.solver_tolerance!r}"/>',
        '  <worldbody>',
        f'    <geom name="floor" type="plane" size="0 0 1" pos="0 0 {-rf!r}" contype="0" conaffinity="0"/>',
        f'    <body name="trunk" pos="0 0 {husky.leg_length!r}">',
        '      <freejoint name="root"/>',
        f'      <inertial pos="{_fmt(trunk.com_m)}" mass="{trunk.mass_kg!r}" '
        f'fullinertia="{_fmt(full_inertia_kgm2)}"/>',
    ]
    for leg, hip in zip(LEG_NAMES, np.asarray(husky.hip_offsets)):
        lines += _leg_lines(leg, hip, params, link_inertial, actuators)
    lines += ['    </body>', '  </worldbody>', '  <contact>']
    lines += [f'    <pair name="{leg}_floor" geom1="floor" geom2="{leg}_foot" {pair}/>' for leg in LEG_NAMES]
    lines += ['  </contact>', '  <actuator>']
    for leg in LEG_NAMES:
        for j, joint in enumerate(JOINTS):
            gain = S[j] * kp
            lines.append(f'    <general name="{leg}_{joint}_servo" joint="{leg}_{joint}" gaintype="fixed" '
                         f'biastype="affine" gainprm="{_fmt([gain])}" biasprm="0 {_fmt([-gain, -S[j] * kd])}"'
                         f'{_servo_limit(j, actuators)}/>')
    lines += ['  </actuator>', '  <sensor>']
    data = " ".join(SENSOR_FIELDS)
    for leg in LEG_NAMES:
        lines.append(f'    <contact name="{leg}_contact" geom1="floor" geom2="{leg}_foot" num="1" data="{data}"/>')
    lines += ['  </sensor>', '</mujoco>', '']
    return "\n".join(lines)
