"""Curved target paths (``[target] path``, issue 21; docs/gait.md "Paths and heading"): readable NumPy reference.

* :class:`PathParams` -- the path keys of ``[target]``: ``path``, ``radius_m``, ``waypoints_m``,
  ``lateral_speed_mps``, ``yaw_rate_dps``, ``heading``.
* :func:`pack_path` -- the packed path table :data:`PATH_TABLE` the kernels read.
* :func:`path_point` -- position, unit tangent and curvature vector of the packed path at arc length ``s``.
* :func:`path_reference` -- the target reference ``x_r`` (6,), its rate (6,), the heading reference and the
  yaw-rate reference at time ``t``.

Construction (one for every curved path): the curve is sampled densely in its own parameter, its arc length
accumulated, and it is sampled again at uniform arc-length knots ``s_k = k h``; a cubic spline ``P(s)`` through
those knots (periodic for the closed paths, natural at the ends of the open ones) is what is packed, eight
coefficients per segment. A cubic spline is C2, so the curvature is continuous and the reference's acceleration
(``P' a + P'' v^2``, the centripetal term) has no jump; with ``h <= 2 cm`` ``|P'|`` is 1 within 1e-6.

* ``circle``: radius ``R``, starting at the standing CoM heading +x and turning left (centre ``(0, R)``);
* ``figure_eight``: the lemniscate of Gerono ``(a sin u, b sin u cos u)`` with ``a / b = 4^(1/3)`` (its tightest
  bends, at the lobe ends and near ``u = pi/4``, equally tight), scaled so that its smallest radius of curvature
  is ``R`` (``b = 2.50 R``: about 7.9 R wide, 2.5 R high, 20.1 R long) and rotated to leave the start along +x;
* ``waypoints``: a cubic spline through the waypoints (translated so that the first is the start) in the
  chord-length parameter, leaving the first along +x (the robot's heading at the start) and natural (zero
  curvature) at the last; after the last waypoint the path goes on straight along its end tangent.

``line`` (the default) with no lateral speed and no yaw rate is not packed: the kernels keep today's straight
reference (:func:`plant.gait.target_reference`), bit for bit. The compiled twin is :mod:`plant.path_fast`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import validation as check
from .exceptions import InputError
from .gait import distance_along
from .layout import Layout

PATHS = ("line", "circle", "figure_eight", "waypoints")
"""Values of ``[target] path``."""
HEADINGS = ("tangent", "fixed")
"""Values of ``[target] heading``: along the path's tangent, or the start heading (both plus the yaw rate)."""

KIND_STRAIGHT, KIND_LINE, KIND_SPLINE = 0.0, 1.0, 2.0
"""Packed ``kind``: today's straight reference (not steering), a line with a lateral speed or a yaw rate, a
spline."""
MAX_SEGMENTS = 512
"""Spline segments a packed path holds."""
MAX_KNOT_STEP_M = 0.02
"""Largest arc-length knot step [m] (a longer path gets ``MAX_SEGMENTS`` segments, a finer step)."""

PATH_TABLE = Layout([
    ("kind", 1), ("n_segments", 1), ("knot_step_m", 1), ("periodic", 1), ("tangent_heading", 1),
    ("yaw_rate_radps", 1), ("lateral_speed_mps", 1), ("length_m", 1),
    ("coefficients", 8 * MAX_SEGMENTS),  # per segment: x = a + b s + c s^2 + d s^3 (a, b, c, d), then y
])
"""The packed path (:func:`pack_path`)."""
T_KIND, T_NSEG, T_STEP = PATH_TABLE.offset("kind"), PATH_TABLE.offset("n_segments"), PATH_TABLE.offset("knot_step_m")
T_PERIODIC, T_TANGENT = PATH_TABLE.offset("periodic"), PATH_TABLE.offset("tangent_heading")
T_YAW_RATE, T_LATERAL = PATH_TABLE.offset("yaw_rate_radps"), PATH_TABLE.offset("lateral_speed_mps")
T_LENGTH, T_COEF = PATH_TABLE.offset("length_m"), PATH_TABLE.offset("coefficients")
PATH_TABLE_SIZE = PATH_TABLE.size


