"""The robot on MuJoCo as one object: :class:`MujocoPlant`, in the closed loop the HROM's counterpart.

It takes the controller's leg input (the joint accelerations ``u_L`` of the massless-leg HROM; the
joint servos turn them into forces, ``plant.mujoco.model``), steps MuJoCo, and reports the state in
the HROM's layout (:mod:`plant.state`), the feet and each foot's contact force from MuJoCo's own
contact solution. Nothing here opens a viewer or needs a display.
"""

from __future__ import annotations

import ctypes
import os

import numpy as np

from plant import kinematics_fast, params_fast

from .. import state as S
from .. import validation as check
from ..exceptions import InputError, SolverError
from ..gait import GaitParams
from ..hrom import HROM
from ..params import ActuatorParams, GroundParams, HuskyParams
from . import convert
from . import fast as mf
from . import model as M
from .params import MujocoParams


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - mujoco is a dependency
        raise InputError("plant.backend", "mujoco", f"the mujoco package installed ({exc})") from None
    return mujoco


_STEP_ADDRESS: int | None = None


def mj_step_address() -> int:
    """Address of ``mj_step`` in the ``libmujoco`` the ``mujoco`` package loaded (for compiled callers)."""
    global _STEP_ADDRESS
    if _STEP_ADDRESS is None:
        mujoco = _mujoco()
        folder = os.path.dirname(mujoco.__file__)
        names = sorted(n for n in os.listdir(folder) if n.startswith("libmujoco"))
        if not names:  # pragma: no cover - every mujoco wheel ships the library beside the package
            raise InputError("plant.backend", "mujoco", f"a libmujoco shared library in {folder}")
        lib = ctypes.CDLL(os.path.join(folder, names[0]))
        _STEP_ADDRESS = int(ctypes.cast(lib.mj_step, ctypes.c_void_p).value)
    return _STEP_ADDRESS


