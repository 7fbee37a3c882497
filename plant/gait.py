"""The supervisory trot controller (paper section VI; docs/gait.md): readable NumPy reference.

Identical for every enforcer: the enforcer decides only the commanded body acceleration ``a``.

* :class:`GaitParams` -- the controller's parameters, each stabiliser with its gain (docs/gait.md).
* :class:`TrotSchedule` -- the timing-based state machine: a standing phase (all four feet), then
  ``n_steps`` phases of ``step_time_s`` alternating the trot pairs (FR, HL) and (FL, HR).
* :func:`swing_curve` -- the swing Bezier (zero velocity at both ends, apex above the ends).
* :func:`touchdown_target` -- where a swing foot is sent: the hip's predicted position at
  touchdown plus the Raibert neutral point ``v T / 2`` (stabiliser), plus the paper's offset.
* :func:`controller_step` -- one evaluation: stance feet track ``-a`` (integrated to a desired
  position and velocity relative to the CoM, mapped into the body frame with the attitude
  reference), swing feet track the Bezier; IK and a stiff joint PD give ``u_L``.
* :func:`switch_phase` -- what happens at a phase switch (references restart from the actual feet).

The compiled twin is :mod:`plant.gait_fast` (plain arrays: ``x``, ``cs``, packed ``prm`` =
:meth:`GaitParams.pack`, ``body`` = :func:`plant.params_fast.pack_params`); ``tests/plant/test_gait.py`` holds the
two equal. Both share the packed parameters :data:`GAIT_PARAMS` and the controller memory ``cs``
(:data:`GAIT_MEMORY`), declared here once; :mod:`plant.gait_fast` binds its ``P_*`` and ``C_*`` offsets from them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from . import kinematics as kin
from . import state as S
from . import validation as check
from .exceptions import InputError
from .layout import Layout
from .params import MAX_SLOPE_DEG
from .state import TROT_PAIRS

GAIT_PARAMS = Layout([
    ("joint_kp_1ps2", 1), ("joint_kd_1ps", 1), ("step_time_s", 1), ("swing_apex_m", 1), ("swing_offset_x_m", 1),
    ("touchdown_depth_m", 1), ("capture_gain_s", 1),
    ("neutral_point", 1),                # 1.0: add v T / 2 (Raibert neutral point), 0.0: no
    ("placement_velocity_feedback", 1),  # 1.0: placement uses the measured velocity, 0.0: the reference velocity
    ("attitude_control", 1), ("attitude_kp_1ps2", 1), ("attitude_kd_1ps", 1), ("height_damping_1ps", 1),
    ("touchdown_velocity_fix", 1),       # 1.0: stance reference starts at v_F - v_B; 0.0: at zero (authors' code)
    ("heading_placement", 1),            # 1.0: touchdown targets rotated by the turning law (steering runs only)
    ("heading_gain", 1),                 # k_psi of the turning law [-]
    ("attitude_heading", 1),             # 1.0: the attitude reference's yaw follows the heading reference
    ("slope_tan", 1),                    # tan(slope) of the ground (0.0: level, the level-only branch)
    ("slope_sec", 1),                    # 1 / cos(slope)
    ("steering", 1),                     # 1.0: the run's path steers (plant.path.PathParams.steering)
])
"""The packed gait parameters ``prm`` (:meth:`GaitParams.pack`): the :class:`GaitParams` fields the controller
reads (flags as 1.0 / 0.0), then the ground's slope and whether the path steers."""

GAIT_MEMORY = Layout([
    ("foot_offset_m", 12),           # desired foot position relative to the CoM, world frame, 3 per leg [m]
    ("foot_offset_rate_mps", 12),    # its rate [m/s]
    ("swing_start_m", 12),           # swing start (lift-off) point, world, 3 per leg [m]
    ("attitude_ref_rad", 3),         # attitude reference rotation vector (world) [rad]
    ("attitude_ref_rate_radps", 3),  # its rate [rad/s]
    ("stance", 4),                   # 1.0 if the leg is in stance
    ("phase_start_s", 1),            # start time of the current phase [s]
    ("phase_end_s", 1),              # end time of the current phase [s]
    ("velocity_ref_mps", 3),         # reference velocity (for placement) [m/s]
    ("swing_target_m", 12),          # current swing touchdown target, world, 3 per leg [m] (for the schedule)
    ("heading_ref_rad", 1),          # the heading reference at the phase start [rad] (steering runs)
    ("yaw_rate_ref_radps", 1),       # its rate, held through the phase [rad/s]
])
"""The controller memory ``cs`` (:func:`new_controller_memory`)."""

