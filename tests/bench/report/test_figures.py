"""The report's figures (bench/report/figures.py): friction bounds at mu_s times the normal force, one column per
enforcer, a logarithmic compute-time axis."""

from __future__ import annotations

import numpy as np

from bench import report
from tests.support.logs import synthetic_log


def test_figure_grf_draws_the_friction_bounds_at_mu_times_normal_force():
    log = synthetic_log(200)
    fig = report.figure_grf(log, 0.3, "t")
    ax = fig.axes[0]  # FR, x
    lines = ax.get_lines()
    bound = lines[1].get_ydata()
    uz = log["grf_FR_z"].to_numpy()
    contact = uz > 1e-9
    assert np.allclose(bound[contact], 0.3 * uz[contact])
    assert np.all(np.isnan(bound[~contact]))
    assert np.allclose(lines[2].get_ydata()[contact], -0.3 * uz[contact])
    assert lines[1].get_linestyle() == "--"
    report.figures._pyplot().close(fig)


def test_figure_compare_has_one_column_per_enforcer():
    logs = {name: synthetic_log(100, seed=k) for k, name in enumerate(("none", "erg", "qp", "mpc"))}
    fig = report.figure_compare(logs, 0.2, "t")
    titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
    assert titles == ["none", "erg", "qp", "mpc"] and len(fig.axes) == 12
    report.figures._pyplot().close(fig)


def test_compute_time_axis_is_logarithmic():
    fig = report.figure_compute_times(None, {"erg": synthetic_log(100)}, "t")
    assert fig.axes[0].get_xscale() == "log"
    report.figures._pyplot().close(fig)


def test_the_top_view_is_drawn_for_a_path_that_leaves_the_line():
    from bench.report import figures

    straight = synthetic_log(400, seed=1)
    straight["xr_py"] = 0.0
    assert not figures.leaves_the_line(straight)
    curved = synthetic_log(400, seed=2)
    th = 0.2 * curved["time_s"].to_numpy()
    curved["xr_px"], curved["xr_py"] = np.sin(th), 1.0 - np.cos(th)
    assert figures.leaves_the_line(curved)
    fig = figures.figure_top_view({"none": curved, "erg": curved}, "top view")
    assert len(fig.axes) == 2 and fig.axes[0].get_aspect() == 1.0
    assert [line.get_label() for line in fig.axes[0].lines[:2]] == ["reference", "CoM"]
    figures._pyplot().close(fig)
