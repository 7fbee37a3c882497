"""grfbench robust: planning and bad input, the tables and their statistics, resuming, executors, the report.

Most tests run a fake closed loop (:func:`fake_run`: the outcome is a known function of the drawn CoM
offset, the friction coefficient and the enforcer) so the statistics can be checked against hand counts
in milliseconds; the executor tests run real closed loops on the short scenario.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.analysis import stats
from bench.analysis.metrics import SUMMARY_KEYS
from bench.cli import main as cli
from bench.loop.enforcers import EnforcerSpec
from bench.runs import executors, robust
from bench.runs.robust import journal
from bench.runs.robust import trial as trial_module
from bench.runs.robust.success import SuccessRule
from bench.scenario import load_scenario
from plant.exceptions import InputError

SPECS = (EnforcerSpec("none", "none"), EnforcerSpec("erg", "erg"))
RANDOM = {"randomize.com_offset_m": [0.0, 0.03, 0.0]}
MARGIN_M = {"none": 0.0, "erg": 0.01}
CALLS: list[str] = []
INTERRUPT_AFTER: list[int] = []


@dataclass(frozen=True)
class FakeResult:
    summary: dict
    wall_time_s: float


def fake_outcome(dy: float, mu_s: float, enforcer: str) -> bool:
    """Whether the fake robot falls: the lateral offset exceeds 0.1 mu_s plus the enforcer's margin [m]."""
    return abs(dy) > 0.1 * mu_s + MARGIN_M[enforcer]


def fake_run(scenario, enforcer):
    """A closed loop in microseconds: fell and the sliding distance follow from the drawn offset."""
    CALLS.append(enforcer.name)
    if INTERRUPT_AFTER and len(CALLS) >= INTERRUPT_AFTER[0]:
        raise KeyboardInterrupt
    dy = float(scenario.initial_com_offset_m[1])
    summary = {key: math.nan for key in SUMMARY_KEYS}
    summary.update(fell=fake_outcome(dy, scenario.ground.mu_s, enforcer.name), fell_reason="",
                   sliding_distance_m=abs(dy) * 10,
                   friction_limit_steps=int(abs(dy) * 1e5), model_violation_steps=0, speed_rmse_mps=abs(dy),
                   compute_median_us=1.0)
    return FakeResult(summary, 0.001)


def _plan(trials=6, vary=("ground.mu_s=0.1:0.3:0.1",), specs=SPECS, seed=0, success=None, runner=fake_run, **sets):
    scenario = load_scenario("short").with_overrides({**RANDOM, **sets})
    return robust.make_plan(scenario=scenario, scenario_arg="short", overrides={**RANDOM, **sets}, vary=list(vary),
                            enforcers=list(specs), trials=trials, seed=seed, success=success, runner=runner)


def _run(plan, out, **kw):
    return robust.run_robust(plan, out, figures=False, **kw)


def _results(out: Path) -> tuple[pd.DataFrame, str]:
    trials = pd.read_parquet(out / robust.TRIALS_PARQUET).drop(columns=list(robust.TIMING_COLUMNS))
    return trials, (out / robust.CELLS_CSV).read_text()


# ------------------------------------------------------------------ planning
def test_plan_orders_cells_trials_and_enforcers_and_shares_the_draws():
    plan = _plan(trials=3, vary=("ground.mu_s=0.1,0.2", "target.speed_mps=0.3:0.5:0.2"))
    assert plan.keys == ("ground.mu_s", "target.speed_mps")
    assert [c.coordinates for c in plan.cells] == [
        {"ground.mu_s": 0.1, "target.speed_mps": 0.3}, {"ground.mu_s": 0.1, "target.speed_mps": 0.5},
        {"ground.mu_s": 0.2, "target.speed_mps": 0.3}, {"ground.mu_s": 0.2, "target.speed_mps": 0.5}]
    assert len(plan.trials) == 4 * 3 * 2
    assert [(t.cell, t.trial, t.label) for t in plan.trials[:4]] == [(0, 0, "none"), (0, 0, "erg"), (0, 1, "none"),
                                                                     (0, 1, "erg")]
    for a, b in zip(plan.trials[::2], plan.trials[1::2]):
        assert a.overrides == b.overrides and a.fingerprint != b.fingerprint  # common random numbers
    assert len({json.dumps(t.overrides) for t in plan.trials}) == 12  # one draw per (cell, trial)
    assert plan.cells[1].scenario.speed_mps == 0.5


