"""The log DataFrame built after the loop (bench.loop.log): the TIP rows, the friction columns, row by row."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.analysis.schema import COLUMN_NAMES, check_log
from bench.loop import log
from bench.loop.plan import plan_run
from bench.loop.run import drive
from bench.scenario import load_scenario
from governors import tip, tip_fast
from governors.none import NoEnforcer


@pytest.fixture(scope="module")
def short_plan():
    plan = plan_run(load_scenario("short"))
    return plan, drive(plan, NoEnforcer())


def test_the_log_of_the_first_rows_is_the_first_rows_of_the_log(short_plan):
    """Every column is computed row by row: the log of a run cut short (a fall) is the whole log's first rows."""
    plan, outcome = short_plan
    whole = log.build_log(plan, outcome.n_rows)
    n = plan.rows.stand_rows + 40
    first = log.build_log(plan, n)
    check_log(first)
    assert len(whole) == plan.rows.n_rows and len(first) == n and tuple(first.columns) == COLUMN_NAMES
    assert first.equals(whole.iloc[:n])
    standing = first["stance_pair"] < 0
    assert first.loc[standing, ["h_r_min", "h_w_min", "friction_ratio_1", "violation_2_N"]].isna().all().all()
    assert first.loc[~standing, ["h_r_min", "h_w_min", "violation_1_N"]].notna().all().all()


def test_another_pyramid_fills_only_the_minima():
    """The per-row h columns are the paper pyramid's 10; an 8-face pyramid's rows give h_r_min, h_w_min only."""
    plan = plan_run(load_scenario("short").with_overrides({"model.pyramid_faces": 8, "run.n_steps": 1}))
    outcome = drive(plan, NoEnforcer())
    frame = log.build_log(plan, outcome.n_rows)
    walking = frame["stance_pair"] >= 0
    assert frame[[f"h_w_{i}" for i in range(tip.N_ROWS)]].isna().all().all()
    assert frame.loc[walking, "h_w_min"].notna().all()


def test_logged_tip_values_are_the_compiled_tip_kernel_and_equal_the_reference():
    """The log's h rows come from governors.tip_fast.constraint_values_rows (one coefficient per row, the
    pyramids in the surface frame); it equals governors.tip, level and on a slope."""
    assert log.constraint_values_rows is tip_fast.constraint_values_rows
    rng = np.random.default_rng(3)
    n = 6
    p = rng.normal(scale=0.05, size=(n, 3)) + [0, 0, 0.5]
    feet = np.stack([rng.normal(scale=0.02, size=(n, 3)) + [0.2, -0.1, 0],
                     rng.normal(scale=0.02, size=(n, 3)) + [-0.2, 0.1, 0]], axis=1)
    acc = rng.normal(size=(n, 3))
    mu = rng.uniform(0.1, 0.6, n)
    h = np.empty((n, 10))
    level = np.empty((n, 10))
    tip_fast.constraint_values_batch(p, feet, acc, 4.3, 0.3, 0.3, 1.0, tip.DEFAULT_FACES, level)
    tip_fast.constraint_values_rows(p, feet, acc, 4.3, np.full(n, 0.3), 1.0, tip.DEFAULT_FACES, np.eye(3), h)
    np.testing.assert_array_equal(h, level)  # level ground: the same arithmetic
    for normal in (None, np.array([-math.sin(0.17), 0.0, math.cos(0.17)])):
        frame = tip.surface_frame(normal)
        tip_fast.constraint_values_rows(p, feet, acc, 4.3, mu, 1.0, tip.DEFAULT_FACES, frame, h)
        for i in range(n):
            J_ref, d_ref = tip.acceleration_rows(p[i], feet[i], 4.3, mu[i], 1.0, normal=normal)
            np.testing.assert_allclose(h[i], J_ref @ acc[i] + d_ref, rtol=1e-12, atol=1e-12)
    feet[0, 1] = feet[0, 0]  # coincident feet: NaN rows, no exception
    tip_fast.constraint_values_rows(p, feet, acc, 4.3, mu, 1.0, tip.DEFAULT_FACES, np.eye(3), h)
    assert np.isnan(h[0]).all() and np.isfinite(h[1:]).all()
