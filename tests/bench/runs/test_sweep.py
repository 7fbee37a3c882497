"""bench/runs/sweep.py: grid parsing, key resolution, process pool, resumability, sweep table and report."""

from __future__ import annotations

import json

import pytest

from bench.cli import main as cli
from bench.loop.enforcers import EnforcerSpec
from bench.runs import compare, sweep
from bench.store.files import METADATA_FILE
from bench.store.summary import ResultsTable
from plant.exceptions import InputError
from tests.support import cli_fakes
from tests.support.cli_fakes import FakeScenario, fake_load, fake_run


# -------------------------------------------------------------------- grid
@pytest.mark.parametrize(
    "text, key, values",
    [
        ("mu_s=0.1:0.6:0.05", "mu_s", [round(0.1 + 0.05 * k, 12) for k in range(11)]),
        ("mu_s=0.1:0.3:0.1", "mu_s", [0.1, 0.2, 0.3]),
        ("mu_s=0.1:0.35:0.1", "mu_s", [0.1, 0.2, 0.3]),
        ("ground.mu_s=0.3,0.1", "ground.mu_s", [0.3, 0.1]),
        ("run.n_steps=4:4:1", "run.n_steps", [4.0]),
    ],
)
def test_parse_grid(text, key, values):
    k, v = sweep.parse_grid(text)
    assert k == key and v == pytest.approx(values, abs=1e-12)
    assert len(v) == len(values)


@pytest.mark.parametrize("text", ["mu_s", "mu_s=", "=0.1:0.2:0.1", "mu_s=0.1:0.2", "mu_s=0.1:0.2:0", "mu_s=0.2:0.1:0.1",
                                  "mu_s=a,b", "mu_s=0.1,0.1", "mu_s=0.1:inf:0.1", "mu s=0.1"])
def test_malformed_grid_is_an_input_error_naming_grid(text):
    with pytest.raises(InputError, match="--grid"):
        sweep.parse_grid(text)


def test_bare_key_resolves_to_the_unique_scenario_key():
    scenario = FakeScenario()
    assert sweep.resolve_grid(scenario, ("mu_s", [0.1]))[0] == "ground.mu_s"
    with pytest.raises(InputError, match="unambiguous"):
        sweep.resolve_grid(scenario, ("height_m", [0.5]))  # target.height_m and initial.height_m
    with pytest.raises(InputError, match="--grid"):
        sweep.resolve_grid(scenario, ("nope", [0.5]))


# --------------------------------------------------------------- the sweep
SPECS = [EnforcerSpec("none", "none"), EnforcerSpec("erg", "erg")]


def _sweep(out, values=(0.1, 0.2, 0.3), jobs=1, **kw):
    return sweep.run_sweep(
        scenario_arg="fake",
        overrides={},
        key="ground.mu_s",
        values=list(values),
        enforcers=SPECS,
        out_dir=out,
        jobs=jobs,
        scenario=FakeScenario(),
        runner=fake_run,
        figures=False,
        **kw,
    )


def test_sweep_writes_one_case_file_each_and_the_table(tmp_path):
    cli_fakes.CALLS.clear()
    out = tmp_path / "sw"
    summary = _sweep(out)
    assert (summary.ran, summary.skipped, summary.failed) == (6, 0, 0)
    assert sorted(p.name for p in (out / "cases").iterdir()) == sorted(
        f"{e}__ground.mu_s={v:g}.json" for e in ("none", "erg") for v in (0.1, 0.2, 0.3)
    )
    table = ResultsTable.load(out / "sweep.csv").to_frame()
    assert len(table) == 6 and list(table.columns[:2]) == ["enforcer", "mu_s"]
    for row in table.itertuples():
        assert row.actual_violation_max_N == pytest.approx(max(0.0, 0.4 - row.mu_s))
        assert bool(row.fell) == (row.mu_s < 0.15)
    assert sorted(cli_fakes.CALLS) == sorted((e, v) for e in ("none", "erg") for v in (0.1, 0.2, 0.3))
    assert "## Sweep" in (out / "report.md").read_text()
    meta = json.loads((out / METADATA_FILE).read_text())
    assert meta["kind"] == "sweep" and meta["sweep_key"] == "ground.mu_s"