@dataclass(frozen=True)
class PathParams:
    """The path keys of ``[target]`` (SI units but the yaw rate; docs/gait.md "Paths and heading").

    Attributes
    ----------
    path : str
        ``"line"`` (along +x), ``"circle"``, ``"figure_eight"`` or ``"waypoints"``.
    radius_m : float
        Circle radius; the figure eight's radius of curvature at its lobe ends [m] (> 0).
    waypoints_m : tuple of (float, float)
        ``path = "waypoints"``: at least two points [m], relative to the start (the first is moved to it), no two
        consecutive ones equal.
    lateral_speed_mps : float
        ``path = "line"`` only: sideways speed (+y) added to the forward one [m/s].
    yaw_rate_dps : float
        Yaw rate added to the heading reference [deg/s] (with ``speed_mps = 0``: turning on the spot).
    heading : str
        ``"tangent"``: the heading reference follows the path's tangent; ``"fixed"``: it stays at the start
        heading (0). Both plus ``yaw_rate_dps`` times the walking time.
    """

    path: str = "line"
    radius_m: float = 1.0
    waypoints_m: tuple = ()
    lateral_speed_mps: float = 0.0
    yaw_rate_dps: float = 0.0
    heading: str = "tangent"

    def __post_init__(self) -> None:
        if self.path not in PATHS:
            raise InputError("PathParams.path", self.path, f"one of: {', '.join(PATHS)}")
        if self.heading not in HEADINGS:
            raise InputError("PathParams.heading", self.heading, f"one of: {', '.join(HEADINGS)}")
        object.__setattr__(self, "radius_m", check.positive("PathParams.radius_m", self.radius_m, "m"))
        for name in ("lateral_speed_mps", "yaw_rate_dps"):
            object.__setattr__(self, name, check.finite(f"PathParams.{name}", getattr(self, name)))
        if self.lateral_speed_mps != 0.0 and self.path != "line":
            raise InputError("PathParams.lateral_speed_mps", self.lateral_speed_mps, "0 unless path = \"line\"")
        object.__setattr__(self, "waypoints_m", _checked_waypoints(self.waypoints_m, self.path == "waypoints"))

    @property
    def steering(self) -> bool:
        """Whether the reference leaves today's straight line (a curved path, a lateral speed or a yaw rate)."""
        return self.path != "line" or self.lateral_speed_mps != 0.0 or self.yaw_rate_dps != 0.0


def _checked_waypoints(value, required: bool) -> tuple:
    """The waypoints as a tuple of (x, y) floats; InputError naming ``PathParams.waypoints_m``."""
    allowed = "a list of at least two [x, y] points [m], no two consecutive ones equal"
    try:
        pts = np.asarray(value, dtype=float).reshape(-1, 2) if len(value) else np.zeros((0, 2))
    except (TypeError, ValueError):
        raise InputError("PathParams.waypoints_m", value, allowed) from None
    if not np.all(np.isfinite(pts)) or (required and (len(pts) < 2 or np.any(np.all(np.diff(pts, axis=0) == 0.0,
                                                                                      axis=1)))):
        raise InputError("PathParams.waypoints_m", value, allowed)
    if not required and len(pts):
        raise InputError("PathParams.waypoints_m", value, "none unless path = \"waypoints\"")
    return tuple((float(x), float(y)) for x, y in pts)


# ---------------------------------------------------------------- spline construction
def spline_coefficients(knots: np.ndarray, values: np.ndarray, end: str, start_slope: float | None = None
                        ) -> np.ndarray:
    """Cubic spline coefficients (n - 1, 4) ``[a, b, c, d]`` per interval (``a + b t + c t^2 + d t^3``, ``t`` from the
    interval's start) through ``values`` (n,) at increasing ``knots`` (n,).

    ``end``: ``"periodic"`` (``values[-1] == values[0]``; value, slope and curvature continuous across the end) or
    ``"natural"`` (zero second derivative at the last knot, and at the first unless ``start_slope`` clamps it).
    """
    h = np.diff(knots)
    n = len(knots)
    A = np.zeros((n, n))
    r = np.zeros(n)
    for i in range(1, n - 1):  # continuity of the first derivative at interior knots, in the second derivatives M
        A[i, i - 1:i + 2] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        r[i] = 6.0 * ((values[i + 1] - values[i]) / h[i] - (values[i] - values[i - 1]) / h[i - 1])
    if end == "periodic":
        A[0, [0, 1, n - 2]] = 2.0 * (h[0] + h[-1]), h[0], h[-1]
        r[0] = 6.0 * ((values[1] - values[0]) / h[0] - (values[-1] - values[-2]) / h[-1])
        A[n - 1, [0, n - 1]] = 1.0, -1.0
    else:
        A[n - 1, n - 1] = 1.0
        if start_slope is None:
            A[0, 0] = 1.0
        else:
            A[0, :2] = 2.0 * h[0], h[0]
            r[0] = 6.0 * ((values[1] - values[0]) / h[0] - start_slope)
    M = np.linalg.solve(A, r)
    b = np.diff(values) / h - h * (2.0 * M[:-1] + M[1:]) / 6.0
    return np.column_stack([values[:-1], b, 0.5 * M[:-1], np.diff(M) / (6.0 * h)])


