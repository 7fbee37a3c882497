"""The closed loop on MuJoCo (``[plant] backend = "mujoco"``): the same harness, controller, enforcers, log and
metrics as on the HROM, only the plant differs (docs/mujoco.md). Long runs are marked slow."""

from __future__ import annotations

import json
import statistics
import tomllib

import numpy as np
import pytest

import bench
from bench.analysis.schema import check_log
from bench.cli import main as cli
from bench.scenario import Scenario, load_scenario
from plant.exceptions import ScenarioError
from tests.support.acceptance import DRIFT_M, SPEED_TOL, TILT_DEG, acceptance

MUJOCO = {"plant.backend": "mujoco"}


@pytest.fixture(scope="module")
def grippy_mujoco():
    return bench.run("grippy", "none", **MUJOCO)


def test_backend_key_is_validated():
    assert load_scenario("paper").plant_backend == "hrom"
    assert load_scenario("paper").with_overrides(MUJOCO).plant_backend == "mujoco"
    with pytest.raises(ScenarioError, match="plant.backend"):
        load_scenario("paper").with_overrides({"plant.backend": "bullet"})
    with pytest.raises(ScenarioError, match="plant.backend"):
        load_scenario("paper").with_overrides({"plant.backend": 1})
    with pytest.raises(ScenarioError, match="mujoco.impratio"):
        load_scenario("paper").with_overrides({"mujoco.impratio": -1.0})
    with pytest.raises(ScenarioError, match="mujoco"):
        load_scenario("paper").with_overrides({"mujoco.viewer": True})
    with pytest.raises(ScenarioError, match="ground.model"):
        load_scenario("paper").with_overrides({**MUJOCO, "ground.model": "regularised"})


def test_grippy_with_none_walks_on_mujoco_within_the_hrom_acceptance_bounds(grippy_mujoco):
    fig = acceptance(grippy_mujoco)
    assert not fig["fell"], grippy_mujoco.summary["fell_reason"]
    assert fig["speed_error"] < SPEED_TOL, fig
    assert fig["max_roll_deg"] < TILT_DEG and fig["max_pitch_deg"] < TILT_DEG, fig
    assert fig["max_drift_m"] < DRIFT_M, fig
    log = grippy_mujoco.log
    assert log["time_s"].iloc[-1] == pytest.approx(grippy_mujoco.scenario.duration_s
                                                   - grippy_mujoco.scenario.control_dt_s)


def test_the_mujoco_log_has_the_shared_schema_and_physical_contact_columns(grippy_mujoco):
    log = grippy_mujoco.log
    check_log(log)
    sc = grippy_mujoco.scenario
    walk = log[log["stance_pair"] >= 0]
    fz = walk[[f"grf_{leg}_z" for leg in ("FR", "FL", "HR", "HL")]].sum(axis=1)
    # over whole steps the floor carries the weight (the body neither rises nor sinks on average)
    assert fz.mean() == pytest.approx(sc.husky.weight_N, rel=0.02)
    # swing feet carry nothing once they are off the ground; the cone is never exceeded (elliptic, mu_s)
    swing_fr = walk[(walk["stance_pair"] == 1)
                    & (((walk["time_s"] - sc.gait.stand_time_s) % sc.gait.step_time_s) > 0.05)]
    assert (swing_fr["grf_FR_z"] == 0.0).all()
    for leg in ("FR", "FL", "HR", "HL"):
        tangential = np.hypot(log[f"grf_{leg}_x"], log[f"grf_{leg}_y"])
        assert (tangential <= sc.ground.mu_s * log[f"grf_{leg}_z"] * (1 + 1e-6) + 1e-9).all()
    # the sliding speed is zero exactly where the foot does not slide, and above the threshold where it does
    for i in (1, 2):
        sliding = walk[f"sliding_{i}"].to_numpy()
        speed = walk[f"sliding_speed_{i}_mps"].to_numpy()
        assert (speed[~sliding] == 0.0).all()
        assert (speed[sliding] > sc.mujoco.sliding_speed_mps).all()
    # odometers never decrease
    for leg in ("FR", "FL", "HR", "HL"):
        assert (np.diff(log[f"slid_{leg}_m"].to_numpy()) >= 0.0).all()


def test_grippy_on_the_two_plants_agrees_in_the_gait(grippy_mujoco):
    """Same controller, same robot: the walking figures differ by the plants' contact models only."""
    hrom = bench.run("grippy", "none")
    for key, tol in (("mean_speed_mps", 0.05), ("distance_m", 0.05)):
        assert grippy_mujoco.summary[key] == pytest.approx(hrom.summary[key], rel=tol), key
    for column in ("p_z", "pitch_rad"):
        assert abs(grippy_mujoco.log[column].mean() - hrom.log[column].mean()) < 0.01


@pytest.mark.slow
@pytest.mark.parametrize("enforcer", ["none", "erg", "erg_recover", "qp", "mpc"])
def test_every_enforcer_runs_paper_to_the_end_on_mujoco(enforcer):
    result = bench.run("paper", enforcer, **MUJOCO)
    assert not result.summary["fell"], result.summary["fell_reason"]
    assert len(result.log) == round(result.scenario.duration_s / result.scenario.control_dt_s)
    assert (result.log["solver_status"].notna()).all()


def test_cli_set_plant_backend_reaches_the_run_and_the_metadata(tmp_path):
    out = tmp_path / "short_mujoco"
    argv = ["run", "--scenario", "short", "--enforcer", "erg", "--set", "plant.backend=mujoco", "--out", str(out),
            "--no-figures"]
    assert cli.main(argv) == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert Scenario.from_dict(tomllib.loads(meta["scenario_toml"])).plant_backend == "mujoco"


@pytest.mark.slow
def test_mujoco_loop_speed_on_paper_with_none():
    """The issue's figure: at least 20,000 physics steps per second (median of 5 runs; machine load matters)."""
    speeds = [bench.run("paper", "none", **MUJOCO).summary["loop_steps_per_s"] for _ in range(5)]
    assert statistics.median(speeds) > 20_000, speeds


def main() -> None:  # pragma: no cover - the figures quoted in docs/mujoco.md
    for name in ("grippy", "paper"):
        for backend in ("hrom", "mujoco"):
            r = bench.run(name, "none", **{"plant.backend": backend})
            fig = acceptance(r)
            s = r.summary
            print(f"{name} on {backend}: fell {fig['fell']}, speed {s['mean_speed_mps']:.4f} m/s "
                  f"({100 * fig['speed_error']:.1f} % off), max roll {fig['max_roll_deg']:.2f} deg, pitch "
                  f"{fig['max_pitch_deg']:.2f} deg, drift {fig['max_drift_m']:.4f} m, "
                  f"sliding {s['sliding_distance_m']:.2e} m, "
                  f"friction-limit rows {s['friction_limit_steps']}, loop {s['loop_steps_per_s']:.0f} steps/s")
    speeds = {"hrom": [], "mujoco": []}
    for _ in range(7):
        for backend in speeds:
            speeds[backend].append(bench.run("paper", "none", **{"plant.backend": backend}).summary["loop_steps_per_s"])
    for backend, v in speeds.items():
        print(f"paper none loop on {backend}: median {statistics.median(v):.0f} physics steps/s "
              f"(min {min(v):.0f}, max {max(v):.0f})")
    print("ratio mujoco / hrom of the medians: "
          f"{statistics.median(speeds['mujoco']) / statistics.median(speeds['hrom']):.2f}")


if __name__ == "__main__":  # pragma: no cover
    main()
