"""The animation's drawing (bench/report/animation_view.py): body rotations, the support hull and friction margin, the
scenario's events, patches and slope, and the rings on a sliding or friction-limited foot."""

from __future__ import annotations

import math

import numpy as np

from bench.report import animation_view
from bench.report.scene import scene_from_table
from plant.state import LEG_NAMES
from tests.support.logs import synthetic_log


def test_rotations_give_back_the_logged_zyx_angles():
    rng = np.random.default_rng(1)
    roll, pitch, yaw = rng.uniform(-0.5, 0.5, (3, 50))
    R = animation_view.rotations(roll, pitch, yaw)
    assert np.allclose(np.einsum("nij,nkj->nik", R, R), np.eye(3))
    assert np.allclose(np.arctan2(R[:, 2, 1], R[:, 2, 2]), roll)  # as bench.loop.falls.fall_check reads them
    assert np.allclose(-np.arcsin(R[:, 2, 0]), pitch)
    assert np.allclose(np.arctan2(R[:, 1, 0], R[:, 0, 0]), yaw)


def test_convex_hull_and_friction_margin():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.2, 0.7]])
    hull = animation_view.convex_hull(square)
    assert sorted(map(tuple, hull)) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    area = 0.5 * abs(np.dot(hull[:, 0], np.roll(hull[:, 1], 1)) - np.dot(hull[:, 1], np.roll(hull[:, 0], 1)))
    assert math.isclose(area, 1.0)
    u = np.array([[0.0, 0.0, 10.0], [2.0, -1.0, 10.0], [-3.0, 1.0, 10.0], [1.0, 0.0, 0.0]])
    margin = animation_view.friction_margin(u, np.full(4, 0.2))
    assert np.allclose(margin[:3], [1.0, 0.0, -0.5]) and np.isnan(margin[3])


def _figure(log, scene, window=(0.0, 0.35)):
    track = animation_view.Track.from_log("x", log, scene.u_min_N)
    return animation_view.AnimationFigure({"x": track}, scene, window, 1.0)


def test_events_patches_and_slope_of_the_scenario_are_drawn():
    """The stress scenarios' additions (read from the scenario table) show up in the picture."""
    log = synthetic_log(400)
    scene = scene_from_table({
        "ground": {"mu_s": 0.2, "slope_deg": 10.0, "patches": [{"x_min_m": 0.1, "x_max_m": 0.3, "mu_s": 0.05}]},
        "events": [{"type": "push", "t_s": 0.1, "force_N": [20.0, 0.0, 0.0], "duration_s": 0.1},
                   {"type": "payload", "t_s": 0.25, "mass_kg": 1.5}],
    })
    figure = _figure(log, scene)
    try:
        panel = figure.panels[0]
        ground = panel.side.get_lines()[0]
        x, z = ground.get_xdata(), ground.get_ydata()
        assert math.isclose((z[1] - z[0]) / (x[1] - x[0]), math.tan(math.radians(10.0)))
        assert any("0.05" in t.get_text() for t in panel.side.texts)  # the patch's label
        event, side_push, top_push = panel.pushes[0]
        figure.update(0.05, 0.0)
        assert not side_push.get_visible() and panel.events.get_text() == ""
        figure.update(0.15, 0.1)
        assert side_push.get_visible() and top_push.get_visible() and panel.events.get_text() == "push 20 N"
        figure.update(0.3, 0.25)
        assert not side_push.get_visible() and panel.events.get_text() == "payload +1.5 kg"
        assert figure.clock.get_text().strip() == "t =  0.300 s"
        timeline = [t.get_text() for t in figure.timeline.texts]
        assert timeline == ["push 20 N", "payload +1.5 kg"]
    finally:
        figure.close()


def test_a_loaded_foot_that_slid_since_the_previous_frame_is_ringed():
    log = synthetic_log(400)
    for leg in LEG_NAMES:
        log[f"slid_{leg}_m"] = 0.0
    log["sliding_1"] = log["sliding_2"] = False
    rows = log.index[(log["time_s"] > 0.10) & (log["time_s"] <= 0.12)]
    log.loc[rows, "slid_FR_m"] = np.linspace(0.0, 0.002, len(rows))  # FR (in stance, loaded) slides 2 mm
    log.loc[log.index[log["time_s"] > 0.12], "slid_FR_m"] = 0.002
    scene = scene_from_table({"ground": {"mu_s": 0.2}})
    figure = _figure(log, scene)
    try:
        panel = figure.panels[0]
        figure.update(0.08, 0.05)
        assert len(panel.rings[0].get_offsets()) == 0 and panel.status.get_text() == ""
        figure.update(0.13, 0.08)
        row = panel.track.row_at(0.13)
        assert np.allclose(panel.rings[0].get_offsets(), [[log["foot_FR_x"].iat[row], log["foot_FR_z"].iat[row]]])
        assert panel.status.get_text() == "sliding: FR 2.00 mm"
        figure.update(0.2, 0.15)
        assert len(panel.rings[0].get_offsets()) == 0
    finally:
        figure.close()


def test_a_stance_foot_flagged_at_its_friction_limit_is_ringed_however_little_it_slid():
    log = synthetic_log(400)
    for leg in LEG_NAMES:
        log[f"slid_{leg}_m"] = 0.0
    log["sliding_1"] = log["sliding_2"] = False
    flagged = log.index[(log["time_s"] > 0.30) & (log["time_s"] <= 0.31)]  # pair 1: stance foot 2 is HR
    assert set(log.loc[flagged, "stance_pair"]) == {1}
    log.loc[flagged, "sliding_2"] = True
    figure = _figure(log, scene_from_table({"ground": {"mu_s": 0.2}}))
    try:
        panel = figure.panels[0]
        figure.update(0.33, 0.28)
        row = panel.track.row_at(0.33)
        assert np.allclose(panel.rings[1].get_offsets(), [[log["foot_HR_x"].iat[row], log["foot_HR_y"].iat[row]]])
        assert panel.status.get_text() == "sliding: HR 0.00 mm"
        figure.update(0.38, 0.33)
        assert len(panel.rings[1].get_offsets()) == 0
    finally:
        figure.close()


def test_the_top_view_draws_the_path_reference_and_where_on_it_the_target_is():
    """Issue 21: the top view shows the reference's whole path (``xr_px``, ``xr_py``: here a circle of 1 m) as a
    line, and a marker at the reference point of the frame's row."""
    log = synthetic_log(400)
    angle = 0.2 * log["time_s"].to_numpy()  # 0.2 m/s on R = 1 m
    log["xr_px"], log["xr_py"] = np.sin(angle), 1.0 - np.cos(angle)
    figure = _figure(log, scene_from_table({"ground": {"mu_s": 0.2}, "target": {"path": "circle"}}))
    try:
        panel = figure.panels[0]
        assert np.allclose(panel.reference.get_xdata(), log["xr_px"]) and np.allclose(panel.reference.get_ydata(),
                                                                                     log["xr_py"])
        figure.update(0.3, 0.2)
        row = panel.track.row_at(0.3)
        assert np.allclose(panel.reference_point.get_offsets(), [[log["xr_px"][row], log["xr_py"][row]]])
    finally:
        figure.close()