def _evaluate(coef: np.ndarray, knots: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The spline of :func:`spline_coefficients` at parameters ``u`` (clipped to the knots)."""
    k = np.clip(np.searchsorted(knots, u, side="right") - 1, 0, len(knots) - 2)
    t = u - knots[k]
    return coef[k, 0] + t * (coef[k, 1] + t * (coef[k, 2] + t * coef[k, 3]))


EIGHT_ASPECT = 4.0 ** (1.0 / 3.0)
"""Width over height parameter ``a / b`` of the figure eight ``(a sin u, b sin u cos u)``: the curvature at the lobe
ends (``a / b^2``) equals that at ``u = pi / 4`` (``4 b / a^2``), so that no part of it is much tighter."""


def _figure_eight(radius_m: float):
    """The lemniscate of Gerono ``(a sin u, b sin u cos u)``, ``a / b =`` :data:`EIGHT_ASPECT`, scaled so that its
    smallest radius of curvature is ``radius_m`` and rotated to leave the origin along +x: ``points(u) -> (m, 2)``."""
    u = np.linspace(0.0, 2.0 * math.pi, 20001)
    xp, yp, xpp, ypp = EIGHT_ASPECT * np.cos(u), np.cos(2 * u), -EIGHT_ASPECT * np.sin(u), -2 * np.sin(2 * u)
    b = radius_m * float(np.max(np.abs(xp * ypp - yp * xpp) / (xp * xp + yp * yp) ** 1.5))
    a = EIGHT_ASPECT * b
    c, s = a / math.hypot(a, b), b / math.hypot(a, b)  # the start tangent (a, b): rotate by -atan2(b, a)

    def points(v):
        x, y = a * np.sin(v), b * np.sin(v) * np.cos(v)
        return np.column_stack([c * x + s * y, -s * x + c * y])
    return points


def _curve(params: PathParams):
    """The curve of a curved path in its own parameter: ``(points(u) -> (m, 2), u range, closed)``."""
    R = params.radius_m
    if params.path == "circle":
        return lambda u: np.column_stack([R * np.sin(u), R * (1.0 - np.cos(u))]), (0.0, 2.0 * math.pi), True
    if params.path == "figure_eight":
        return _figure_eight(R), (0.0, 2.0 * math.pi), True
    pts = np.asarray(params.waypoints_m) - np.asarray(params.waypoints_m[0])
    chord = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    cx = spline_coefficients(chord, pts[:, 0], "natural", start_slope=1.0)
    cy = spline_coefficients(chord, pts[:, 1], "natural", start_slope=0.0)
    return lambda u: np.column_stack([_evaluate(cx, chord, u), _evaluate(cy, chord, u)]), (0.0, chord[-1]), False


def pack_path(params: PathParams) -> np.ndarray:
    """The packed path :data:`PATH_TABLE` of ``params`` (the module's construction)."""
    fields = {"kind": KIND_STRAIGHT, "yaw_rate_radps": math.radians(params.yaw_rate_dps),
              "lateral_speed_mps": params.lateral_speed_mps, "tangent_heading": float(params.heading == "tangent")}
    if params.steering:
        fields["kind"] = KIND_LINE
    if params.path == "line":
        return PATH_TABLE.pack(fields)
    curve, (u0, u1), closed = _curve(params)
    u = np.linspace(u0, u1, 200 * MAX_SEGMENTS + 1)
    dense = curve(u)
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(dense, axis=0).T))])
    n_seg = min(MAX_SEGMENTS, max(8, int(math.ceil(arc[-1] / MAX_KNOT_STEP_M))))
    s = np.linspace(0.0, arc[-1], n_seg + 1)
    knots_xy = curve(np.interp(s, arc, u))
    if closed:
        knots_xy[-1] = knots_xy[0]
    end = "periodic" if closed else "natural"
    coef = np.hstack([spline_coefficients(s, knots_xy[:, k], end, None if closed else (1.0, 0.0)[k])
                      for k in range(2)])
    table = np.zeros((MAX_SEGMENTS, 8))
    table[:n_seg] = coef
    fields.update(kind=KIND_SPLINE, n_segments=n_seg, knot_step_m=arc[-1] / n_seg, periodic=float(closed),
                  length_m=arc[-1], coefficients=table)
    return PATH_TABLE.pack(fields)