def test_rerun_skips_finished_cases_and_runs_only_the_missing_one(tmp_path):
    out = tmp_path / "sw"
    _sweep(out)
    (out / "cases" / "erg__ground.mu_s=0.2.json").unlink()
    cli_fakes.CALLS.clear()
    summary = _sweep(out)
    assert (summary.ran, summary.skipped) == (1, 5)
    assert cli_fakes.CALLS == [("erg", 0.2)]
    cli_fakes.CALLS.clear()
    again = _sweep(out)
    assert (again.ran, again.skipped) == (0, 6) and cli_fakes.CALLS == []


def test_a_changed_case_definition_is_rerun(tmp_path):
    out = tmp_path / "sw"
    _sweep(out, values=(0.1, 0.2))
    cli_fakes.CALLS.clear()
    summary = sweep.run_sweep(
        scenario_arg="fake",
        overrides={"run.n_steps": 2},
        key="ground.mu_s",
        values=[0.1, 0.2],
        enforcers=SPECS,
        out_dir=out,
        scenario=FakeScenario().with_overrides({"run.n_steps": 2}),
        runner=fake_run,
        figures=False,
    )
    assert summary.ran == 4  # different overrides: a different case, not a finished one


def test_process_pool_runs_every_case_and_resumes(tmp_path):
    out = tmp_path / "pool"
    summary = _sweep(out, jobs=2)
    assert (summary.ran, summary.failed) == (6, 0)
    files = {p.name: p.stat().st_mtime_ns for p in (out / "cases").iterdir()}
    (out / "cases" / "none__ground.mu_s=0.3.json").unlink()
    summary = _sweep(out, jobs=2)
    assert (summary.ran, summary.skipped) == (1, 5)
    after = {p.name: p.stat().st_mtime_ns for p in (out / "cases").iterdir()}
    assert {n for n in after if after[n] != files.get(n)} == {"none__ground.mu_s=0.3.json"}


def test_a_failing_case_is_recorded_and_the_others_finish(tmp_path):
    cli_fakes.FAILING.add("erg")
    try:
        summary = _sweep(tmp_path / "sw")
    finally:
        cli_fakes.FAILING.clear()
    assert summary.failed == 3
    table = summary.table.set_index(["enforcer", "mu_s"])
    assert table.loc[("erg", 0.2), "status"] == "failed" and "blew up" in table.loc[("erg", 0.2), "error"]
    assert table.loc[("none", 0.2), "status"] == "ok"


def test_sweep_refuses_a_foreign_directory(tmp_path):
    (tmp_path / "mine.txt").write_text("x")
    with pytest.raises(InputError, match="--out"):
        _sweep(tmp_path)


def test_cli_sweep_with_figures_and_report_regeneration(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(compare, "harness", lambda: (fake_load, lambda: ["fake"], fake_run))
    out = tmp_path / "cli"
    argv = ["sweep", "--scenario", "fake", "--grid", "mu_s=0.1:0.3:0.1", "--enforcers", "none,erg", "--jobs", "2",
            "--out", str(out)]
    assert cli.main(argv) == 0
    assert "6 cases run, 0 already done" in capsys.readouterr().out
    assert (out / "figures" / "sweep.png").is_file()
    text = (out / "report.md").read_text()
    assert "figures/sweep.png" in text and "## Known limitations" in text
    assert cli.main(argv) == 0
    assert "0 cases run, 6 already done" in capsys.readouterr().out
    text = (out / "report.md").read_text()
    (out / "report.md").unlink()
    assert cli.main(["report", str(out)]) == 0
    assert (out / "report.md").read_text() == text
