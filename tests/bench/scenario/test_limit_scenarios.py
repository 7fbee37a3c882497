"""The limit scenarios (force_limited, heavy, limits_slippery, workspace; docs/harness.md): each binds what its
header says it binds, and every enforcer that claims a feasible command keeps every enabled row on them."""

from __future__ import annotations

import numpy as np
import pytest

import bench
from bench.runs.compare import load_scenario_with_sets

LIMIT_SCENARIOS = ("force_limited", "heavy", "limits_slippery", "workspace")
STRICT = (pytest.param("erg_recover", marks=pytest.mark.slow),  # its bound kernel compiles for ~30 s of CPU
          "qp:gi_numba", "qp", "mpc:gi_numba")
MODEL_TOL_N = 1e-4
"""The model-violation tolerance of bench.analysis.metrics (solver tolerances)."""


def _short(name: str, n_steps: int = 6):
    scenario, _ = load_scenario_with_sets(name, [f"run.n_steps={n_steps}"])
    return scenario


def _walking(log):
    return log[log["stance_pair"] >= 0]


@pytest.mark.parametrize("name", LIMIT_SCENARIOS)
def test_every_limit_scenario_limits_the_plant(name):
    scenario = _short(name)
    assert scenario.actuators is not None and scenario.actuators.enabled


@pytest.mark.parametrize("name", ["force_limited", "heavy", "limits_slippery"])
def test_the_force_scenarios_give_the_model_the_bound(name):
    model = _short(name).model
    assert "force_bound" in model.constraints and np.isfinite(model.force_max_N)


def test_workspace_gives_the_model_the_joint_range_rows():
    model = _short("workspace").model
    assert model.workspace and model.constraints == ("unilateral", "friction", "workspace")


@pytest.mark.parametrize("label", STRICT)
@pytest.mark.parametrize("name", LIMIT_SCENARIOS)
def test_a_claimed_feasible_command_keeps_every_enabled_row(name, label):
    """Every strict enforcer, every limit scenario (erg_recover with the bound in the slow run: ``-m slow``)."""
    log = _walking(bench.run(_short(name), label).log)
    claimed = ~log["fallback"].to_numpy(bool) & ~log["solver_status"].str.contains("infeasible").to_numpy(bool)
    h_w_min = log["h_w_min"].to_numpy(float)[claimed]
    assert claimed.any()
    assert np.all(np.isfinite(h_w_min))
    assert h_w_min.min() >= -MODEL_TOL_N, (name, label, float(h_w_min.min()))


def test_force_limited_saturates_none_on_more_than_one_percent_of_the_walk():
    short = _short("force_limited")
    limited = bench.run(short, "none")
    walking = _walking(limited.log)
    assert limited.summary["actuator_saturated_steps"] >= 0.01 * len(walking)
    assert limited.summary["actuator_saturated_fraction"] == limited.summary["actuator_saturated_steps"] / len(walking)
    assert limited.summary["leg_force_peak_N"] <= short.actuators.leg_force_max_N + 1e-9
    # the consequence: the same run without the limit slides less and stands higher
    free = bench.run(load_scenario_with_sets("grippy", ["run.n_steps=6"])[0], "none")
    assert free.summary["actuator_saturated_steps"] == 0
    assert free.summary["leg_force_peak_N"] > short.actuators.leg_force_max_N
    assert walking["p_z"].min() < _walking(free.log)["p_z"].min() - 1e-3


def test_workspace_puts_joints_on_their_stops():
    summary = bench.run(_short("workspace", 8), "none").summary
    assert summary["joint_stop_steps"] > 0