# ---------------------------------------------------------------- evaluation
def path_point(table: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position (2,) [m], tangent ``dP/ds`` (2,) and ``d^2P/ds^2`` (2,) [1/m] of a packed spline path at arc length
    ``s`` [m] (NumPy reference of :func:`plant.path_fast.path_point`).

    A closed path wraps ``s`` by its length; an open one goes on straight along its end tangent after its end
    (and along its start tangent before its start).
    """
    n, h, length = int(table[T_NSEG]), table[T_STEP], table[T_LENGTH]
    if table[T_PERIODIC] > 0.0:
        s = s - length * math.floor(s / length)
    straight = 0.0
    if s > length and table[T_PERIODIC] == 0.0:
        straight, s = s - length, length
    elif s < 0.0:
        straight, s = s, 0.0
    k = min(n - 1, max(0, int(s / h)))
    t = s - k * h
    c = table[T_COEF + 8 * k:T_COEF + 8 * k + 8].reshape(2, 4)
    pos = c[:, 0] + t * (c[:, 1] + t * (c[:, 2] + t * c[:, 3]))
    der = c[:, 1] + t * (2.0 * c[:, 2] + 3.0 * t * c[:, 3])
    curv = 2.0 * c[:, 2] + 6.0 * t * c[:, 3]
    if straight != 0.0:
        return pos + straight * der, der, np.zeros(2)
    return pos, der, curv


def path_reference(t_s: float, walking: bool, p0: np.ndarray, z_ref_m: float, breakpoints: np.ndarray,
                   table: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The target reference along a steering path at ``t_s`` (NumPy reference of
    :func:`plant.path_fast.path_reference`; level ground).

    ``d, v, a`` of the speed profile (:func:`plant.gait.distance_along`); spline paths:
    ``p = p0 + P(d)``, ``v_r = P'(d) v``, ``a_r = P'(d) a + P''(d) v^2`` (the centripetal term); a steering line:
    ``p = p0 + (d, v_l t_w)``, ``v_r = (v, v_l)``, ``a_r = (a, 0)`` with ``t_w`` the walking time.

    Returns
    -------
    xr : ndarray (6,)
        ``[p, v_r]`` [m, m/s] (height ``z_ref_m``).
    rate : ndarray (6,)
        ``[v_r, a_r]`` [m/s, m/s^2].
    heading : float
        The heading reference [rad]: the tangent's direction in (-pi, pi] (``heading = "tangent"``) or 0, plus
        the yaw rate times the walking time (the gait wraps the heading error).
    yaw_rate : float
        Its rate [rad/s]: the curvature times the speed (tangent) plus the yaw rate.
    """
    xr = np.array([p0[0], p0[1], z_ref_m, 0.0, 0.0, 0.0])
    rate = np.zeros(6)
    if not walking:
        return xr, rate, 0.0, 0.0
    t_walk = float(breakpoints[0][0])
    dist, speed, accel = distance_along(np.asarray(breakpoints, dtype=float), t_s)
    omega = table[T_YAW_RATE]
    if table[T_KIND] == KIND_LINE:
        lateral = table[T_LATERAL]
        xr[:2] = p0[0] + dist, p0[1] + lateral * (t_s - t_walk)
        xr[3:5] = speed, lateral
        rate[:2], rate[3] = (speed, lateral), accel
        return xr, rate, omega * (t_s - t_walk), omega
    pos, der, curv = path_point(table, dist)
    xr[:2] = p0[:2] + pos
    xr[3:5] = der * speed
    rate[:2] = der * speed
    rate[3:5] = der * accel + curv * speed * speed
    heading, yaw_rate = omega * (t_s - t_walk), omega
    if table[T_TANGENT] > 0.0:
        heading += math.atan2(der[1], der[0])
        yaw_rate += (der[0] * curv[1] - der[1] * curv[0]) * speed
    return xr, rate, heading, yaw_rate