_FOOT_OFFSET, _FOOT_OFFSET_RATE = GAIT_MEMORY.slice("foot_offset_m"), GAIT_MEMORY.slice("foot_offset_rate_mps")
_SWING_START, _SWING_TARGET = GAIT_MEMORY.slice("swing_start_m"), GAIT_MEMORY.slice("swing_target_m")
_ATTITUDE, _ATTITUDE_RATE = GAIT_MEMORY.slice("attitude_ref_rad"), GAIT_MEMORY.slice("attitude_ref_rate_radps")
_STANCE, _VELOCITY_REF = GAIT_MEMORY.offset("stance"), GAIT_MEMORY.slice("velocity_ref_mps")
_PHASE_START, _PHASE_END = GAIT_MEMORY.offset("phase_start_s"), GAIT_MEMORY.offset("phase_end_s")
_HEADING, _YAW_RATE = GAIT_MEMORY.offset("heading_ref_rad"), GAIT_MEMORY.offset("yaw_rate_ref_radps")


@dataclass(frozen=True)
class GaitParams:
    """Parameters of the shared walking controller (SI units). See docs/gait.md for every choice.

    Attributes
    ----------
    step_time_s : float
        Duration of one trot step (one stance phase) [s]. Paper: 0.25.
    stand_time_s : float
        Standing phase on all four feet before the first step [s] (enforcers are not called).
    swing_apex_m : float
        Swing height above the mean of lift-off and touchdown heights at mid-swing [m]. Paper: 0.2.
    swing_offset_x_m : float
        Extra forward offset of the touchdown point from the hip [m]. Paper: 0.08 (fixed offset);
        default 0 because the neutral-point term below replaces it.
    touchdown_depth_m : float
        Depth below the surface the swing curve ends at [m]. Default 0: the foot arrives on the
        surface with zero velocity (soft touchdown); a depth makes the foot strike the ground.
    neutral_point : bool
        Stabiliser: add the Raibert neutral point ``v T / 2`` to the touchdown target.
    placement_velocity_feedback : bool
        Stabiliser: the touchdown target (hip prediction and neutral point) uses the measured body
        velocity; False uses the reference velocity (open-loop placement).
    capture_gain_s : float
        Raibert velocity-error gain ``k_v`` [s]: target += ``k_v (v - v_ref)``. Default 0 (not needed).
    attitude_control : bool
        Stabiliser: stance feet realise an attitude reference ``R_d`` (a critically damped PD
        towards level, zero yaw) instead of following the actual attitude (the paper's ``R_B^T``).
    attitude_kp_1ps2, attitude_kd_1ps : float
        Gains of the attitude reference ``theta_dd = -K_p theta - K_d theta_d`` [1/s^2, 1/s].
    height_damping_1ps : float
        Extra vertical damping ``-c v_z`` added to the stance acceleration [1/s]. Default 0 (not needed).
    touchdown_velocity_fix : bool
        Stance reference starts with the relative velocity ``-v_B`` (True, the foot at rest) instead of zero (the
        authors' code, which drags the body back).
    joint_kp_1ps2, joint_kd_1ps : float
        Stiff joint PD [1/s^2, 1/s]. Authors: K_d = 2500, K_p = (K_d / 2)^2.
    heading_placement : bool
        Turning (runs whose path steers only): the touchdown targets' hip offsets are rotated to the yaw the hip
        will have at mid-stance, :func:`touchdown_yaw` (Raibert's neutral point for rotation).
    heading_gain : float
        ``k_psi`` of :func:`touchdown_yaw`: the share of the heading error at touchdown the placement anticipates
        [-]. Default 1 (the feet go where the hips will be if the body follows the heading reference).
    attitude_heading : bool
        Turning (runs whose path steers only): the attitude reference's yaw tracks the heading reference
        (``psi_r``, feed-forward ``omega_r``) instead of zero; the stance legs then turn the body (docs/gait.md).
    """

    step_time_s: float = 0.25
    stand_time_s: float = 0.5
    swing_apex_m: float = 0.2
    swing_offset_x_m: float = 0.0
    touchdown_depth_m: float = 0.0
    neutral_point: bool = True
    placement_velocity_feedback: bool = True
    capture_gain_s: float = 0.0
    attitude_control: bool = True
    attitude_kp_1ps2: float = 100.0
    attitude_kd_1ps: float = 20.0
    height_damping_1ps: float = 0.0
    touchdown_velocity_fix: bool = True
    joint_kp_1ps2: float = 1250.0**2
    joint_kd_1ps: float = 2500.0
    heading_placement: bool = True
    heading_gain: float = 1.0
    attitude_heading: bool = True

    def __post_init__(self) -> None:
        for name in ("step_time_s", "joint_kp_1ps2", "joint_kd_1ps"):
            object.__setattr__(self, name, check.positive(f"GaitParams.{name}", getattr(self, name)))
        for name in ("stand_time_s", "swing_apex_m", "touchdown_depth_m", "capture_gain_s",
                     "attitude_kp_1ps2", "attitude_kd_1ps", "height_damping_1ps", "heading_gain"):
            object.__setattr__(self, name, check.non_negative(f"GaitParams.{name}", getattr(self, name)))
        object.__setattr__(self, "swing_offset_x_m",
                           check.finite("GaitParams.swing_offset_x_m", self.swing_offset_x_m, "m"))
        for name in ("neutral_point", "placement_velocity_feedback", "attitude_control", "touchdown_velocity_fix",
                     "heading_placement", "attitude_heading"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise InputError(f"GaitParams.{name}", getattr(self, name), "true or false")
            object.__setattr__(self, name, bool(getattr(self, name)))

    def pack(self, slope_deg: float = 0.0, steering: bool = False) -> np.ndarray:
        """The packed array ``prm`` (:data:`GAIT_PARAMS`) the kernels take.

        ``slope_deg``: the ground's slope (:attr:`plant.params.GroundParams.slope_deg`), for the touchdown
        targets on the surface; 0 (level) packs ``tan = 0`` and the level-only branch. ``steering``: the run's
        path steers (:attr:`plant.path.PathParams.steering`); without it the turning terms are never evaluated
        (a straight run is computed as before they existed).
        """
        slope = check.finite("slope_deg", slope_deg, "deg")
        if abs(slope) > MAX_SLOPE_DEG:
            raise InputError("slope_deg", slope, f"an angle in [-{MAX_SLOPE_DEG:g}, {MAX_SLOPE_DEG:g}] deg")
        fields = {name: float(getattr(self, name)) for name in GAIT_PARAMS.names
                  if not name.startswith("slope_") and name != "steering"}
        fields["steering"] = 1.0 if steering else 0.0
        fields["slope_tan"] = math.tan(math.radians(slope)) if slope != 0.0 else 0.0
        fields["slope_sec"] = 1.0 / math.cos(math.radians(slope)) if slope != 0.0 else 1.0
        return GAIT_PARAMS.pack(fields)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the fields (the keys a scenario's ``[gait]`` table may hold)."""
        return tuple(f.name for f in fields(cls))


def new_controller_memory() -> np.ndarray:
    """A zeroed controller memory ``cs`` (:data:`GAIT_MEMORY`)."""
    return np.zeros(GAIT_MEMORY.size)


# ---------------------------------------------------------------- the state machine
@dataclass(frozen=True)
class TrotSchedule:
    """Timing-based trot state machine.

    Phase ``-1`` is the standing phase ``[0, stand_time_s)`` on all four feet; phase ``k >= 0``
    is ``[stand_time_s + k T, stand_time_s + (k + 1) T)`` with stance pair ``TROT_PAIRS[k % 2]``
    ((FR, HL) first). The run ends at :attr:`end_time_s`.

    Attributes
    ----------
    step_time_s : float
        Step duration ``T`` [s].
    stand_time_s : float
        Standing phase duration [s].
    n_steps : int
        Number of walking steps.
    """

    step_time_s: float
    stand_time_s: float
    n_steps: int

    def __post_init__(self) -> None:
        check.positive("TrotSchedule.step_time_s", self.step_time_s, "s")
        check.non_negative("TrotSchedule.stand_time_s", self.stand_time_s, "s")
        if isinstance(self.n_steps, bool) or not isinstance(self.n_steps, (int, np.integer)) or self.n_steps < 1:
            raise InputError("TrotSchedule.n_steps", self.n_steps, "an integer >= 1")

    @property
    def end_time_s(self) -> float:
        """End of the last step [s]."""
        return self.stand_time_s + self.n_steps * self.step_time_s

    def phase_at(self, t_s: float) -> int:
        """Phase index at time ``t_s`` (-1 standing, then 0 .. n_steps - 1; clipped at the last)."""
        if t_s < self.stand_time_s:
            return -1
        return min(self.n_steps - 1, int(math.floor((t_s - self.stand_time_s) / self.step_time_s + 1e-9)))

    def phase_start_s(self, phase: int) -> float:
        """Start time of ``phase`` [s]."""
        return 0.0 if phase < 0 else self.stand_time_s + phase * self.step_time_s

    def phase_end_s(self, phase: int) -> float:
        """End time of ``phase`` [s]."""
        return self.stand_time_s if phase < 0 else self.stand_time_s + (phase + 1) * self.step_time_s

    @staticmethod
    def pair(phase: int) -> tuple[int, int]:
        """Stance pair of a walking phase (front foot first); ``(-1, -1)`` for standing."""
        return (-1, -1) if phase < 0 else TROT_PAIRS[phase % 2]

    @staticmethod
    def stance_mask(phase: int) -> np.ndarray:
        """(4,) 1.0 for the legs in stance during ``phase``."""
        mask = np.zeros(4)
        if phase < 0:
            mask[:] = 1.0
        else:
            mask[list(TROT_PAIRS[phase % 2])] = 1.0
        return mask


# ---------------------------------------------------------------- swing curve and placement
def swing_curve(p0: np.ndarray, p1: np.ndarray, apex_m: float, s: float) -> tuple[np.ndarray, np.ndarray]:
    """Swing curve from ``p0`` to ``p1`` (world) at phase ``s`` (clipped to [0, 1]).

    Horizontal: cubic Bezier with control points ``[p0, p0, p1, p1]`` (``h(s) = 3 s^2 - 2 s^3``).
    Vertical: quartic Bezier ``[z0, z0, c, z1, z1]`` with ``c = (z0 + z1)/2 + 8 apex / 3``, so that
    ``z(1/2) = (z0 + z1)/2 + apex``. Both have zero derivative at ``s = 0`` and ``s = 1``.

    Returns
    -------
    position : ndarray (3,)
        [m]
    derivative : ndarray (3,)
        ``d position / d s`` [m] (divide by the swing duration for a velocity).
    """
    p0 = np.asarray(p0, dtype=float)
    p1 = np.asarray(p1, dtype=float)
    s = min(1.0, max(0.0, float(s)))
    t = 1.0 - s
    pos = np.empty(3)
    der = np.empty(3)
    pos[:2] = p0[:2] + (p1[:2] - p0[:2]) * (3 * s**2 - 2 * s**3)
    der[:2] = (p1[:2] - p0[:2]) * (6 * s - 6 * s**2)
    z0, z1 = p0[2], p1[2]
    c = 0.5 * (z0 + z1) + apex_m * 8.0 / 3.0
    bern = np.array([t**4, 4 * s * t**3, 6 * s**2 * t**2, 4 * s**3 * t, s**4])
    pos[2] = bern @ np.array([z0, z0, c, z1, z1])
    dbern = np.array([t**3, 3 * s * t**2, 3 * s**2 * t, s**3])
    der[2] = 4.0 * dbern @ np.array([0.0, c - z0, z1 - c, 0.0])
    return pos, der


def yaw_of(x: np.ndarray) -> float:
    """Heading of ``R_B`` [rad] (ZYX yaw)."""
    return math.atan2(x[S.I_ROT + 3], x[S.I_ROT])


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped into [-pi, pi) [rad]."""
    return angle_rad - 2.0 * math.pi * math.floor((angle_rad + math.pi) / (2.0 * math.pi))


def touchdown_yaw(x: np.ndarray, steer: tuple[float, float, float], params: GaitParams, t_s: float,
                  t_end_s: float) -> float:
    """The yaw [rad] the touchdown target's hip offset is rotated by on a run whose path steers (the turning law).

    ``psi_p = psi + omega_p (t_end - t + T / 2)``, ``psi_td = psi_p + k_psi wrap(psi_r(t_end) + omega_r T / 2 - psi_p)``

    with ``psi`` the body's yaw, ``omega_p`` its measured yaw rate (world z; ``placement_velocity_feedback``) or the
    reference one ``omega_r``, ``psi_r(t_end) = psi_r0 + omega_r (t_end - t_0)`` the heading reference at touchdown
    and ``k_psi`` = ``heading_gain``. The first term is Raibert's neutral point for rotation (the hip turns by
    ``omega T`` during the stance, so the foot goes where the hip is at mid-stance; Raibert, *Legged Robots That
    Balance*, 1986, ch. 5; the MIT Cheetah's placement heuristic rotates the hip the same way, Di Carlo et al.
    2018); the second anticipates the heading correction the attitude reference makes (docs/gait.md).
    ``steer = (psi_r0, omega_r, t_0)`` [rad, rad/s, s]: the heading reference at the phase start, its rate and the
    phase start. ``heading_placement`` off: ``psi`` (today's rule).
    """
    yaw = yaw_of(x)
    if not params.heading_placement:
        return yaw
    heading0, omega_r, t0 = steer
    R = x[S.ROTATION].reshape(3, 3)
    omega_p = float(R[2] @ x[S.OMEGA]) if params.placement_velocity_feedback else omega_r
    T = params.step_time_s
    predicted = yaw + omega_p * (max(0.0, t_end_s - t_s) + 0.5 * T)
    wanted = heading0 + omega_r * (t_end_s - t0 + 0.5 * T)
    return predicted + params.heading_gain * wrap_angle(wanted - predicted)


def touchdown_target(x: np.ndarray, v_ref: np.ndarray, hip_body: np.ndarray, params: GaitParams,
                     t_s: float, t_end_s: float, slope_deg: float = 0.0,
                     steer: tuple[float, float, float] | None = None) -> np.ndarray:
    """Touchdown point of a swing foot (3,), world [m].

    ``target_xy = p_B + R_yaw hip_xy + v_p (t_end - t) + [v_p T / 2] + k_v (v - v_ref) + R_yaw [offset, 0]``

    with ``v_p`` the measured horizontal velocity (``placement_velocity_feedback``) or the
    reference one, the bracket present when ``neutral_point``; on the surface:
    ``target_z = x tan(slope) - touchdown_depth_m / cos(slope)`` (the depth along the surface normal;
    ``-touchdown_depth_m`` on level ground).
    The hip is rotated by the heading only, so body roll/pitch does not move the target; on a run whose path
    steers (``steer`` given: ``(psi_r0, omega_r, t_0)``, :func:`touchdown_yaw`) by the turning law's yaw.
    """
    yaw = yaw_of(x) if steer is None else touchdown_yaw(x, steer, params, t_s, t_end_s)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rot = np.array([[cy, -sy], [sy, cy]])
    v = x[S.VELOCITY][:2]
    vr = np.asarray(v_ref, dtype=float)[:2]
    vp = v if params.placement_velocity_feedback else vr
    T = params.step_time_s
    xy = x[S.POSITION][:2] + vp * max(0.0, t_end_s - t_s) + params.capture_gain_s * (v - vr)
    if params.neutral_point:
        xy = xy + 0.5 * T * vp
    xy = xy + rot @ (hip_body[:2] + np.array([params.swing_offset_x_m, 0.0]))
    if slope_deg == 0.0:
        return np.array([xy[0], xy[1], -params.touchdown_depth_m])
    slope = math.radians(slope_deg)
    return np.array([xy[0], xy[1], xy[0] * math.tan(slope) - params.touchdown_depth_m / math.cos(slope)])


# ---------------------------------------------------------------- target reference
def speed_breakpoints(speed_mps: float, t_walk_s: float, changes=()) -> np.ndarray:
    """The target speed over time as breakpoints ``(t_k, v_k)`` of a piecewise-linear profile (n, 2).

    ``speed_mps`` from the start of walking ``t_walk_s``; each change ``(t_s, speed_mps, ramp_s)``
    (in time order, ``t_s >= t_walk_s``, not overlapping the previous ramp) holds the speed until
    ``t_s`` and then goes linearly to the new one over ``ramp_s`` (0: a step). After the last
    breakpoint the speed stays.
    """
    points = [(float(t_walk_s), float(speed_mps))]
    for k, change in enumerate(changes):
        t, v, ramp = (float(c) for c in change)
        if not (math.isfinite(t) and math.isfinite(v) and math.isfinite(ramp)) or ramp < 0.0 or t < points[-1][0]:
            raise InputError(f"speed change {k}", change,
                             f"(t_s >= {points[-1][0]} s, finite speed_mps, ramp_s >= 0), in time order")
        points.append((t, points[-1][1]))
        points.append((t + ramp, v))
    return np.array(points)


def distance_along(breakpoints: np.ndarray, t_s: float) -> tuple[float, float, float]:
    """``(distance [m], speed [m/s], acceleration [m/s^2])`` of the piecewise-linear speed profile at ``t_s``.

    The distance is the exact integral of the speed from the first breakpoint (0 before it).
    """
    t0, v0 = breakpoints[0]
    if len(breakpoints) == 1:
        return v0 * max(0.0, t_s - t0), v0, 0.0
    dist = 0.0
    for (ta, va), (tb, vb) in zip(breakpoints[:-1], breakpoints[1:]):
        if t_s <= ta:
            return dist, va, 0.0
        if tb > ta:
            tau = min(t_s, tb) - ta
            slope = (vb - va) / (tb - ta)
            dist += va * tau + 0.5 * slope * tau * tau
            if t_s < tb:
                return dist, va + slope * tau, slope
    t_last, v_last = breakpoints[-1]
    return dist + v_last * max(0.0, t_s - t_last), v_last, 0.0


def target_reference(t_s: float, walking: bool, p0: np.ndarray, z_ref_m: float, breakpoints: np.ndarray,
                     slope_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The target reference ``x_r`` (6,) and its rate ``dx_r/dt`` (6,) at ``t_s`` (docs/gait.md).

    Walking: ``p0 + d(t) t_1`` with ``d`` the distance of the speed profile (:func:`distance_along`)
    along the surface's uphill axis ``t_1 = (cos, 0, sin)``, ``y = p0_y``, height ``z_ref_m`` above the
    surface (``z = z_ref + x tan(slope)``), velocity ``v(t) t_1``; level ground:
    ``[p0_x + v (t - t_walk), p0_y, z_ref, v, 0, 0]``. Standing: ``[p0_x, p0_y, z_ref, 0, 0, 0]`` (rate 0).
    """
    xr = np.array([p0[0], p0[1], z_ref_m, 0.0, 0.0, 0.0])
    rate = np.zeros(6)
    if not walking:
        return xr, rate
    dist, speed, accel = distance_along(np.asarray(breakpoints, dtype=float), t_s)
    if slope_deg == 0.0:
        xr[0] = p0[0] + dist
        xr[3] = speed
        rate[:4:3] = speed, accel
        return xr, rate
    c, s = math.cos(math.radians(slope_deg)), math.sin(math.radians(slope_deg))
    xr[0] = p0[0] + dist * c
    xr[2] = z_ref_m + xr[0] * (s / c)
    xr[3], xr[5] = speed * c, speed * s
    rate[0], rate[2], rate[3], rate[5] = speed * c, speed * s, accel * c, accel * s
    return xr, rate


# ---------------------------------------------------------------- attitude reference
def rotvec_to_matrix(th: np.ndarray) -> np.ndarray:
    """Rodrigues formula: rotation matrix of the rotation vector ``th`` [rad]."""
    angle = float(np.linalg.norm(th))
    K = np.array([[0.0, -th[2], th[1]], [th[2], 0.0, -th[0]], [-th[1], th[0], 0.0]])
    if angle < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + math.sin(angle) / angle * K + (1 - math.cos(angle)) / angle**2 * (K @ K)


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector of ``R`` (angle below pi) [rad]."""
    angle = math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(R) - 1.0))))
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return 0.5 * v if angle < 1e-9 else v * angle / (2.0 * math.sin(angle))


def attitude_reference_step(th: np.ndarray, thd: np.ndarray, params: GaitParams, dt_s: float,
                            steer: tuple[float, float, float] | None, t_s: float) -> None:
    """One explicit-Euler step ``dt_s`` of the attitude reference ``th``, ``thd`` (rotation vector and its rate,
    world; in place): ``thd' = -K_p th - K_d thd`` (towards level, zero yaw).

    With ``steer = (psi_r0, omega_r, t_0)`` (a run whose path steers, ``attitude_heading``) the yaw component tracks
    the heading reference: ``thd_z' = -K_p wrap(th_z - psi_r(t)) - K_d (thd_z - omega_r)``,
    ``psi_r(t) = psi_r0 + omega_r (t - t_0)``.
    """
    kp, kd = params.attitude_kp_1ps2, params.attitude_kd_1ps
    if steer is None:
        thd += dt_s * (-kp * th - kd * thd)
    else:
        heading0, omega_r, t0 = steer
        error_z = wrap_angle(th[2] - (heading0 + omega_r * (t_s - t0)))
        thd[:2] += dt_s * (-kp * th[:2] - kd * thd[:2])
        thd[2] += dt_s * (-kp * error_z - kd * (thd[2] - omega_r))
    th += dt_s * thd


# ---------------------------------------------------------------- the controller
def _joint_pd(x: np.ndarray, hip_body: np.ndarray, leg: int, rel_b: np.ndarray, rel_bd: np.ndarray,
              params: GaitParams, u_leg: np.ndarray) -> None:
    """IK of the body-frame foot target (relative to the CoM) and the stiff joint PD -> u_L of ``leg``."""
    phi, gamma, r, phid, gammad, rd = kin.leg_ik_rates(rel_b - hip_body, rel_bd)
    q_des = np.array([phi, gamma, r], dtype=float)
    qd_des = np.array([phid, gammad, rd], dtype=float)
    idx = np.array([S.I_PHI + leg, S.I_GAMMA + leg, S.I_LENGTH + leg])
    u_leg[idx] = params.joint_kp_1ps2 * (q_des - x[idx]) + params.joint_kd_1ps * (qd_des - x[S.I_QD + idx])


def controller_step(x: np.ndarray, cs: np.ndarray, a: np.ndarray, t_s: float, dt_s: float,
                    hips_body: np.ndarray, params: GaitParams, slope_deg: float = 0.0,
                    steering: bool = False) -> np.ndarray:
    """One controller evaluation (NumPy reference of :func:`plant.gait_fast.controller`).

    Parameters
    ----------
    x : ndarray (STATE_SIZE,)
        Plant state.
    cs : ndarray (N_CS,)
        Controller memory, updated in place (stance references integrated by ``dt_s``).
    a : ndarray (3,)
        Commanded body acceleration, world [m/s^2].
    t_s, dt_s : float
        Time and the step over which the references are integrated [s].
    hips_body : ndarray (4, 3)
        Hip offsets ``l_h`` [m].
    params : GaitParams
    slope_deg : float
        The ground's slope (touchdown targets on the surface, :func:`touchdown_target`).
    steering : bool
        The run's path steers: the turning law places the feet (:func:`touchdown_yaw`) and, with
        ``attitude_heading``, the attitude reference's yaw tracks the heading reference in ``cs``
        (:func:`attitude_reference_step`).

    Returns
    -------
    u_leg : ndarray (12,)
        Joint accelerations ``[phidd(4), gammadd(4), rdd(4)]``.
    """
    R = x[S.ROTATION].reshape(3, 3)
    w, v = x[S.OMEGA], x[S.VELOCITY]
    a_s = np.asarray(a, dtype=float) - np.array([0.0, 0.0, params.height_damping_1ps * v[2]])
    steer = (cs[_HEADING], cs[_YAW_RATE], cs[_PHASE_START]) if steering else None
    if params.attitude_control:
        th, thd = cs[_ATTITUDE], cs[_ATTITUDE_RATE]
        attitude_reference_step(th, thd, params, dt_s, steer if params.attitude_heading else None, t_s)
        Rd = rotvec_to_matrix(th)
        wd_b = Rd.T @ thd
    else:  # the paper: rotate the world-frame reference by the actual R_B^T
        Rd, wd_b = R, w
    u_leg = np.empty(12)
    t0, t1 = cs[_PHASE_START], cs[_PHASE_END]
    for leg in range(4):
        sl = slice(3 * leg, 3 * leg + 3)
        if cs[_STANCE + leg] > 0.0:
            dd = cs[_FOOT_OFFSET_RATE][sl]
            d = cs[_FOOT_OFFSET][sl]
            dd -= dt_s * a_s
            d += dt_s * dd
            rel_b = Rd.T @ d
            rel_bd = Rd.T @ dd - np.cross(wd_b, rel_b)
        else:
            s = (t_s - t0) / (t1 - t0)
            target = touchdown_target(x, cs[_VELOCITY_REF], hips_body[leg], params, t_s, t1, slope_deg, steer)
            cs[_SWING_TARGET][sl] = target
            pos, der = swing_curve(cs[_SWING_START][sl], target, params.swing_apex_m, s)
            if s >= 1.0:
                der[:] = 0.0
            rel_b = R.T @ (pos - x[S.POSITION])
            rel_bd = R.T @ (der / (t1 - t0) - v) - np.cross(w, rel_b)
        _joint_pd(x, hips_body[leg], leg, rel_b, rel_bd, params, u_leg)
    return u_leg


def switch_phase(x: np.ndarray, cs: np.ndarray, stance_mask: np.ndarray, t0_s: float, t1_s: float,
                 hips_body: np.ndarray, params: GaitParams, husky) -> None:
    """Start a phase (NumPy reference of :func:`plant.gait_fast.switch_phase`); ``cs`` in place.

    Stance legs restart their reference at the actual foot relative to the CoM (world) with the
    relative velocity ``-v_B`` (the foot at rest; ``touchdown_velocity_fix``; else zero, as the authors' code);
    swing legs start their curve at the actual foot; the attitude reference restarts at the
    actual attitude and world angular velocity.
    """
    pos = kin.foot_positions(x, husky)
    for leg in range(4):
        sl = slice(3 * leg, 3 * leg + 3)
        if stance_mask[leg] > 0.0:
            cs[_FOOT_OFFSET][sl] = pos[leg] - x[S.POSITION]
            fix = 1.0 if params.touchdown_velocity_fix else 0.0
            cs[_FOOT_OFFSET_RATE][sl] = -fix * x[S.VELOCITY]
            cs[_STANCE + leg] = 1.0
        else:
            cs[_SWING_START][sl] = pos[leg]
            cs[_SWING_TARGET][sl] = pos[leg]
            cs[_STANCE + leg] = 0.0
    R = x[S.ROTATION].reshape(3, 3)
    cs[_ATTITUDE] = matrix_to_rotvec(R)
    cs[_ATTITUDE_RATE] = R @ x[S.OMEGA]
    cs[_PHASE_START] = t0_s
    cs[_PHASE_END] = t1_s


def euler_zyx(R: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a rotation matrix, ZYX convention [rad]."""
    return (math.atan2(R[2, 1], R[2, 2]), -math.asin(max(-1.0, min(1.0, R[2, 0]))), math.atan2(R[1, 0], R[0, 0]))