@pytest.mark.parametrize("kwargs, field", [
    ({"vary": ()}, "--vary"),
    ({"vary": ("mu_s=0.1:0.2:0.1", "kp=1,2", "target.speed_mps=0.1,0.2")}, "--vary"),
    ({"vary": ("nope=0.1:0.2:0.1",)}, "--vary"),
    ({"vary": ("ground.nope=0.1:0.2:0.1",)}, "--vary"),
    ({"vary": ("mu_s=0.1:0.2:0.1", "ground.mu_s=0.3,0.4")}, "--vary"),
    ({"vary": ("mu_s=-1,0.2",)}, "--vary"),
    ({"vary": ("scenario.name=1,2",)}, "--vary"),
    ({"vary": ("mu_s=0.1:0.2",)}, "--vary"),
    ({"trials": 0}, "--trials"),
    ({"seed": -1}, "--seed"),
    ({"success": "import os"}, "--success"),
    ({"success": "sliding_distance_m < 0.05 and __import__('os')"}, "--success"),
    ({"success": "nope < 1"}, "--success"),
    ({"success": "sliding_distance_m"}, "--success"),
    ({"specs": ()}, "--enforcers"),
])
def test_bad_input_is_an_input_error_naming_the_option(kwargs, field):
    with pytest.raises(InputError, match=field):
        _plan(**kwargs)


def test_several_trials_of_a_scenario_that_randomises_nothing_are_refused():
    scenario = load_scenario("short")
    with pytest.raises(InputError, match=r"--trials.*\[randomize\]"):
        robust.make_plan(scenario=scenario, scenario_arg="short", overrides={}, vary=["mu_s=0.1,0.2"],
                         enforcers=list(SPECS), trials=5)
    plan = robust.make_plan(scenario=scenario, scenario_arg="short", overrides={}, vary=["mu_s=0.1,0.2"],
                            enforcers=list(SPECS), trials=1)
    assert len(plan.trials) == 4 and all(t.overrides == {} for t in plan.trials)


def test_success_rule():
    rule = SuccessRule("sliding_distance_m < 0.05 and not friction_limit_steps > 10")
    assert rule({"fell": False, "sliding_distance_m": 0.01, "friction_limit_steps": 3})
    assert not rule({"fell": True, "sliding_distance_m": 0.01, "friction_limit_steps": 3})
    assert not rule({"fell": False, "sliding_distance_m": 0.06, "friction_limit_steps": 3})
    assert not rule({"fell": False, "sliding_distance_m": 0.01, "friction_limit_steps": 30})
    # unknown: never a success
    assert not rule({"fell": False, "sliding_distance_m": math.nan, "friction_limit_steps": 3})
    assert SuccessRule()({"fell": False}) and not SuccessRule()({"fell": None})
    assert SuccessRule("-0.1 < speed_rmse_mps <= 0.2")({"fell": False, "speed_rmse_mps": 0.2})
    assert rule.names == ("friction_limit_steps", "sliding_distance_m")


# ------------------------------------------------------------------ tables and statistics
def test_tables_hold_every_trial_and_the_statistics_of_each_cell(tmp_path):
    plan = _plan(trials=12)
    outcome = _run(plan, tmp_path / "R")
    assert (outcome.total, outcome.ran, outcome.reused, outcome.failed) == (72, 72, 0, 0)
    trials = pd.read_parquet(tmp_path / "R" / robust.TRIALS_PARQUET)
    cells = pd.read_csv(tmp_path / "R" / robust.CELLS_CSV)
    assert len(trials) == 72 and len(cells) == 6 and not (tmp_path / "R" / journal.JOURNAL_DIR).exists()
    dy = trials["draw:initial.com_offset_m[1]"].to_numpy()
    expected = [not fake_outcome(d, m, e) for d, m, e in zip(dy, trials["ground.mu_s"], trials["enforcer"])]
    assert trials["success"].tolist() == expected
    assert (trials["sliding_distance_m"] == np.abs(dy) * 10).all()
    for row in cells.itertuples(index=False):
        mine = trials[(trials["ground.mu_s"] == row[0]) & (trials["enforcer"] == row.enforcer)]
        k = int(mine["success"].sum())
        assert (row.trials, row.successes) == (12, k)
        assert (row.success_lo95, row.success_hi95) == pytest.approx(stats.wilson_interval(k, 12), abs=1e-15)
        assert row.sliding_distance_m_median == pytest.approx(np.median(mine["sliding_distance_m"]))
        assert row.sliding_distance_m_q75 == pytest.approx(np.percentile(mine["sliding_distance_m"], 75))
        if row.enforcer == "none":
            assert math.isnan(row.vs_none_difference)
            continue
        base = trials[(trials["ground.mu_s"] == row[0]) & (trials["enforcer"] == "none")]
        only_erg = int((mine["success"].to_numpy() & ~base["success"].to_numpy()).sum())
        assert row.vs_none_only_none == 0  # the erg's margin: it never falls where none does not
        assert row.vs_none_only_this == only_erg
        assert row.vs_none_mcnemar_p == pytest.approx(stats.mcnemar_exact(only_erg, 0))
        assert row.vs_none_difference == pytest.approx(only_erg / 12)
    # the draws are in the table, as overrides that rerun a trial alone
    first = trials.iloc[0]
    assert json.loads(first["draws"]) == {"initial.com_offset_m": [0.0, first["draw:initial.com_offset_m[1]"], 0.0]}


