"""The comparison itself: on the slippery scenario the constraint binds and the enforcers enforce it.

These are the closed-loop claims the reports rest on, checked on the first 8 trot steps of `slippery`
(the paper's run at mu_s = 0.05) so that the default test run stays short. The full-length figures are in
`reports/slippery/`.
"""

from __future__ import annotations

import numpy as np
import pytest

import bench
from bench.report import binding_note

SOLVER_TOLERANCE_N = 1e-4
SHORT = {"run.n_steps": 8}


@pytest.fixture(scope="module")
def baseline():
    return bench.run("slippery", "none", **SHORT)


def test_slippery_target_violates_the_model_constraint(baseline):
    s = baseline.summary
    assert not s["fell"]
    assert s["model_violation_steps"] > 100
    assert s["model_violation_max_N"] > 0.5


def test_paper_target_never_violates_the_model_constraint():
    # The finding the paper report states: with the paper's mu_s = 0.2 the constraint never binds.
    s = bench.run("paper", "none", **SHORT).summary
    assert s["model_violation_steps"] == 0


@pytest.mark.parametrize(
    "enforcer, options",
    [("erg_recover", {}), ("qp", {}), ("qp", {"solver": "gi_numba"}), ("mpc", {}), ("mpc", {"solver": "gi_numba"})],
    ids=["erg_recover", "qp-osqp", "qp-gi_numba", "mpc-osqp", "mpc-gi_numba"],
)
def test_enforcers_keep_the_applied_model_constraint(enforcer, options, baseline):
    s = bench.run("slippery", enforcer, enforcer_options=options, **SHORT).summary
    assert not s["fell"]
    assert s["fallbacks"] == 0
    assert s["model_violation_steps"] == 0, s
    assert s["model_violation_max_N"] <= SOLVER_TOLERANCE_N
    # The friction side of the plant: enforcing the model constraint does not increase sliding.
    assert s["slip_distance_m"] <= baseline.summary["slip_distance_m"] * 1.05
    assert s["sliding_distance_m"] <= baseline.summary["sliding_distance_m"] * 1.05
    assert s["friction_limit_steps"] <= baseline.summary["friction_limit_steps"]


def test_literal_erg_chatters_at_the_boundary_but_cuts_the_violation(baseline):
    s = bench.run("slippery", "erg", **SHORT).summary
    assert not s["fell"]
    # Algorithm 1 cannot restore feasibility after a stance switch (docs/erg.md): some steps stay infeasible,
    # but its violation is two orders of magnitude below the unenforced one.
    assert 0 < s["model_violation_steps"] < baseline.summary["model_violation_steps"]
    assert s["model_violation_max_N"] < 0.05 * baseline.summary["model_violation_max_N"]


def test_report_states_whether_the_constraint_binds(baseline):
    import pandas as pd

    row = {"enforcer": "none", "status": "ok", "model_violation_steps": 0, "model_violation_max_N": 0.0}
    assert "never binds" in "".join(binding_note(pd.DataFrame([row])))
    row.update(model_violation_steps=12, model_violation_max_N=0.5)
    assert "12 control steps" in "".join(binding_note(pd.DataFrame([row])))
    assert binding_note(pd.DataFrame([{**row, "enforcer": "erg"}])) == []


@pytest.fixture(scope="module")
def paper_placement_runs():
    return {name: bench.run("paper_placement", name) for name in ("none", "erg", "erg_recover", "qp")}


def test_paper_placement_violates_the_model_on_the_papers_surface(paper_placement_runs):
    s = paper_placement_runs["none"].summary
    assert not s["fell"]
    assert s["model_violation_steps"] > 1000  # measured 2915 of 50,000, from t = 4.99 s on
    assert s["model_violation_max_N"] > 0.5  # measured 0.90 N


def test_literal_erg_does_nothing_when_the_target_crosses_the_boundary_with_the_applied_reference(paper_placement_runs):
    # K_p,x = 0 (the authors' gains): x_w lags x_r only in p_x, which the constraint rows do not see, so h_w = h_r.
    # When the target leaves the feasible set mid-stance both become infeasible in the same step, and every
    # term of Algorithm 1 is then proportional to r_k r_k^T (x_r - x_w) = 0: the literal ERG applies exactly
    # what no enforcement applies (docs/erg.md).
    none_log, erg_log = paper_placement_runs["none"].log, paper_placement_runs["erg"].log
    assert np.array_equal(none_log[["a_x", "a_y", "a_z"]].to_numpy(), erg_log[["a_x", "a_y", "a_z"]].to_numpy())
    assert (paper_placement_runs["erg"].summary["model_violation_steps"]
            == paper_placement_runs["none"].summary["model_violation_steps"])


@pytest.mark.parametrize("name", ["erg_recover", "qp"])
def test_restoring_enforcers_keep_the_model_constraint_on_paper_placement(name, paper_placement_runs):
    s = paper_placement_runs[name].summary
    assert not s["fell"]
    assert s["model_violation_steps"] == 0
    assert s["model_violation_max_N"] <= SOLVER_TOLERANCE_N
