"""Curved target paths (plant/path.py, issue 21): the construction, the reference along them, compiled == reference,
and the checks of the path keys."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant import gait_fast as gf
from plant import path as P
from plant import path_fast as pf
from plant.exceptions import InputError
from plant.gait import speed_breakpoints

SLALOM = ((0.0, 0.0), (1.0, 0.4), (2.0, -0.4), (3.0, 0.4), (4.0, 0.0))
PATHS = {
    "circle": P.PathParams("circle", radius_m=1.0),
    "figure_eight": P.PathParams("figure_eight", radius_m=0.6),
    "waypoints": P.PathParams("waypoints", waypoints_m=SLALOM),
    "lateral": P.PathParams(lateral_speed_mps=0.1),
    "spin": P.PathParams(yaw_rate_dps=30.0),
    "fixed": P.PathParams("circle", radius_m=0.8, heading="fixed", yaw_rate_dps=-5.0),
}


def _curvature(table, s):
    _, der, curv = P.path_point(table, s)
    return der[0] * curv[1] - der[1] * curv[0], float(np.hypot(*der))


@pytest.mark.parametrize("name", sorted(PATHS))
def test_compiled_reference_equals_the_readable_one(name):
    table = P.pack_path(PATHS[name])
    bp = np.array([[0.5, 0.3], [3.0, 0.3], [4.0, 0.1]])  # a speed change: the distance and acceleration profile
    profile = gf.pack_speed_profile(bp)
    p0 = np.array([0.01, -0.02, 0.5])
    xr, rate, point = np.empty(6), np.empty(6), np.empty(6)
    for t in np.linspace(0.0, 60.0, 301):
        want = P.path_reference(t, t >= 0.5, p0, 0.48, bp, table)
        heading, yaw_rate = pf.path_reference(t, t >= 0.5, p0, 0.48, profile, table, xr, rate, point)
        np.testing.assert_allclose(xr, want[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(rate, want[1], rtol=0, atol=1e-12)
        assert heading == pytest.approx(want[2], abs=1e-12) and yaw_rate == pytest.approx(want[3], abs=1e-12)


def test_circle_is_parameterised_by_arc_length_with_constant_curvature():
    table = P.pack_path(PATHS["circle"])
    assert table[P.T_LENGTH] == pytest.approx(2.0 * math.pi, rel=1e-6) and table[P.T_PERIODIC] == 1.0
    for s in np.linspace(0.0, 3.0 * table[P.T_LENGTH], 997):  # past one lap: periodic
        kappa, speed = _curvature(table, s)
        pos, _, _ = P.path_point(table, s)
        assert kappa == pytest.approx(1.0, rel=1e-4) and speed == pytest.approx(1.0, abs=1e-6)
        assert math.hypot(pos[0], pos[1] - 1.0) == pytest.approx(1.0, abs=1e-6)  # the centre (0, R)


def test_reference_acceleration_is_centripetal_on_a_circle():
    table = P.pack_path(P.PathParams("circle", radius_m=1.5))
    bp = speed_breakpoints(0.3, 0.5)
    for t in (2.0, 7.3, 31.0):
        xr, rate, heading, yaw_rate = P.path_reference(t, True, np.zeros(3), 0.5, bp, table)
        centre = np.array([0.0, 1.5])
        towards = (centre - xr[:2]) / np.linalg.norm(centre - xr[:2])
        np.testing.assert_allclose(rate[3:5], 0.3**2 / 1.5 * towards, atol=1e-5)
        np.testing.assert_allclose(rate[:2], xr[3:5], atol=0)
        assert yaw_rate == pytest.approx(0.3 / 1.5, rel=1e-4)
        assert math.cos(heading) == pytest.approx(xr[3] / 0.3, abs=1e-6)


@pytest.mark.parametrize("name", ["figure_eight", "waypoints"])
def test_curvature_is_continuous(name):
    table = P.pack_path(PATHS[name])
    s = np.linspace(0.0, table[P.T_LENGTH] * 1.05, 20001)
    kappa = np.array([_curvature(table, v)[0] for v in s])
    step = s[1] - s[0]
    assert np.max(np.abs(np.diff(kappa))) < 50.0 * step  # no jump: bounded by a curvature rate of 50 1/m^2
    assert np.all(np.abs([_curvature(table, v)[1] - 1.0 for v in s[::50]]) < 1e-4)  # arc length


def test_figure_eight_smallest_radius_is_the_radius():
    table = P.pack_path(PATHS["figure_eight"])
    s = np.linspace(0.0, table[P.T_LENGTH], 5001)
    kappa = np.array([_curvature(table, v)[0] for v in s])
    assert np.max(np.abs(kappa)) == pytest.approx(1.0 / 0.6, rel=2e-3)
    assert kappa.min() < 0.0 < kappa.max()  # both turning directions
    np.testing.assert_allclose(P.path_point(table, table[P.T_LENGTH])[0], 0.0, atol=1e-9)  # closed


def test_waypoints_pass_through_the_points_and_go_on_straight():
    table = P.pack_path(PATHS["waypoints"])
    s = np.linspace(0.0, table[P.T_LENGTH], 40001)
    pts = np.array([P.path_point(table, v)[0] for v in s])
    for w in SLALOM:
        assert np.min(np.hypot(*(pts - w).T)) < 2e-3
    _, der0, _ = P.path_point(table, 0.0)
    np.testing.assert_allclose(der0, [1.0, 0.0], atol=1e-4)  # leaves the start along +x
    end, der_end, _ = P.path_point(table, table[P.T_LENGTH])
    after, der_after, curv_after = P.path_point(table, table[P.T_LENGTH] + 0.7)
    np.testing.assert_allclose(after, end + 0.7 * der_end, atol=1e-9)
    np.testing.assert_allclose(curv_after, 0.0, atol=0)


def test_lateral_line_and_spin():
    bp = speed_breakpoints(0.2, 0.5)
    xr, rate, heading, yaw_rate = P.path_reference(2.5, True, np.zeros(3), 0.5, bp, P.pack_path(PATHS["lateral"]))
    np.testing.assert_allclose(xr[:2], [0.4, 0.2])
    np.testing.assert_allclose(rate, [0.2, 0.1, 0, 0.0, 0.0, 0])
    assert heading == 0.0 and yaw_rate == 0.0
    _, _, heading, yaw_rate = P.path_reference(2.5, True, np.zeros(3), 0.5, bp, P.pack_path(PATHS["spin"]))
    assert heading == pytest.approx(math.radians(60.0)) and yaw_rate == pytest.approx(math.radians(30.0))


def test_the_straight_line_is_not_packed_as_a_path():
    table = P.pack_path(P.PathParams())
    assert table[P.T_KIND] == P.KIND_STRAIGHT and not P.PathParams().steering


@pytest.mark.parametrize("kwargs, field", [
    (dict(path="spiral"), "PathParams.path"), (dict(heading="north"), "PathParams.heading"),
    (dict(path="circle", radius_m=0.0), "PathParams.radius_m"),
    (dict(path="circle", radius_m=float("nan")), "PathParams.radius_m"),
    (dict(path="circle", lateral_speed_mps=0.1), "PathParams.lateral_speed_mps"),
    (dict(yaw_rate_dps="fast"), "PathParams.yaw_rate_dps"),
    (dict(path="waypoints"), "PathParams.waypoints_m"),
    (dict(path="waypoints", waypoints_m=[[0, 0]]), "PathParams.waypoints_m"),
    (dict(path="waypoints", waypoints_m=[[0, 0], [0, 0], [1, 0]]), "PathParams.waypoints_m"),
    (dict(path="waypoints", waypoints_m=[[0, 0], [1, "a"]]), "PathParams.waypoints_m"),
    (dict(path="circle", waypoints_m=[[0, 0], [1, 0]]), "PathParams.waypoints_m"),
])
def test_bad_path_keys_are_refused_naming_the_field(kwargs, field):
    with pytest.raises(InputError, match=field):
        P.PathParams(**kwargs)