def test_a_success_expression_and_a_failing_trial(tmp_path):
    def flaky(scenario, enforcer):
        if enforcer.name == "erg" and scenario.ground.mu_s > 0.25:
            raise RuntimeError("injected")
        return fake_run(scenario, enforcer)

    plan = _plan(trials=4, success="sliding_distance_m < 0.1", runner=flaky)
    outcome = _run(plan, tmp_path / "R")
    trials, cells = outcome.trials, outcome.cells
    failed = trials[trials["status"] == "failed"]
    assert outcome.failed == len(failed) == 4 and failed["success"].isna().all()
    assert failed["error"].str.contains("RuntimeError: injected").all()
    ok = trials[trials["status"] == "ok"]
    assert (ok["success"] == (~ok["fell"] & (ok["sliding_distance_m"] < 0.1))).all()
    row = cells[(cells["enforcer"] == "erg") & (cells["ground.mu_s"] == 0.3)].iloc[0]
    assert (row["trials"], row["failed"]) == (0, 4) and math.isnan(row["success_rate"])


# ------------------------------------------------------------------ resuming
def test_an_interrupted_map_resumes_and_gives_the_uninterrupted_result(tmp_path):
    reference = tmp_path / "ref"
    _run(_plan(), reference)
    out = tmp_path / "R"
    CALLS.clear()
    INTERRUPT_AFTER[:] = [14]
    try:
        with pytest.raises(KeyboardInterrupt):
            _run(_plan(), out, batch=4)
    finally:
        INTERRUPT_AFTER.clear()
    kept, _ = journal.read_records(out)
    assert len(kept) == 12  # three batches of four finished; the fourth was in flight
    assert not (out / robust.TRIALS_PARQUET).exists() and not (out / robust.CELLS_CSV).exists()
    assert "fingerprint" not in json.loads((out / "metadata.json").read_text())
    CALLS.clear()
    outcome = _run(_plan(), out)
    assert (outcome.ran, outcome.reused) == (36 - 12, 12) and len(CALLS) == 24
    a, b = _results(reference), _results(out)
    pd.testing.assert_frame_equal(a[0], b[0])
    assert a[1] == b[1]
    assert "fingerprint" in json.loads((out / "metadata.json").read_text())


def test_a_rerun_reuses_finished_trials_and_reruns_a_changed_definition(tmp_path):
    out = tmp_path / "R"
    _run(_plan(trials=4), out)
    CALLS.clear()
    assert _run(_plan(trials=4), out).ran == 0 and CALLS == []  # nothing to do
    outcome = _run(_plan(trials=6), out)  # two more trials per cell: only those run
    assert (outcome.ran, outcome.reused) == (12, 24)
    outcome = _run(_plan(trials=6, vary=("ground.mu_s=0.1:0.4:0.1",)), out)  # one more cell
    assert (outcome.ran, outcome.reused) == (12, 36)
    outcome = _run(_plan(trials=6, seed=1), out)  # other draws: everything reruns
    assert (outcome.ran, outcome.reused) == (36, 0)
    outcome = _run(_plan(trials=6, seed=1,
                         specs=(EnforcerSpec("none", "none", {}), EnforcerSpec("erg", "erg", {"alpha_r": 40.0}))), out)
    assert (outcome.ran, outcome.reused) == (18, 18)  # the changed enforcer only


