"""Compiled (numba) twin of :mod:`plant.path`: a packed path's point and the target reference along it.

:mod:`plant.path` is the readable NumPy reference and builds the packed table (:data:`plant.path.PATH_TABLE`);
``tests/plant/test_path.py`` holds the two equal. Allocation-free.
"""

from __future__ import annotations

import math

from numba import njit

from plant.gait_fast import SP_BREAKPOINTS, distance_along
from plant.path import KIND_LINE, T_COEF, T_KIND, T_LATERAL, T_LENGTH, T_NSEG, T_PERIODIC, T_STEP, T_TANGENT, T_YAW_RATE


@njit(cache=True)
def path_point(table, s, out):
    """Position, tangent and second derivative of a packed spline path at arc length ``s`` [m] into ``out`` (6,)
    ``[x, y, x', y', x'', y'']`` (ref. :func:`plant.path.path_point`)."""
    n, h, length = int(table[T_NSEG]), table[T_STEP], table[T_LENGTH]
    if table[T_PERIODIC] > 0.0:
        s = s - length * math.floor(s / length)
    straight = 0.0
    if s > length and table[T_PERIODIC] == 0.0:
        straight = s - length
        s = length
    elif s < 0.0:
        straight = s
        s = 0.0
    k = min(n - 1, max(0, int(s / h)))
    t = s - k * h
    for j in range(2):
        b = T_COEF + 8 * k + 4 * j
        c0, c1, c2, c3 = table[b], table[b + 1], table[b + 2], table[b + 3]
        out[j] = c0 + t * (c1 + t * (c2 + t * c3))
        out[2 + j] = c1 + t * (2.0 * c2 + 3.0 * t * c3)
        out[4 + j] = 2.0 * c2 + 6.0 * t * c3
    if straight != 0.0:
        for j in range(2):
            out[j] += straight * out[2 + j]
            out[4 + j] = 0.0


@njit(cache=True)
def path_reference(t, walking, p0, z_ref, profile, table, xr, rate, point):
    """The target reference along a steering path into ``xr``, ``rate`` (6,) (``point`` (6,) scratch); returns
    ``(heading [rad], yaw rate [rad/s])`` (ref. :func:`plant.path.path_reference`)."""
    xr[0] = p0[0]
    xr[1] = p0[1]
    xr[2] = z_ref
    for k in range(3, 6):
        xr[k] = 0.0
    for k in range(6):
        rate[k] = 0.0
    if not walking:
        return 0.0, 0.0
    t_walk = profile[SP_BREAKPOINTS]  # the first breakpoint's time
    dist, speed, accel = distance_along(profile, t)
    omega = table[T_YAW_RATE]
    if table[T_KIND] == KIND_LINE:
        lateral = table[T_LATERAL]
        xr[0] = p0[0] + dist
        xr[1] = p0[1] + lateral * (t - t_walk)
        xr[3] = speed
        xr[4] = lateral
        rate[0] = speed
        rate[1] = lateral
        rate[3] = accel
        return omega * (t - t_walk), omega
    path_point(table, dist, point)
    for j in range(2):
        xr[j] = p0[j] + point[j]
        xr[3 + j] = point[2 + j] * speed
        rate[j] = point[2 + j] * speed
        rate[3 + j] = point[2 + j] * accel + point[4 + j] * speed * speed
    heading = omega * (t - t_walk)
    yaw_rate = omega
    if table[T_TANGENT] > 0.0:
        heading += math.atan2(point[3], point[2])
        yaw_rate += (point[2] * point[5] - point[3] * point[4]) * speed
    return heading, yaw_rate