class MujocoPlant:
    """The robot of :class:`plant.params.HuskyParams` simulated by MuJoCo.

    Parameters
    ----------
    husky : HuskyParams, optional
    ground : GroundParams, optional
        Only ``mu_s`` is used (MuJoCo's Coulomb coefficient).
    gait : GaitParams, optional
        The controller's joint gains set the servos (``joint_kp_1ps2``, ``joint_kd_1ps``).
    dt_s : float
        Physics step [s] (default 1e-4, the HROM's).
    params : MujocoParams, optional
    actuators : ActuatorParams, optional
        Actuator limits (docs/plant.md 2d, docs/mujoco.md section 8): the joint ranges as MuJoCo's soft joint
        limits, the leg force limit as the leg servos' ``forcerange``, the rate and acceleration limits on ``u_L``
        by the HROM's own clipping kernel. None, or limits all infinite: the plant without limits, bit for bit.
        With limits, :attr:`limits_hit` holds the last step's limit bits.

    Notes
    -----
    The state lives in MuJoCo's ``mjData``; :meth:`state` returns it in the HROM layout
    (STATE_SIZE,): joints, ``R_B`` row-major, ``p_B``, ``v_B`` (world), ``w_B`` (body frame), then
    the contact part: the contact points (x, y) as "anchors" and per foot the distance its contact
    point moved over the floor while loaded (the sliding odometer).
    """

    def __init__(self, husky: HuskyParams | None = None, ground: GroundParams | None = None,
                 gait: GaitParams | None = None, dt_s: float = 1e-4, params: MujocoParams | None = None,
                 actuators: ActuatorParams | None = None) -> None:
        husky = HuskyParams() if husky is None else husky
        ground = GroundParams() if ground is None else ground
        gait = GaitParams() if gait is None else gait
        params = MujocoParams() if params is None else params
        for name, value, cls in (("husky", husky, HuskyParams), ("ground", ground, GroundParams),
                                 ("gait", gait, GaitParams), ("params", params, MujocoParams)):
            if not isinstance(value, cls):
                raise InputError(name, value, f"a {cls.__name__} instance")
        if actuators is not None and not isinstance(actuators, ActuatorParams):
            raise InputError("actuators", actuators, "an ActuatorParams instance or None")
        self.actuators = actuators
        self.limited = actuators is not None and actuators.enabled
        self.husky, self.ground, self.gait, self.params = husky, ground, gait, params
        self.dt_s = check.positive("dt_s", dt_s, "s")
        mujoco = _mujoco()
        self.mjcf = M.build_mjcf(husky, ground, gait, self.dt_s, params, actuators if self.limited else None)
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        self.data = mujoco.MjData(self.model)
        self._mujoco = mujoco
        # NumPy views of mjData's buffers (fixed for the life of the data)
        self.qpos, self.qvel, self.ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        self.sensordata = self.data.sensordata
        if (self.qpos.shape, self.qvel.shape, self.ctrl.shape, self.sensordata.shape) != (
                (convert.NQ,), (convert.NV,), (convert.NU,), (4 * M.SENSOR_SIZE,)):  # pragma: no cover
            raise InputError("MujocoPlant.model", self.model, "the model of plant.mujoco.model")
        self.servo_inertias = M.servo_inertias(husky, params)
        self.body_array, _ = params_fast.pack_params(husky, ground, actuators)
        self._limits_hit = np.zeros(S.N_LEGS, dtype=np.int64)
        self._scratch = np.zeros((3, S.INPUT_SIZE))
        self._kp, self._kd = gait.joint_kp_1ps2, gait.joint_kd_1ps
        self._x = np.zeros(S.STATE_SIZE)
        self._contact = np.zeros((4, mf.N_CONTACT))
        self._trunk = self._mujoco.mj_name2id(self.model, self._mujoco.mjtObj.mjOBJ_BODY, "trunk")
        self.reset(self.standing_state())

    def __repr__(self) -> str:
        return (f"MujocoPlant(husky={self.husky!r}, ground={self.ground!r}, dt_s={self.dt_s!r}, "
                f"params={self.params!r}, actuators={self.actuators!r})")

    # ------------------------------------------------------------------ state
    def standing_state(self, height: float | None = None, *, preload: bool = True) -> np.ndarray:
        """The HROM's standing state (:meth:`plant.hrom.HROM.standing_state`): level, at rest, feet under the hips."""
        return HROM(self.husky, self.ground, backend="reference").standing_state(height, preload=preload)

    def reset(self, x) -> None:
        """Put MuJoCo in the HROM-layout state ``x`` (STATE_SIZE,): joints, attitude, position, velocities.

        The contact part of ``x`` is kept as the odometers' start (the anchors are recomputed).
        Runs ``mj_forward`` so that :meth:`contacts` describes this state.
        """
        x = check.array("x", x, (S.STATE_SIZE,))
        qpos, qvel = convert.mujoco_coordinates(x)
        self._mujoco.mj_resetData(self.model, self.data)
        self.qpos[:] = qpos
        self.qvel[:] = qvel
        self._mujoco.mj_forward(self.model, self.data)
        self._x[:] = x
        mf.hrom_state_into(self.qpos, self.qvel, self._x)
        mf.contact_into(self.sensordata, self._contact)

    def state(self) -> np.ndarray:
        """The current state in the HROM layout (STATE_SIZE,) (a copy)."""
        return self._x.copy()

    @property
    def live_state(self) -> np.ndarray:
        """The state array itself (STATE_SIZE,), which :meth:`step` and the compiled kernels update in place
        (for the closed loop; do not write to it except through :meth:`reset`)."""
        return self._x

    @property
    def contact_array(self) -> np.ndarray:
        """The contact summary of the last step (4, ``fast.N_CONTACT``), updated in place (see :meth:`contacts`)."""
        return self._contact

    @property
    def time_s(self) -> float:
        """MuJoCo's simulation time since the last :meth:`reset` [s]."""
        return float(self.data.time)

    # ------------------------------------------------------------------ stepping
    def step(self, u_L=None) -> None:
        """One physics step of ``dt_s`` with the joint servos driven by the joint accelerations ``u_L``.

        Parameters
        ----------
        u_L : array_like (12,), optional
            ``[phidd(4), gammadd(4), rdd(4)]`` [rad/s^2, m/s^2] as the controller computes them for
            the HROM's massless legs; zero if omitted (the servos then only damp the joints).
        """
        u = np.zeros(S.INPUT_SIZE) if u_L is None else check.array("u_L", u_L, (S.INPUT_SIZE,))
        if self.limited:
            self.body_array[params_fast.B_LIMITS:params_fast.B_LIMITS + S.N_LEGS] = 0.0
            mf.physics_step_limited(self.handles(), self.qpos, self.qvel, self.ctrl, self.sensordata, self._x, u,
                                    self._kp, self._kd, self.dt_s, self._contact, self.body_array,
                                    self.servo_inertias, *self.force_buffers(), self._scratch)
            self._limits_hit[:] = self.body_array[params_fast.B_LIMITS:params_fast.B_LIMITS + S.N_LEGS]
        else:
            mf.physics_step(self.handles(), self.qpos, self.qvel, self.ctrl, self.sensordata, self._x, u,
                            self._kp, self._kd, self.dt_s, self._contact)
        if not np.all(np.isfinite(self._x)):
            raise SolverError(f"MuJoCo's state became non-finite at t = {self.time_s:.6g} s (the simulation diverged)")

    @property
    def limits_hit(self) -> np.ndarray:
        """The limit bits per leg of the last :meth:`step` (4,) int (1 leg force, 2 joint stop, 4 rate, 8
        acceleration; :data:`plant.actuators.LIMIT_YIELD` ...); zeros without limits."""
        return self._limits_hit.copy()

    def force_buffers(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """MuJoCo's ``qfrc_constraint``, ``qfrc_passive``, ``qfrc_bias`` (18,) each: views of ``mjData`` (the last
        step's), which the limited kernels read (:func:`plant.mujoco.fast.physics_step_limited`)."""
        return self.data.qfrc_constraint, self.data.qfrc_passive, self.data.qfrc_bias

    def joint_loads(self) -> np.ndarray:
        """The load on each leg joint (12,) [N m, N], HROM order: MuJoCo's generalised constraint + passive - bias
        force of the last step (what the servo holds beyond the motion it drives; docs/mujoco.md section 8)."""
        out = np.empty(S.INPUT_SIZE)
        mf.joint_loads_into(*self.force_buffers(), out)
        return out

    def servo_forces(self) -> np.ndarray:
        """The force of each joint's servo over the last step (12,) [N m, N], HROM order ``phi(4), gamma(4), r(4)``
        (MuJoCo's ``actuator_force``: after its ``forcerange``)."""
        f = np.asarray(self.data.actuator_force, dtype=float)
        return np.array([f[convert.leg_joint_index(leg, j)] for j in range(3) for leg in range(S.N_LEGS)])

    def hold_joints(self, q_target=None) -> np.ndarray:
        """Joint accelerations ``u_L`` (12,) that servo the legs to ``q_target`` (12,) at rest (default: the current
        joints)."""
        q_target = self._x[S.Q_LEGS] if q_target is None else check.array("q_target", q_target, (12,))
        return self._kp * (q_target - self._x[S.Q_LEGS]) - self._kd * self._x[S.QD_LEGS]

    def handles(self) -> np.ndarray:
        """``[address of mj_step, of the mjModel, of the mjData]`` for the compiled kernels
        (:mod:`plant.mujoco.fast`)."""
        return mf.handles_array(mj_step_address(), self.model._address, self.data._address)

    def push(self, force_N=None, torque_Nm=None) -> None:
        """Apply a constant external force (world frame, at the trunk's frame origin = the CoM) and torque from now
        on."""
        force = np.zeros(3) if force_N is None else check.array("force_N", force_N, (3,))
        torque = np.zeros(3) if torque_Nm is None else check.array("torque_Nm", torque_Nm, (3,))
        # mjData.xfrc_applied acts at the body's centre of mass; move the force to the frame origin
        com = self.data.xipos[self._trunk] - self.data.xpos[self._trunk]
        self.data.xfrc_applied[self._trunk, :3] = force
        self.data.xfrc_applied[self._trunk, 3:] = torque + np.cross(-com, force)

    # ------------------------------------------------------------------ feet and contacts
    def foot_positions(self) -> np.ndarray:
        """Foot (sphere centre) positions, world (4, 3) [m]: the HROM's kinematics of the current joints."""
        out = np.empty((4, 3))
        kinematics_fast.foot_positions(self._x, self.body_array, out)
        return out

    def foot_velocities(self) -> np.ndarray:
        """Foot (sphere centre) velocities, world (4, 3) [m/s]."""
        out = np.empty((4, 3))
        kinematics_fast.foot_velocities(self._x, self.body_array, out)
        return out

    def contacts(self) -> dict[str, np.ndarray]:
        """Each foot's contact as MuJoCo solved it for the last step (evaluated at the state that step started from).

        After :meth:`reset`: at the reset state. Returns ``found`` (4,) bool, ``force_N`` (4, 3) (force
        of the floor on the foot, world), ``slip_mps`` (4, 3) (the contact point's velocity over the
        floor), ``point_m`` (4, 3), ``depth_m`` (4,) (penetration).
        """
        c = self._contact
        return {"found": c[:, mf.C_FOUND] > 0.0, "force_N": c[:, mf.C_FORCE:mf.C_FORCE + 3].copy(),
                "slip_mps": c[:, mf.C_SLIP:mf.C_SLIP + 3].copy(), "point_m": c[:, mf.C_POINT:mf.C_POINT + 3].copy(),
                "depth_m": c[:, mf.C_DEPTH].copy()}

    def contact_forces(self) -> np.ndarray:
        """Force of the floor on each foot, world (4, 3) [N] (:meth:`contacts`)."""
        return self._contact[:, mf.C_FORCE:mf.C_FORCE + 3].copy()

    def sliding_feet(self) -> np.ndarray:
        """(4,) bool: the foot is loaded and its contact point moves over the floor faster than
        ``sliding_speed_mps``."""
        c = self._contact
        speed = np.hypot(c[:, mf.C_SLIP], c[:, mf.C_SLIP + 1])
        return (c[:, mf.C_FORCE + 2] > 0.0) & (speed > self.params.sliding_speed_mps)

    def total_mass_kg(self) -> float:
        """Mass of the whole MuJoCo robot [kg] (the HROM's mass by construction)."""
        return float(self.model.body_subtreemass[self._trunk])