def test_a_corrupt_journal_file_only_reruns_its_trials(tmp_path):
    out = tmp_path / "R"
    INTERRUPT_AFTER[:] = [9]
    CALLS.clear()
    try:
        with pytest.raises(KeyboardInterrupt):
            _run(_plan(), out, batch=4)
    finally:
        INTERRUPT_AFTER.clear()
    files = sorted(journal.journal_dir(out).glob("*.json"))
    assert len(files) == 2
    files[0].write_text('{"format": 1, "records": [')
    assert _run(_plan(), out).reused == 4


def test_a_worker_running_other_sources_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(trial_module, "worker_sources", lambda: "0123456789abcdef-other")
    with pytest.raises(robust.runner.WorkerSourcesError, match="other grfbench sources"):
        _run(_plan(trials=2), tmp_path / "R")
    assert (not journal.journal_dir(tmp_path / "R").exists()
            or not list(journal.journal_dir(tmp_path / "R").glob("*.json")))


def test_a_foreign_directory_is_refused(tmp_path):
    (tmp_path / "R").mkdir()
    (tmp_path / "R" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="--out"):
        _run(_plan(trials=2), tmp_path / "R")


def test_batch_size_aims_at_half_a_second_and_keeps_every_worker_busy():
    plan = _plan(trials=2)  # short: 0.25 s standing + 4 steps = 12,500 physics steps ~ 0.25 s
    assert robust.runner.batch_size(plan, 1000, 2) == 2
    assert robust.runner.batch_size(plan, 10, 2) == 1
    long = _plan(trials=2, **{"run.n_steps": 40})
    assert robust.runner.batch_size(long, 1000, 2) == 1


def test_the_process_pool_gives_the_serial_result(tmp_path):
    _run(_plan(), tmp_path / "serial")
    with executors.ProcessExecutor(2) as pool:
        outcome = _run(_plan(), tmp_path / "pool", executor=pool, batch=3)
    assert outcome.workers == 2
    a, b = _results(tmp_path / "serial"), _results(tmp_path / "pool")
    pd.testing.assert_frame_equal(a[0], b[0])
    assert a[1] == b[1]


# ------------------------------------------------------------------ the command line
def _main(argv, capsys):
    code = cli.main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


BASE = ["robust", "--scenario", "short", "--set", "randomize.com_offset_m=[0.0,0.02,0.0]", "--set", "run.n_steps=1",
        "--enforcers", "none", "--no-figures"]


@pytest.mark.parametrize("extra, field", [
    (["--vary", "nope=1:2:1", "--trials", "2"], "--vary"),
    (["--vary", "ground.nope=1:2:1", "--trials", "2"], "--vary"),
    (["--vary", "mu_s=0.2,0.3", "--trials", "0"], "--trials"),
    (["--vary", "mu_s=0.2,0.3", "--trials", "2", "--batch", "0"], "--batch"),
    (["--vary", "mu_s=0.2,0.3", "--trials", "2", "--seed", "-3"], "--seed"),
    (["--vary", "mu_s=0.2,0.3", "--trials", "2", "--success", "os.system('x')"], "--success"),
    (["--vary", "mu_s=0.2,0.3", "--trials", "2", "--dask", "tcp://127.0.0.1:9", "--jobs", "2"], "--jobs"),
])
def test_cli_bad_input_is_one_line_and_exit_2(extra, field, tmp_path, capsys):
    code, out, err = _main(BASE + extra + ["--out", str(tmp_path / "R")], capsys)
    assert code == 2 and err.count("\n") == 1 and field in err and "Traceback" not in err
    assert not (tmp_path / "R").exists()


def test_cli_unreachable_scheduler_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(executors, "DASK_CONNECT_TIMEOUT_S", 1.0)
    code, out, err = _main(BASE + ["--vary", "mu_s=0.2,0.3", "--trials", "2", "--dask", "tcp://127.0.0.1:9",
                                   "--out", str(tmp_path / "R")], capsys)
    assert code == 2 and err.count("\n") == 1 and "--dask" in err and "could not connect" in err
    assert not (tmp_path / "R").exists()


def test_cli_without_randomisation_needs_one_trial(tmp_path, capsys):
    argv = ["robust", "--scenario", "short", "--vary", "mu_s=0.2,0.3", "--trials", "3", "--enforcers", "none",
            "--out", str(tmp_path / "R")]
    code, _, err = _main(argv, capsys)
    assert code == 2 and "[randomize]" in err


# ------------------------------------------------------------------ real closed loops, three executors
REAL = ["robust", "--scenario", "short", "--set", "randomize.com_offset_m=[0.0,0.03,0.0]", "--set", "run.n_steps=2",
        "--vary", "ground.mu_s=0.1,0.3", "--trials", "2", "--enforcers", "none,erg",
        "--success", "sliding_distance_m < 0.02"]


