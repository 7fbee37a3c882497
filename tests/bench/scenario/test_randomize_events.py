"""Randomised pushes and noise seeds ([randomize] push_t_s, push_cone_deg, push_yaw_deg, sensing_seed) and the
overrides of event and patch fields (``events[i].FIELD``, ``events[i].force_magnitude_N``,
``ground.patches[i].FIELD``) that ``--set`` / ``--vary`` and the draws use."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.cli.main import main
from bench.loop.enforcers import EnforcerSpec
from bench.runs import robust
from bench.runs.sweep import parse_grid
from bench.scenario import load_scenario, randomize
from plant.exceptions import InputError, ScenarioError

PUSH = {"randomize.push_t_s": 0.1, "randomize.push_cone_deg": 20.0}


def _push(**overrides):
    return load_scenario("push_lateral").with_overrides(overrides)


def _escape(key: str) -> str:
    return key.replace("[", r"\[").replace("]", r"\]")


# ------------------------------------------------------------------ event and patch overrides
def test_event_fields_are_overridable_and_the_magnitude_keeps_the_direction():
    sc = _push(**{"events[0].force_N": [3.0, 4.0, 0.0]})
    assert sc.events[0].force_N == (3.0, 4.0, 0.0)
    scaled = sc.with_overrides({"events[0].force_magnitude_N": 50.0})
    assert scaled.events[0].force_N == pytest.approx((30.0, 40.0, 0.0), abs=1e-12)
    one = _push(**{"events[0].force_N[1]": 45.0, "events[0].t_s": 2.7, "events[0].duration_s": 0.05})
    assert one.events[0].force_N == (0.0, 45.0, 0.0) and one.events[0].t_s == 2.7 and one.events[0].duration_s == 0.05
    assert _push().events[0].force_N == (0.0, 30.0, 0.0)  # the loaded scenario is untouched


def test_patch_fields_are_overridable():
    sc = load_scenario("ice_patch").with_overrides({"ground.patches[0].mu_s": 0.08, "ground.patches[0].x_max_m": 0.6})
    patch = sc.ground.patches[0]
    assert patch.mu_s == 0.08 and patch.x_max_m == 0.6 and patch.mu_c == pytest.approx(0.072)


@pytest.mark.parametrize("scenario, key, value, needle", [
    ("push_lateral", "events[1].t_s", 1.0, "an index into events"),
    ("push_lateral", "events[0].speed_mps", 1.0, "a field of a push event"),
    ("push_lateral", "events[0].type", "speed", "a field of a push event"),
    ("push_lateral", "events[0].force_magnitude_N", -1.0, "magnitude >= 0"),
    ("push_lateral", "events[0].force_N[3]", 1.0, "an index into events[0].force_N"),
    ("push_lateral", "events[0].t_s", 99.0, "the run's duration"),
    ("push_lateral", "events[0]", 1.0, "events[i].FIELD"),
    ("paper", "events[0].t_s", 1.0, "none to vary"),
    ("paper", "ground.patches[0].mu_s", 0.1, "none to vary"),
    ("ice_patch", "ground.patches[0].mu_k", 0.1, "a field of a friction patch"),
])
def test_bad_event_and_patch_overrides_are_scenario_errors_naming_the_key(scenario, key, value, needle):
    with pytest.raises(ScenarioError, match=_escape(key)) as info:
        load_scenario(scenario).with_overrides({key: value})
    assert needle in str(info.value)


def test_a_bad_patch_value_is_refused_by_the_ground_naming_the_patches():
    with pytest.raises(ScenarioError, match="ground.patches") as info:
        load_scenario("ice_patch").with_overrides({"ground.patches[0].mu_s": -0.1})
    assert "> 0" in str(info.value)


def test_a_zero_push_has_no_direction_to_scale():
    with pytest.raises(ScenarioError, match="force_N is zero"):
        _push(**{"events[0].force_N": [0.0, 0.0, 0.0]}).with_overrides({"events[0].force_magnitude_N": 10.0})


def test_grids_take_event_and_patch_keys():
    assert parse_grid("events[0].force_magnitude_N=30:50:10", field="--vary") == ("events[0].force_magnitude_N",
                                                                                 [30.0, 40.0, 50.0])
    assert parse_grid("ground.patches[0].mu_s=0.05,0.1")[0] == "ground.patches[0].mu_s"


# ------------------------------------------------------------------ validation of the push and seed draws
@pytest.mark.parametrize("scenario, overrides, key, needle", [
    ("paper", {"randomize.push_t_s": 0.1}, "randomize.push_t_s", "without a push event"),
    ("paper", {"randomize.push_cone_deg": 10.0}, "randomize.push_cone_deg", "without a push event"),
    ("push_lateral", {"randomize.push_t_s": 2.7}, "randomize.push_t_s", "at most 2.6 s"),
    ("push_lateral", {"randomize.push_t_s": -0.1}, "randomize.push_t_s", ">= 0"),
    ("push_lateral", {"randomize.push_cone_deg": 91.0}, "randomize.push_cone_deg", "<= 90"),
    ("push_lateral", {"randomize.push_cone_deg": 10.0, "randomize.push_yaw_deg": 10.0}, "randomize.push_yaw_deg",
     "a cone or a yaw fan"),
    ("push_lateral", {"randomize.sensing_seed": True}, "randomize.sensing_seed", "without sensor noise"),
    ("noisy", {"randomize.sensing_seed": 1}, "randomize.sensing_seed", "true or false"),
])
def test_bad_push_and_seed_draws_are_scenario_errors_naming_the_key(scenario, overrides, key, needle):
    with pytest.raises(ScenarioError, match=_escape(key)) as info:
        load_scenario(scenario).with_overrides(overrides)
    assert needle in str(info.value)


def test_the_push_and_seed_draws_activate_the_table_and_are_described():
    spec = _push(**PUSH).randomize
    assert spec.active and spec.pushes and not spec.sensing_seed
    text = " ".join(spec.describe())
    assert "U(-w, w), w = 0.1 s" in text and "within 20 deg" in text
    assert spec.to_table() == {"push_t_s": 0.1, "push_cone_deg": 20.0}
    noisy = load_scenario("noisy").with_overrides({"randomize.sensing_seed": True}).randomize
    assert noisy.active and noisy.to_table() == {"sensing_seed": True}


# ------------------------------------------------------------------ the draws
def test_push_draws_stay_in_the_window_and_the_cone_and_keep_the_magnitude():
    sc = _push(**PUSH, **{"events[0].force_magnitude_N": 50.0})
    cell = randomize.cell_key({"events[0].force_magnitude_N": 50.0})
    times, cosines = [], []
    for k in range(400):
        draws = randomize.draw_trial(sc, 0, cell, k)
        assert set(draws) == {"events[0].t_s", "events[0].force_N"}
        times.append(draws["events[0].t_s"])
        force = np.array(draws["events[0].force_N"])
        assert np.linalg.norm(force) == pytest.approx(50.0, rel=1e-12)
        cosines.append(force[1] / 50.0)
    times, cosines = np.array(times), np.array(cosines)
    assert times.min() >= 2.5 and times.max() <= 2.7 and times.std() == pytest.approx(0.2 / math.sqrt(12), rel=0.15)
    lowest = math.cos(math.radians(20.0))
    assert cosines.min() >= lowest - 1e-12
    # uniform in solid angle: cos(theta) ~ U(cos 20 deg, 1), mean (1 + cos 20 deg) / 2
    assert cosines.mean() == pytest.approx((1.0 + lowest) / 2.0, abs=0.004)
    assert cosines.min() < lowest + 0.01  # the draws reach the rim, not a narrower cone


def test_the_yaw_fan_keeps_a_horizontal_push_horizontal():
    sc = _push(**{"randomize.push_yaw_deg": 30.0})
    angles = []
    for k in range(200):
        force = np.array(randomize.draw_trial(sc, 1, "c", k)["events[0].force_N"])
        assert force[2] == 0.0 and np.hypot(force[0], force[1]) == pytest.approx(30.0)
        angles.append(math.degrees(math.atan2(-force[0], force[1])))
    assert max(map(abs, angles)) <= 30.0 and max(angles) > 25.0 and min(angles) < -25.0


def test_each_quantity_has_its_own_stream():
    base = _push(**{"randomize.com_offset_m": [0.0, 0.02, 0.0]})
    more = base.with_overrides(PUSH)
    a, b = randomize.draw_trial(base, 3, "c", 5), randomize.draw_trial(more, 3, "c", 5)
    assert a["initial.com_offset_m"] == b["initial.com_offset_m"]  # declaring the push draws changes no offset
    t_only = randomize.draw_trial(_push(**{"randomize.push_t_s": 0.1}), 3, "c", 5)
    assert t_only["events[0].t_s"] == b["events[0].t_s"]


def test_the_drawn_seed_varies_the_noise_and_is_common_to_the_enforcers():
    sc = load_scenario("noisy").with_overrides({"randomize.sensing_seed": True})
    seeds = [randomize.draw_trial(sc, 0, "c", k)["run.seed"] for k in range(20)]
    assert len(set(seeds)) == 20 and all(0 <= s < randomize.SEED_LIMIT for s in seeds)
    a = sc.with_overrides({"run.seed": seeds[0]}).sensing.draw(5)
    b = sc.with_overrides({"run.seed": seeds[1]}).sensing.draw(5)
    assert not np.array_equal(a, b)


def test_a_trial_is_the_cell_with_its_draws_and_every_enforcer_gets_the_same():
    specs = (EnforcerSpec("none", "none"), EnforcerSpec("erg", "erg"))
    scenario = _push(**PUSH)
    plan = robust.make_plan(scenario=scenario, scenario_arg="push_lateral", overrides=PUSH,
                            vary=["events[0].force_magnitude_N=40,60"], enforcers=list(specs), trials=3, seed=4)
    assert len(plan.trials) == 2 * 3 * 2
    by_trial: dict = {}
    for trial in plan.trials:
        by_trial.setdefault((trial.cell, trial.trial), []).append(trial.overrides)
        run_sc = trial.scenario.with_overrides(trial.overrides)
        magnitude = plan.cells[trial.cell].coordinates["events[0].force_magnitude_N"]
        assert np.linalg.norm(run_sc.events[0].force_N) == pytest.approx(magnitude)
        assert run_sc.events[0].t_s == trial.overrides["events[0].t_s"]
    assert all(a == b for a, b in by_trial.values())  # common random numbers across enforcers
    assert len({json_key(v[0]) for v in by_trial.values()}) == 6  # and different draws per cell and trial


def json_key(draws: dict) -> str:
    return repr(sorted(draws.items()))


def test_varying_a_key_a_draw_replaces_is_refused():
    scenario = load_scenario("noisy").with_overrides({"randomize.sensing_seed": True})
    with pytest.raises(InputError, match="--vary") as info:
        robust.make_plan(scenario=scenario, scenario_arg="noisy", overrides={}, vary=["run.seed=1,2"],
                         enforcers=[EnforcerSpec("none", "none")], trials=2)
    assert "randomize.sensing_seed" in str(info.value)


@pytest.mark.parametrize("extra, needle", [
    (["--vary", "events[3].force_magnitude_N=10,20"], "events[3]"),
    (["--vary", "events[0].speed_mps=0.1,0.2"], "events[0].speed_mps"),
    (["--set", "randomize.push_t_s=5.0", "--vary", "events[0].force_magnitude_N=10,20"], "randomize.push_t_s"),
])
def test_cli_bad_event_keys_are_one_line_and_exit_2(extra, needle, tmp_path, capsys):
    code = main(["robust", "--scenario", "push_lateral", "--trials", "2", "--enforcers", "none",
                 "--set", "randomize.push_t_s=0.1", *extra, "--out", str(tmp_path / "R")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and needle in err and "Traceback" not in err
    assert not (tmp_path / "R").exists()


# ------------------------------------------------------------------ the speed benchmark's outputs
def _speed_rows(pool_x2_overhead: float, dask_speedup: float) -> list[dict]:
    def row(name, batch=2, overhead=1.0, share=1.0, speedup=None, tps=1.0):
        out = {"executor": name, "batch": batch, "elapsed_s": 10.0, "worker_s_per_trial": 0.5, "trial_wall_s": 0.45,
               "loop_s": 0.4, "trials_per_s": tps, "cpu_share": share, "command_cpu_pct": 1.0,
               "overhead_pct": overhead, "harness_pct": 12.5}
        if speedup is not None:
            out["speedup"] = speedup
        return out
    return [row("serial"), row("pool x1"), row("pool x2", overhead=pool_x2_overhead, share=0.9, speedup=1.8),
            row("dask x1"), row("dask x2", share=0.5, speedup=dask_speedup)]


def test_the_speed_benchmark_writes_its_table_and_judges_the_targets_from_it(tmp_path):
    import pandas as pd

    from bench.runs.robust import speed

    speed.write_outputs(_speed_rows(12.0, 1.0), tmp_path, command="python -m bench.runs.robust.speed --out X",
                        load_before=(1.0, 2.0, 3.0), load_after=(0.5, 0.25, 0.125), started="2026-01-01 00:00 UTC",
                        seconds=120.0)
    table = pd.read_csv(tmp_path / "benchmark.csv")
    assert list(table.columns) == list(speed.KEYS) and list(table["executor"])[2] == "pool x2"
    text = (tmp_path / "benchmark.md").read_text()
    assert "before: 1.00, 2.00, 3.00; after: 0.50, 0.25, 0.12" in text
    assert "pool x2: 12.00 % of the loop time (above the 10 % target)" in text
    assert "dask x2: 1.00 % of the loop time (within" in text
    assert "pool: 2 workers 1.80x 1 worker (meets" in text
    assert "dask: 2 workers 1.00x 1 worker (misses" in text
    assert "divided by that ratio (0.50) the scaling is 2.00x" in text
    # the trial wall times are equal in the fake table: the limit is the overhead alone, 2 / (1 + 0.12 x 0.4 / 0.45)
    assert f"they allow {2 / (1 + 0.12 * 0.4 / 0.45):.2f}x, against 1.80x measured" in text


@pytest.mark.parametrize("flag", ["--trials", "--rounds", "--steps"])
def test_the_speed_benchmark_refuses_a_count_below_one(flag, capsys):
    from bench.runs.robust import speed

    assert speed.main([flag, "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err
