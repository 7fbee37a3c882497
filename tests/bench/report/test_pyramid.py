"""The friction-pyramid figure (bench/report/pyramid.py) and the scene it reads (bench/report/scene.py).

The counts of points outside the pyramid are checked against a plain loop over the log's rows, written
from the definition (stance feet of the trot pair, loaded, ``max(|u_x|, |u_y|) - mu u_z > 1e-4 N``).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from bench.report import pyramid as pp
from bench.report.scene import Scene, scene_from_metadata, scene_from_table
from plant.exceptions import InputError
from plant.params import HuskyParams
from tests.support.logs import synthetic_log

STANCE = {0: ("FR", "HL"), 1: ("FL", "HR")}  # trot pairs, front foot first (docs/design.md)


def _scene(**changes) -> Scene:
    base = scene_from_table({"ground": {"mu_s": 0.2}})
    return Scene(**{**base.__dict__, **changes})


def _loop_count(log, mu_of_x, u_min, predicted=False):
    """(outside, loaded, below u_min) counted row by row."""
    outside = loaded = below = 0
    for r in range(len(log)):
        pair = int(log["stance_pair"].iat[r])
        if pair < 0:
            continue
        for j, leg in enumerate(STANCE[pair]):
            if predicted:
                u = [log[f"grf_pred_{j + 1}_{a}"].iat[r] for a in "xyz"]
                if not all(math.isfinite(v) for v in u):
                    continue
                mu = mu_of_x(None)
            else:
                u = [log[f"grf_{leg}_{a}"].iat[r] for a in "xyz"]
                mu = mu_of_x(log[f"foot_{leg}_x"].iat[r])
            if u[2] < u_min:
                below += 1
                continue
            loaded += 1
            if max(abs(u[0]), abs(u[1])) - mu * u[2] > 1e-4:
                outside += 1
    return outside, loaded, below


def test_outside_counts_match_a_row_by_row_count_of_the_log():
    log = synthetic_log(600, seed=3)
    log.loc[log.index[:40], "stance_pair"] = -1  # a standing phase: not counted
    scene = _scene(mu_s=0.15, model_mu_s=0.3, u_min_N=20.0)
    actual, predicted = pp.run_points(log, scene)
    assert (actual.n_outside, actual.n, actual.below_u_min) == _loop_count(log, lambda x: 0.15, 20.0)
    assert (predicted.n_outside, predicted.n, predicted.below_u_min) == _loop_count(log, lambda x: 0.3, 20.0,
                                                                                    predicted=True)
    assert 0 < actual.n_outside < actual.n and predicted.source == pp.PREDICTED
    # every point counted outside lies outside the unit square, every other one inside it
    assert np.all(np.maximum(np.abs(actual.x), np.abs(actual.y))[actual.outside] > 1.0)
    assert np.all(np.maximum(np.abs(actual.x), np.abs(actual.y))[~actual.outside] <= 1.0 + 1e-4)


def test_the_figure_shows_the_counts_of_every_enforcer():
    logs = {"none": synthetic_log(300, seed=1), "erg": synthetic_log(300, seed=2)}
    scene = _scene(u_min_N=1.0)
    fig = pp.figure_pyramid(logs, scene, "t")
    try:
        panels = [ax for ax in fig.axes if ax.get_title()]
        assert [ax.get_title() for ax in panels] == ["none", "erg"]
        for ax, (name, log) in zip(panels, logs.items()):
            texts = [t.get_text() for t in ax.get_legend().get_texts()]
            shown = int(re.search(r"actual outside: (\d+)", " ".join(texts)).group(1))
            assert shown == _loop_count(log, lambda x: 0.2, 1.0)[0]
            square = ax.get_lines()[0]
            assert np.allclose(np.abs(square.get_xdata()), 1.0) and np.allclose(np.abs(square.get_ydata()), 1.0)
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    caption = pp.caption({name: pp.run_points(log, scene) for name, log in logs.items()})
    assert "`none`: actual" in caption and "`erg`: actual" in caption


def test_a_patch_changes_the_friction_of_the_feet_inside_it_only():
    log = synthetic_log(500, seed=4)
    plain = _scene(mu_s=0.3)
    from bench.report.scene import Patch

    patched = _scene(mu_s=0.3, patches=(Patch(-10.0, 0.05, 0.05),))  # hind feet (x < 0.05) on ice
    a0, a1 = pp.actual_points(log, plain), pp.actual_points(log, patched)
    assert a1.n_outside == _loop_count(log, lambda x: 0.05 if x < 0.05 else 0.3, 1.0)[0]
    assert a1.n_outside > a0.n_outside
    front = np.isin(a1.leg, (0, 1))  # FR, FL stay on the surface's mu_s
    assert np.array_equal(a0.outside[front], a1.outside[front])


def test_without_a_prediction_the_tip_force_at_the_command_is_recovered_from_h_w():
    """For the ERG the predicted GRF is the TIP split at its command: the h_w rows give it back exactly."""
    import bench

    log = bench.run("short", "erg", **{"run.n_steps": 1}).log
    scene = scene_from_metadata({"scenario_toml": "[ground]\nmu_s = 0.6\n"})
    predicted = pp.predicted_points(log, scene)
    blank = log.copy()
    for i in (1, 2):
        for a in "xyz":
            blank[f"grf_pred_{i}_{a}"] = np.nan
    recovered = pp.predicted_points(blank, scene)
    assert predicted.source == pp.PREDICTED and recovered.source == pp.TIP_AT_COMMAND
    assert predicted.n == recovered.n > 0
    assert np.allclose(predicted.x, recovered.x, atol=1e-9) and np.allclose(predicted.y, recovered.y, atol=1e-9)


def test_on_a_slope_the_forces_are_measured_in_the_surface_frame():
    log = synthetic_log(200, seed=5)
    slope = 10.0
    c, s = math.cos(math.radians(slope)), math.sin(math.radians(slope))
    for leg in ("FR", "FL", "HR", "HL"):  # a force that is purely normal to the 10-degree surface
        uz = log[f"grf_{leg}_z"].to_numpy().copy()
        log[f"grf_{leg}_x"] = -s * uz
        log[f"grf_{leg}_y"] = 0.0
        log[f"grf_{leg}_z"] = c * uz
    flat = pp.actual_points(log, _scene(mu_s=0.1))
    tilted = pp.actual_points(log, _scene(mu_s=0.1, slope_deg=slope))
    assert flat.n_outside == flat.n  # tan(10 deg) = 0.18 > 0.1 on level ground
    assert tilted.n_outside == 0 and np.allclose(tilted.x, 0.0, atol=1e-12)


# ------------------------------------------------------------------ the scene
def test_the_body_box_comes_back_from_the_inertia_of_a_box():
    hips = HuskyParams().hip_offsets
    m, (a, b, c) = 4.3, (0.4, 0.2, 0.2)
    inertia = np.array([b * b + c * c, a * a + c * c, a * a + b * b]) * m / 12.0
    from bench.report.scene import body_box_from_inertia

    assert np.allclose(body_box_from_inertia(m, inertia, hips), (a, b, c))
    assert np.allclose(body_box_from_inertia(m, np.array([1.0, 0.01, 0.01]), hips), (0.4, 0.2, 0.1))  # not a box


def test_the_scene_reads_slope_patches_events_and_model_friction():
    table = {
        "ground": {"mu_s": 0.3, "slope_deg": 8.0, "patches": [{"x_min_m": 0.5, "x_max_m": 1.0, "mu_s": 0.05}]},
        "model": {"mu_s": 0.4},
        "controller": {"u_min_N": 2.0},
        "events": [{"type": "push", "t_s": 1.0, "force_N": [0.0, 30.0, 0.0], "duration_s": 0.1},
                   {"type": "payload", "t_s": 2.0, "mass_kg": 1.5},
                   {"type": "speed", "t_s": 3.0, "speed_mps": 0.6, "ramp_s": 0.5}],
    }
    scene = scene_from_table(table)
    assert scene.mu_s == 0.3 and scene.model_mu_s == 0.4 and scene.u_min_N == 2.0
    assert np.allclose(scene.mu_at([0.4, 0.5, 0.99, 1.0]), [0.3, 0.05, 0.05, 0.3])
    assert math.isclose(float(scene.ground_z(1.0)), math.tan(math.radians(8.0)))
    R = scene.surface_rotation()
    assert np.allclose(R @ R.T, np.eye(3))
    normal = np.array([-math.sin(math.radians(8.0)), 0.0, math.cos(math.radians(8.0))])  # the plane z = x tan(8 deg)
    assert np.allclose(R @ normal, [0.0, 0.0, 1.0])
    assert [e.kind for e in scene.active_events(1.05)] == ["push"]
    assert [e.kind for e in scene.active_events(2.5)] == ["payload"]
    assert [e.kind for e in scene.active_events(3.4)] == ["payload", "speed"]
    assert scene.active_events(0.5) == []
    default = scene_from_table({})
    assert default.slope_deg == 0.0 and default.patches == () and default.events == ()


@pytest.mark.parametrize("table, key", [
    ({"ground": {"slope_deg": "steep"}}, "ground.slope_deg"),
    ({"ground": {"patches": [{"x_min_m": 0.0, "mu_s": 0.1}]}}, "ground.patches[0].x_max_m"),
    ({"events": [{"type": "push", "t_s": 1.0, "force_N": [1.0, 2.0]}]}, "events[0].force_N"),
    ({"events": [{"t_s": 1.0}]}, "events[0].type"),
    ({"robot": {"mass": -1.0}}, "robot.mass"),
])
def test_a_bad_scene_value_names_its_key(table, key):
    with pytest.raises(InputError, match=re.escape(key)):
        scene_from_table(table)
