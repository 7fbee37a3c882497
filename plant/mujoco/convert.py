"""Between MuJoCo's arrays and the HROM's state layout (readable NumPy reference; docs/mujoco.md).

:mod:`plant.mujoco.fast` holds the compiled twins (``tests/plant/mujoco/test_plant.py`` holds them equal).

MuJoCo's generalised coordinates of the model of :mod:`plant.mujoco.model`:

* ``qpos`` (19,): the free joint ``[p_B (3), quaternion (w, x, y, z) (4)]``, then per leg in the
  order FR, FL, HR, HL ``[phi, gamma, r]``;
* ``qvel`` (18,): the free joint ``[v_B (3, world frame), w_B (3, trunk frame)]``, then per leg
  ``[phid, gammad, rd]``.

The HROM's state (:mod:`plant.state`) orders the joints joint-major (``phi(4), gamma(4), r(4)``),
stores ``R_B`` row-major and ``w_B`` in the body frame, as MuJoCo's free joint does; so the mapping is
the quaternion <-> rotation matrix and a reordering of the joints.

Contact sensors (one per foot, ``model.SENSOR_FIELDS``): the force is given in the contact frame
``[normal, tangent, normal x tangent]``, the normal pointing from the floor to the foot, and is the
force of the floor on the foot; ``linvel`` is the foot's velocity relative to the floor at the
contact point in the same frame: its tangential part is how fast the contact point slides.
"""

from __future__ import annotations

import numpy as np

from .. import state as S
from ..layout import Layout
from . import model as M

QPOS = Layout([("position_m", 3), ("quaternion", 4), ("legs", 12)])
"""MuJoCo's ``qpos`` of the model: the free joint (``p_B``, the quaternion ``(w, x, y, z)``), then the legs."""
QVEL = Layout([("velocity_mps", 3), ("omega_radps", 3), ("legs", 12)])
"""MuJoCo's ``qvel`` of the model: the free joint (``v_B`` world, ``w_B`` trunk frame), then the legs."""
NQ, NV, NU = QPOS.size, QVEL.size, 12
"""Sizes of ``qpos``, ``qvel`` and ``ctrl`` of the model."""
Q_POS, Q_QUAT, Q_LEGS0 = QPOS.offset("position_m"), QPOS.offset("quaternion"), QPOS.offset("legs")
V_VEL, V_OMEGA, V_LEGS0 = QVEL.offset("velocity_mps"), QVEL.offset("omega_radps"), QVEL.offset("legs")
"""Offsets in ``qpos`` and ``qvel`` (``*_LEGS0``: the first leg joint)."""


def quaternion_to_rotation(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of the unit quaternion ``(w, x, y, z)`` (normalised first)."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of the rotation matrix ``R`` (3, 3) (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    diag = (trace, R[0, 0], R[1, 1], R[2, 2])
    k = int(np.argmax(diag))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 - R[0, 0] + R[1, 1] - R[2, 2])
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    else:
        s = 2.0 * np.sqrt(1.0 - R[0, 0] - R[1, 1] + R[2, 2])
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return q if q[0] >= 0.0 else -q


def leg_joint_index(leg: int, joint: int) -> int:
    """Index of joint ``joint`` (0 phi, 1 gamma, 2 r) of ``leg`` among MuJoCo's 12 leg joints (leg-major)."""
    return 3 * leg + joint


def hrom_state(qpos: np.ndarray, qvel: np.ndarray, contact: np.ndarray | None = None) -> np.ndarray:
    """The HROM-layout state (STATE_SIZE,) of MuJoCo's ``qpos`` (19,) and ``qvel`` (18,).

    ``contact`` (12,): the contact part (anchors, odometers) to carry over; zero if omitted.
    """
    qpos = np.asarray(qpos, dtype=float)
    qvel = np.asarray(qvel, dtype=float)
    x = np.zeros(S.STATE_SIZE)
    for leg in range(4):
        for j in range(3):
            x[4 * j + leg] = qpos[Q_LEGS0 + leg_joint_index(leg, j)]
            x[S.I_QD + 4 * j + leg] = qvel[V_LEGS0 + leg_joint_index(leg, j)]
    x[S.ROTATION] = quaternion_to_rotation(qpos[QPOS.slice("quaternion")]).ravel()
    x[S.POSITION] = qpos[QPOS.slice("position_m")]
    x[S.VELOCITY] = qvel[QVEL.slice("velocity_mps")]
    x[S.OMEGA] = qvel[QVEL.slice("omega_radps")]
    if contact is not None:
        x[S.CONTACT] = contact
    return x