def test_serial_pool_and_local_cluster_give_the_same_tables(tmp_path, capsys):
    outs = {}
    for name, extra in (("serial", []), ("jobs2", ["--jobs", "2"]), ("dask2", ["--dask", "local", "--jobs", "2"])):
        outs[name] = tmp_path / name
        code, out, err = _main(REAL + extra + ["--out", str(outs[name])], capsys)
        assert code == 0, err
        assert "8 trials run" in out
    meta = json.loads((outs["dask2"] / "metadata.json").read_text())
    assert (meta["robust_timing"]["executor"].startswith("Dask LocalCluster, 2 worker")
            and meta["robust_timing"]["workers"] == 2)
    serial = _results(outs["serial"])
    assert serial[0]["success"].any() and not serial[0]["success"].all()  # the rule separates the trials
    assert set(serial[0]["status"]) == {"ok"}
    for name in ("jobs2", "dask2"):
        other = _results(outs[name])
        pd.testing.assert_frame_equal(serial[0], other[0])
        assert serial[1] == other[1], name
    workers = set(pd.read_parquet(outs["dask2"] / robust.TRIALS_PARQUET)["worker"])
    assert len(workers) == 2  # both workers ran trials
    # the report, and its regeneration from the stored files
    code, _, err = _main(["report", str(outs["serial"])], capsys)
    assert code == 0, err
    text = (outs["serial"] / "report.md").read_text()
    assert "Wilson" in text and "exact" in text and "McNemar" in text and "sliding_distance_m < 0.02" in text
    assert ((outs["serial"] / "figures" / "success.png").is_file()
            and (outs["serial"] / "figures" / "sliding.png").is_file())


# ------------------------------------------------------------------ grfbench reproduce
def test_a_robust_manifest_entry_is_reproduced_then_current_and_a_changed_grid_is_stale(tmp_path, capsys):
    from bench.repro import reproduce
    from bench.repro.manifest import load_manifest

    command = ("grfbench robust --scenario short --set randomize.com_offset_m=[0.0,0.02,0.0] --set run.n_steps=1 "
               "--vary mu_s=0.2,0.3 --trials 2 --enforcers none --no-figures --out reports/tiny_robust")
    (tmp_path / "reports").mkdir()
    path = tmp_path / "reports" / "manifest.toml"
    path.write_text(f'[[result]]\nname = "tiny_robust"\ndescription = "test"\ncommand = "{command}"\n')
    assert cli.main(["reproduce", "--manifest", str(path)]) == 0
    out = capsys.readouterr().out
    assert "tiny_robust: done" in out
    planned = reproduce.resolve_all(load_manifest(path))[0]
    assert (planned.verb, planned.table_file, planned.keys) == ("robust", "cells.csv", ("enforcer", "ground.mu_s"))
    assert cli.main(["reproduce", "--manifest", str(path), "--check"]) == 0
    assert "tiny_robust  current" in capsys.readouterr().out
    path.write_text(path.read_text().replace("--trials 2", "--trials 3"))
    assert cli.main(["reproduce", "--manifest", str(path), "--check"]) == 1
    assert "scenario changed" in capsys.readouterr().out


def test_a_two_key_map_draws_its_heatmap(tmp_path):
    plan = _plan(trials=8, vary=("ground.mu_s=0.1:0.4:0.1", "target.speed_mps=0.3,0.5"))
    out = tmp_path / "M"
    robust.run_robust(plan, out, figures=True)
    for name in ("success.png", "success_map.png", "sliding.png"):
        assert (out / "figures" / name).stat().st_size > 10_000
    text = (out / "report.md").read_text()
    assert "| ground.mu_s | target.speed_mps | none | erg |" in text
    assert "| target.speed_mps | enforcer | 50 % crossing (ground.mu_s) |" in text
    assert "![Success rate per enforcer over both varied keys" in text


def test_a_varied_element_of_a_list_key_is_a_cell_coordinate_the_draws_add_to():
    plan = _plan(trials=3, vary=("initial.com_offset_m[0]=0.0,0.02",))
    assert plan.keys == ("initial.com_offset_m[0]",)
    for trial in plan.trials:
        x_offset = plan.cells[trial.cell].coordinates["initial.com_offset_m[0]"]
        drawn = trial.overrides["initial.com_offset_m"]
        assert drawn[0] == x_offset and abs(drawn[1]) <= 0.03  # nominal x of the cell, y drawn around 0
