"""The force-bound rows in the closed loop (``[model] constraints = [..., "force_bound"]``, ``force_max_N``):
the observation's hips, the logged per-class minima, and every enforcer's claim on ``short`` with a bound that
binds (0.95 of the largest TIP normal force ``none`` asks for; 0.8 is below the static share of the weight on
this robot, docs/tip.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bench
from bench.loop.enforcers import parse_assignment
from bench.scenario import load_scenario
from governors import tip
from tests.support.claiming_enforcers import closed_loop_enforcers

BOUND = ["unilateral", "friction", "force_bound"]


@pytest.fixture(scope="module")
def plain():
    return bench.run("short", "none")


@pytest.fixture(scope="module")
def bounded(plain):
    log = plain.log[plain.log["stance_pair"] >= 0]
    sc = load_scenario("short")
    peak = float((log[["h_w_4", "h_w_9"]].to_numpy() + sc.u_min_N).max())
    return sc.with_overrides({"model.constraints": BOUND, "model.force_max_N": round(0.95 * peak, 3)})


def test_the_set_override_reads_the_list():
    assert parse_assignment('model.constraints=["unilateral", "friction", "force_bound"]', "--set") == (
        "model.constraints", BOUND)


def test_without_the_key_the_bound_columns_are_nan_and_its_metrics_zero(plain):
    log = plain.log
    walk = log[log["stance_pair"] >= 0]
    assert log["h_w_min_force_bound"].isna().all() and log["h_r_min_force_bound"].isna().all()
    np.testing.assert_array_equal(walk["h_w_min"], np.fmin(walk["h_w_min_friction"], walk["h_w_min_unilateral"]))
    np.testing.assert_array_equal(walk["h_w_min_unilateral"], np.fmin(walk["h_w_4"], walk["h_w_9"]))
    assert plain.summary["model_violation_steps_force_bound"] == 0
    assert math.isnan(plain.summary["model_violation_max_force_bound_N"])


def test_the_bound_changes_no_arithmetic_of_the_papers_rows(plain, bounded):
    """``none`` ignores the bound: the same commands, the same paper rows, the bound's own columns beside them."""
    run = bench.run(bounded, "none")
    assert run.summary["model_violation_steps_force_bound"] > 0  # the bound binds
    paper = [f"h_{at}_{k}" for at in "wr" for k in range(10)] + ["a_x", "a_y", "a_z", "h_w_min_friction"]
    np.testing.assert_array_equal(run.log[paper].to_numpy(), plain.log[paper].to_numpy())
    walk = run.log[run.log["stance_pair"] >= 0]
    np.testing.assert_array_equal(walk["h_w_min"], walk[[f"h_w_min_{c}" for c in tip.ROW_CLASSES]].min(axis=1))
    assert run.summary["model_violation_steps"] == int((walk["h_w_min"] < -1e-4).sum())


def test_the_observed_hips_are_the_plants(bounded):
    """Each stance leg's hip is ``p_B + R_B l_h`` of the plant's state: over a stance the foot stays and the hip is
    the leg's length away from it (the plant's leg lengths, about 0.45-0.55 m)."""
    run = bench.run(bounded, "none", record_observations=True)
    obs = run.observations[len(run.observations) // 2]
    assert obs.force_max_N == bounded.model.force_max_N and obs.n_bound_rows == 1
    assert obs.row_classes == ("friction", "unilateral", "force_bound")
    length = np.linalg.norm(obs.stance_hips - obs.stance_feet, axis=1)
    assert np.all((length > 0.35) & (length < 0.65))
    offsets = bounded.husky.hip_offsets[list(obs.stance_pair)]
    assert np.linalg.norm(obs.stance_hips - obs.x_p[0:3], axis=1) == pytest.approx(np.linalg.norm(offsets, axis=1),
                                                                                  abs=1e-9)


@pytest.mark.parametrize("name", closed_loop_enforcers())
def test_every_enforcer_that_claims_a_feasible_command_keeps_every_enabled_row(bounded, name):
    run = bench.run(bounded, name)
    log = run.log
    walk = log[log["stance_pair"] >= 0]
    claimed = walk[~walk["fallback"] & (walk["solver_status"] != "model_infeasible")]
    assert not run.summary["fell"] and len(claimed) > 0.9 * len(walk)
    assert (claimed["h_w_min"] >= -1e-4).all()
    for cls in ("friction", "unilateral", "force_bound"):
        assert (claimed[f"h_w_min_{cls}"] >= -1e-4).all(), cls
