"""Parameters of the MuJoCo model of the robot that the HROM does not have (docs/mujoco.md).

The robot itself (mass, inertia, hips, leg length) and the ground's friction coefficient come from
:class:`plant.params.HuskyParams` and :class:`plant.params.GroundParams`; what is here exists only
because MuJoCo needs it: leg links with mass, joint armature, a foot radius, and the contact and
solver options. Every default says why it was chosen (measured in docs/mujoco.md).
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import validation as check
from ..exceptions import InputError

CONES = ("elliptic", "pyramidal")
"""MuJoCo friction cones (``MujocoParams.cone``)."""
INTEGRATORS = ("implicitfast", "Euler", "implicit", "RK4")
"""MuJoCo integrators (``MujocoParams.integrator``)."""


@dataclass(frozen=True)
class MujocoParams:
    """Options of the MuJoCo plant (SI units).

    Attributes
    ----------
    foot_radius_m : float
        Radius of the sphere foot [m]. Its centre is the HROM's point foot; the floor plane is placed
        one radius below z = 0, so the sphere touches it exactly when the HROM foot reaches z = 0.
        Small (1 mm): a sticking sphere rolls as its leg turns, moving its centre by radius x leg
        rotation (with 1 cm, 8 mm/s in a trot, ten times the HROM's foot speed).
    link_mass_kg : float
        Mass of each of the three leg links (hip frontal, hip sagittal, foot) [kg]. MuJoCo needs a
        mass on every moving body; the HROM's legs are massless. The trunk's mass, centre of mass
        and inertia are reduced so that the whole robot, legs straight under the hips at
        ``leg_length``, has exactly the HROM's mass, CoM and inertia (``plant.mujoco.model``).
        Default 0.005 kg: the legs then carry 20 % of the roll and 10 % of the pitch inertia at
        that pose (with 0.02 kg they would carry 73 % of the roll inertia, and the trunk left over
        would violate the triangle inequality: not a rigid body).
    link_inertia_kgm2 : float
        Principal moment of each leg link about its own centre [kg m^2] (a small sphere).
    hinge_armature_kgm2 : float
        Armature of the hip hinges [kg m^2]: a rotor inertia seen only by the joint (it does not
        load the trunk). It gives the massless-leg servo an inertia to act on; the servo gains
        scale with it (``plant.mujoco.model.servo_inertias``).
    slide_armature_kg : float
        Armature of the leg-length slide [kg]. Default 0.05 kg: the stance leg's servo stiffness
        is this inertia (plus the link) times the controller's ``joint_kp``, 8.6e4 N/m, stiff
        against the 8e3 N/m ground, so the leg compresses 0.25 mm under a trot load.
    solref_timeconst_s : float
        Contact ``solref`` time constant [s] (with ``solref_dampratio``). MuJoCo's soft contact
        scales with the contact's effective mass (here the foot link and the slide armature), so
        it is set by measurement: 0.019 s gives a standing penetration of 1.29 mm, the HROM's
        ``weight / (4 k_gz)`` being 1.32 mm (docs/mujoco.md).
    solref_dampratio : float
        Contact ``solref`` damping ratio [-] (1: critical).
    friction_timeconst_s : float
        ``solreffriction`` time constant of the friction rows [s] (damping ratio 1). MuJoCo's
        contact acceleration leaves out the term of the moving contact Jacobian (``dJ/dt qd``); the
        friction rows' reference ``-b v`` with ``b = 2 / (d tc)`` then leaves a sticking foot of a
        moving leg creeping at ``(dJ/dt qd) / b``: with the normal row's 0.019 s, about 1.3 mm/s in
        a trot. A short time constant makes ``b`` large; too short (0.5 ms) and sliding feet chatter.
        0.002 s: in the ``short`` trot 84 friction-limit rows (0.019 s: 3474), a foot pushed at 1.1
        of the limit slides at the Coulomb rate (docs/mujoco.md).
    impratio : float
        Ratio of the frictional to the normal constraint impedance [-]. Larger values make the
        friction constraint harder (less creep of a sticking foot); measured with noslip in
        docs/mujoco.md.
    noslip_iterations : int
        Iterations of MuJoCo's noslip post-processor, which removes the soft-constraint creep of
        sticking contacts: a standing robot pushed at half the friction limit creeps 0.0012 mm/s with
        it, 0.036 mm/s without it (0.36 mm/s at impratio 1; docs/mujoco.md).
    noslip_tolerance : float
        Tolerance of the noslip iterations [-] (MuJoCo's default).
    integrator : {"Euler", "implicitfast", "implicit", "RK4"}
        MuJoCo's integrator. Euler (semi-implicit; the servo damping explicit, stable here with
        ``joint_kd dt = 0.25``): the constraint solver then predicts the next velocity exactly, so
        noslip holds a sticking foot. With ``implicitfast`` the servo damping is integrated
        implicitly after the constraint solve, which the noslip step does not see: sticking feet
        of moving legs creep (docs/mujoco.md).
    cone : {"elliptic", "pyramidal"}
        MuJoCo's friction cone. Elliptic (default): the isotropic cone ``|u_t| <= mu u_z``. The
        pyramidal one creeps at half the limit (0.38 mm/s at impratio 10, 3.9 at 1) and slides too
        far above it (2.2-2.6x the Coulomb distance; docs/mujoco.md).
    solver_iterations : int
        Main constraint solver (Newton) iterations per step.
    solver_tolerance : float
        Main solver tolerance [-].
    limit_timeconst_s : float
        ``solreflimit`` time constant of the joint limits [s] (damping ratio 1), used only with ``[actuators]``
        joint ranges. MuJoCo's joint limits are soft constraints; MuJoCo's own default (0.02 s) lets a servo that
        drives a joint at its stop push it far past the bound, so the stops are made as hard as MuJoCo allows:
        0.0002 s, twice the 1e-4 s physics step (MuJoCo raises a shorter one to ``2 timestep``). The overshoot
        past the bound is measured in docs/mujoco.md section 8.
    limit_impedance : float
        ``solimplimit`` impedance of the joint limits, ``dmin = dmax`` in (0, 1) [-]: the share of the limit's
        reference acceleration that MuJoCo enforces (the rest of the unconstrained acceleration leaks through).
        0.99 (MuJoCo's default 0.95; docs/mujoco.md section 8).
    sliding_speed_mps : float
        A loaded contact counts as sliding when its contact point moves over the ground faster than
        this [m/s] (the HROM's Stribeck velocity, 1 mm/s; a sticking foot of the standing robot
        creeps about 1e-6 m/s).
    """

    foot_radius_m: float = 0.001
    link_mass_kg: float = 0.005
    link_inertia_kgm2: float = 1e-7
    hinge_armature_kgm2: float = 0.01
    slide_armature_kg: float = 0.05
    solref_timeconst_s: float = 0.019
    solref_dampratio: float = 1.0
    friction_timeconst_s: float = 0.002
    impratio: float = 10.0
    noslip_iterations: int = 10
    noslip_tolerance: float = 1e-6
    cone: str = "elliptic"
    integrator: str = "Euler"
    solver_iterations: int = 100
    solver_tolerance: float = 1e-8
    sliding_speed_mps: float = 1e-3
    limit_timeconst_s: float = 0.0002
    limit_impedance: float = 0.99

    def __post_init__(self) -> None:
        for name, unit in (("foot_radius_m", "m"), ("link_mass_kg", "kg"), ("link_inertia_kgm2", "kg m^2"),
                           ("hinge_armature_kgm2", "kg m^2"), ("slide_armature_kg", "kg"),
                           ("solref_timeconst_s", "s"), ("solref_dampratio", ""), ("friction_timeconst_s", "s"),
                           ("impratio", ""), ("solver_tolerance", ""), ("noslip_tolerance", ""),
                           ("sliding_speed_mps", "m/s"), ("limit_timeconst_s", "s")):
            object.__setattr__(self, name, check.positive(f"MujocoParams.{name}", getattr(self, name), unit))
        for name, low in (("noslip_iterations", 0), ("solver_iterations", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise InputError(f"MujocoParams.{name}", value, f"an integer >= {low}")
        d = self.limit_impedance
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not 0.0 < d < 1.0:
            raise InputError("MujocoParams.limit_impedance", d, "a number in (0, 1)")
        object.__setattr__(self, "limit_impedance", float(d))
        if not isinstance(self.integrator, str) or self.integrator not in INTEGRATORS:
            raise InputError("MujocoParams.integrator", self.integrator, f"one of: {', '.join(INTEGRATORS)}")
        if not isinstance(self.cone, str) or self.cone not in CONES:
            raise InputError("MujocoParams.cone", self.cone, f"one of: {', '.join(CONES)}")