def mujoco_coordinates(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's ``(qpos (19,), qvel (18,))`` of the HROM-layout state ``x`` (its first 42 entries)."""
    x = np.asarray(x, dtype=float)
    qpos = np.zeros(NQ)
    qvel = np.zeros(NV)
    qpos[QPOS.slice("position_m")] = x[S.POSITION]
    qpos[QPOS.slice("quaternion")] = rotation_to_quaternion(x[S.ROTATION].reshape(3, 3))
    qvel[QVEL.slice("velocity_mps")] = x[S.VELOCITY]
    qvel[QVEL.slice("omega_radps")] = x[S.OMEGA]
    for leg in range(4):
        for j in range(3):
            qpos[Q_LEGS0 + leg_joint_index(leg, j)] = x[4 * j + leg]
            qvel[V_LEGS0 + leg_joint_index(leg, j)] = x[S.I_QD + 4 * j + leg]
    return qpos, qvel


def servo_setpoints(x: np.ndarray, u_L: np.ndarray, kp: float, kd: float) -> np.ndarray:
    """Set-points ``c`` (12,) of the joint servos (MuJoCo actuator order) for the controller's ``u_L``.

    The controller's joint law is ``u = kp (q* - q) + kd (qd* - qd)`` (``plant.gait``); the servo
    force is ``S (kp (c - q) - kd qd)``. With ``c = q + (kd qd + u) / kp`` the servo force is
    ``S u`` at the current state: the servo drives the joint toward the controller's target ``q*``
    and rate ``qd*`` with the gains ``S kp``, ``S kd``. (MuJoCo's implicit integrator then treats
    the ``-S kd qd`` part implicitly.)
    """
    x = np.asarray(x, dtype=float)
    u_L = np.asarray(u_L, dtype=float)
    c = np.empty(NU)
    for leg in range(4):
        for j in range(3):
            k = 4 * j + leg
            c[leg_joint_index(leg, j)] = x[k] + (kd * x[S.I_QD + k] + u_L[k]) / kp
    return c


def contact_data(sensordata: np.ndarray) -> dict[str, np.ndarray]:
    """Each foot's contact from the sensor block ``sensordata`` (4 x SENSOR_SIZE,), world frame.

    Returns
    -------
    dict
        ``found`` (4,) bool; ``force_N`` (4, 3): force of the floor on the foot; ``depth_m`` (4,):
        penetration (>= 0 in contact, 0 without contact); ``point_m`` (4, 3): contact point;
        ``slip_mps`` (4, 3): velocity of the foot's material point at the contact relative to the
        floor (zero without contact).
    """
    block = np.asarray(sensordata, dtype=float).reshape(4, M.SENSOR_SIZE)
    out = {"found": block[:, M.S_FOUND] > 0.0, "force_N": np.zeros((4, 3)), "depth_m": np.zeros(4),
           "point_m": np.zeros((4, 3)), "slip_mps": np.zeros((4, 3))}
    for i in range(4):
        if not out["found"][i]:
            continue
        n = block[i, M.SENSOR.slice("normal")]
        t1 = block[i, M.SENSOR.slice("tangent")]
        frame = np.stack([n, t1, np.cross(n, t1)])  # rows: the contact frame's axes, world
        out["force_N"][i] = frame.T @ block[i, M.SENSOR.slice("force")]
        out["slip_mps"][i] = frame.T @ block[i, M.SENSOR.slice("linvel")]
        out["depth_m"][i] = max(0.0, -block[i, M.S_DIST])
        out["point_m"][i] = block[i, M.SENSOR.slice("pos")]
    return out
