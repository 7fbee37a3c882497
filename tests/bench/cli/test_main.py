"""The grfbench CLI (bench/cli/main.py, its grammar in bench/cli/arguments.py): every command through ``main(argv)``,
errors as one line and exit status 2.

Most tests substitute the fake harness of tests/support/cli_fakes.py (``bench.runs.compare.harness``) so that they
test the CLI's own logic in milliseconds; the real harness is exercised by the tests marked ``real`` at the end
(short scenario).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from bench import report
from bench.cli import main as cli
from bench.loop import enforcers
from bench.runs import compare
from bench.store import logs
from bench.store.summary import ResultsTable
from tests.support import REPO_ROOT
from tests.support.cli_fakes import CALLS, FAILING, fake_load, fake_run, one_error_line

ENFORCERS = "none,erg,qp"


# -------------------------------------------------------------------- list
def test_list_shows_scenarios_enforcers_and_solvers(fake, capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    assert "scenarios:" in out and "  fake" in out
    assert "  erg" in out and "  none" in out
    assert "solvers for qp:" in out and "osqp" in out


# ------------------------------------------------------------------ errors
@pytest.mark.parametrize(
    "argv, needles",
    [
        (["compare", "--scenario", "nosuch", "--out", "{tmp}/o"], ("scenario", "nosuch", "fake, short")),
        (["compare", "--scenario", "fake", "--enforcers", "erg,magic", "--out", "{tmp}/o"],
         ("enforcer", "magic", "erg")),
        (["compare", "--scenario", "fake", "--enforcers", "qp:nosolver", "--out", "{tmp}/o"],
         ("solver", "nosolver", "osqp")),
        (["run", "--scenario", "fake", "--enforcer", "erg", "--set", "ground.nope=1", "--out", "{tmp}/o"],
         ("ground.nope", "ground.mu_s")),
        (["run", "--scenario", "fake", "--enforcer", "erg", "--set", "ground.mu_s", "--out", "{tmp}/o"],
         ("--set", "KEY=VALUE")),
        (["run", "--scenario", "fake", "--enforcer", "erg", "--option", "erg.nope=1", "--out", "{tmp}/o"],
         ("option", "nope")),
        (["sweep", "--scenario", "fake", "--grid", "mu_s=0.1:0.6", "--out", "{tmp}/o"], ("--grid", "START:STOP:STEP")),
        (["sweep", "--scenario", "fake", "--grid", "mu_s=0.6:0.1:0.1", "--out", "{tmp}/o"],
         ("--grid", "START <= STOP")),
        (["sweep", "--scenario", "fake", "--grid", "mu_s=a,b", "--out", "{tmp}/o"], ("--grid",)),
        (["sweep", "--scenario", "fake", "--grid", "zz=0.1,0.2", "--out", "{tmp}/o"], ("--grid", "zz")),
        (["compare", "--scenario", "fake", "--out", "{tmp}/afile/sub"], ("--out", "afile")),
        (["compare", "--scenario", "fake", "--repetitions", "0", "--out", "{tmp}/o"], ("--repetitions", ">= 1")),
        (["compare", "--out", "{tmp}/o"], ("--scenario",)),
        (["frobnicate"], ("invalid choice",)),
        (["report", "{tmp}/missing"], ("DIR", "missing")),
    ],
)
def test_bad_input_is_one_line_on_stderr_and_exit_2(fake, capsys, tmp_path, argv, needles):
    (tmp_path / "afile").write_text("not a directory")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert cli.main(argv) == 2
    one_error_line(capsys, *needles)
    assert not (tmp_path / "o").exists()  # nothing half-written
    assert CALLS == []  # validated before anything ran


def test_out_dir_that_cannot_be_created_is_exit_2(fake, capsys):
    assert cli.main(["compare", "--scenario", "fake", "--out", "/proc/grfbench-no-such-dir/out"]) == 2
    one_error_line(capsys, "--out", "/proc/grfbench-no-such-dir/out", "writable")
    assert CALLS == []


def test_read_only_out_dir_is_exit_2(fake, capsys, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        import os

        if os.access(locked, os.W_OK):  # running as root: permissions are not enforced
            pytest.skip("permission bits are not enforced for this user")
        assert cli.main(["compare", "--scenario", "fake", "--out", str(locked / "o")]) == 2
        one_error_line(capsys, "--out", "writable")
    finally:
        locked.chmod(0o700)


# ----------------------------------------------------------------- compare
@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    """One full comparison with figures through the fake harness, shared by the tests that read it."""
    out = tmp_path_factory.mktemp("compared") / "cmp"
    FAILING.clear()
    CALLS.clear()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(compare, "harness", lambda: (fake_load, lambda: ["fake", "short"], fake_run))
        argv = ["compare", "--scenario", "fake", "--enforcers", ENFORCERS, "--out", str(out), "--repetitions", "2",
                "--observations", "100"]
        status = cli.main(argv)
    calls = list(CALLS)
    CALLS.clear()
    return out, status, calls


def test_compare_writes_every_output(compared):
    out, status, calls = compared
    assert status == 0
    for name in ("summary.csv", "summary.tex", "report.md", "timing.csv", "metadata.json", "timing_samples.parquet"):
        assert (out / name).is_file(), name
    for label in ENFORCERS.split(","):
        logs.read_log(out / "logs" / f"{label}.parquet")  # schema-checked
    figures = {p.name for p in (out / "figures").iterdir()}
    assert {"states_erg.png", "grf_erg.png", "constraints_erg.png", "reference_erg.png", "compare_grf.png",
            "pyramid.png", "compute_times.png"} <= figures
    summary = ResultsTable.load(out / "summary.csv").to_frame()
    assert summary["enforcer"].tolist() == ENFORCERS.split(",")
    assert (summary["status"] == "ok").all()
    timing = pd.read_csv(out / "timing.csv").set_index("enforcer")
    assert timing.loc["erg", "median_ratio_to_ref"] == pytest.approx(1.0)
    assert (timing["calls"] == 200).all()
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["scenario"] == "fake" and "mu_s = 0.2" in meta["scenario_toml"]
    assert meta["timing_protocol"]["recorded_with"] == "erg" and meta["timing_protocol"]["observations"] == 100
    assert meta["command"].startswith("grfbench compare --scenario fake")
    text = (out / "report.md").read_text()
    for heading in ("## Summary", "## Fair timing", "## Figures", "## Known limitations"):
        assert heading in text
    assert "figures/grf_erg.png" in text
    assert [c[0] for c in calls] == ["none", "erg", "qp"]


def test_compare_defaults_to_every_available_enforcer_and_the_fastest_backends(fake, tmp_path):
    import governors

    out = tmp_path / "all"
    assert cli.main(["compare", "--scenario", "fake", "--out", str(out), "--no-timing", "--no-figures"]) == 0
    summary = ResultsTable.load(out / "summary.csv").to_frame()
    labels = summary["enforcer"].tolist()
    assert labels == enforcers.default_enforcers()
    assert set(governors.available()) <= set(labels)
    assert "qp:gi_numba" in labels and "mpc:gi_numba" in labels
    assert not (out / "timing.csv").exists()


def test_one_enforcer_failing_is_recorded_and_does_not_stop_the_others(fake, capsys, tmp_path):
    FAILING.add("qp")
    out = tmp_path / "cmp"
    assert cli.main(["compare", "--scenario", "fake", "--enforcers", ENFORCERS, "--out", str(out), "--repetitions", "1",
                     "--no-figures"]) == 0
    summary = ResultsTable.load(out / "summary.csv").to_frame().set_index("enforcer")
    assert summary.loc["qp", "status"] == "failed" and "blew up" in summary.loc["qp", "error"]
    assert summary.loc["none", "status"] == "ok" and summary.loc["erg", "status"] == "ok"
    assert not (out / "logs" / "qp.parquet").exists() and (out / "logs" / "erg.parquet").exists()
    assert "qp" in (out / "report.md").read_text().split("Failed runs")[1]
    assert "warning: qp failed" in capsys.readouterr().err


def test_a_crash_while_writing_leaves_the_previous_result_intact(fake, tmp_path, monkeypatch):
    out = tmp_path / "cmp"
    argv = ["compare", "--scenario", "fake", "--enforcers", "none,erg", "--out", str(out), "--no-timing",
            "--no-figures"]
    assert cli.main(argv) == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def crash(*args, **kwargs):
        raise RuntimeError("power cut (injected)")

    monkeypatch.setattr(report, "write_report", crash)
    with pytest.raises(RuntimeError, match="power cut"):
        cli.main(["compare", "--scenario", "fake", "--enforcers", "erg", "--set", "ground.mu_s=0.5", "--out", str(out),
                  "--no-timing", "--no-figures"])
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp"]  # no staging directory left


def test_set_overrides_reach_the_run_and_the_metadata(fake, tmp_path):
    out = tmp_path / "r"
    assert cli.main(["run", "--scenario", "fake", "--enforcer", "erg", "--set", "ground.mu_s=0.35", "--out", str(out),
                     "--no-figures"]) == 0
    assert CALLS == [("erg", 0.35)]
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["overrides"] == {"ground.mu_s": 0.35} and meta["mu_s"] == 0.35
    assert "mu_s = 0.35" in (out / "report.md").read_text()


def test_solver_suffix_selects_the_solver_and_labels_the_row(fake, tmp_path):
    out = tmp_path / "r"
    assert cli.main(["compare", "--scenario", "fake", "--enforcers", "erg,qp:daqp", "--out", str(out),
                     "--repetitions", "1", "--no-figures"]) == 0
    summary = ResultsTable.load(out / "summary.csv").to_frame()
    assert summary["enforcer"].tolist() == ["erg", "qp:daqp"]
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["enforcers"]["qp:daqp"] == {"name": "qp", "options": {"solver": "daqp"}}


def test_report_regenerates_the_same_markdown_and_figures(compared, tmp_path):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(compared[0], out)
    first = (out / "report.md").read_text()
    first_tex = (out / "summary.tex").read_text()
    (out / "report.md").unlink()
    (out / "summary.tex").unlink()
    (out / "figures" / "grf_erg.png").unlink()
    assert cli.main(["report", str(out)]) == 0
    assert (out / "report.md").read_text() == first
    assert (out / "summary.tex").read_text() == first_tex
    assert (out / "figures" / "grf_erg.png").is_file()


def test_no_logs_keeps_the_summary_and_drops_the_parquet_files(fake, tmp_path):
    out = tmp_path / "nologs"
    assert cli.main(["compare", "--scenario", "fake", "--enforcers", "none,erg", "--out", str(out), "--no-timing",
                     "--no-figures", "--no-logs"]) == 0
    assert not (out / "logs").exists()
    assert ResultsTable.load(out / "summary.csv").to_frame()["status"].tolist() == ["ok", "ok"]


def test_no_figures_says_so_in_the_report(fake, tmp_path):
    out = tmp_path / "nofig"
    assert cli.main(["compare", "--scenario", "fake", "--enforcers", "erg", "--out", str(out), "--no-timing",
                     "--no-figures"]) == 0
    assert not (out / "figures").exists() and "figures skipped" in (out / "report.md").read_text()


def test_report_refuses_a_directory_that_is_not_a_result(fake, tmp_path, capsys):
    assert cli.main(["report", str(tmp_path)]) == 2
    one_error_line(capsys, "metadata.json")


# -------------------------------------------------------------------- time
def test_time_prints_the_table_and_writes_timing_csv(fake, tmp_path, capsys):
    out = tmp_path / "t"
    assert cli.main(["time", "--scenario", "fake", "--enforcers", "erg,qp", "--repetitions", "2",
                     "--observations", "60", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "median_us" in text and "qp" in text and "replayed 60 observations" in text
    frame = pd.read_csv(out / "timing.csv")
    assert frame["enforcer"].tolist() == ["erg", "qp"] and (frame["calls"] == 120).all()


def test_time_with_budgets_exits_1_on_a_failing_budget(fake, tmp_path, capsys):
    path = tmp_path / "b.toml"
    path.write_text('[tiny.limits.qp]\nmedian_us = 0.001\n')
    argv = ["time", "--scenario", "fake", "--enforcers", "erg,qp", "--repetitions", "1", "--budgets", "tiny",
            "--budgets-file", str(path)]
    assert cli.main(argv) == 1
    out = capsys.readouterr().out
    assert "qp median" in out and "FAIL" in out


@pytest.mark.slow  # compiles the timing loops of every kernel: minutes on a fresh machine
def test_time_kernel_writes_every_table_and_the_report(fake, tmp_path, capsys):
    out = tmp_path / "k"
    argv = ["time", "--kernel", "--scenario", "fake", "--enforcers", "none,erg,qp,qp:gi_numba", "--repetitions", "2",
            "--observations", "60", "--run-observations", "100", "--out", str(out)]
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    assert "net median [ns]" in text and "solver-internal [us]" in text and "The ERG kernel's median is" in text
    kernel = pd.read_csv(out / "kernel.csv")
    assert kernel["enforcer"].tolist() == ["none", "erg", "qp:gi_numba"] and (kernel["calls"] == 120).all()
    layers = pd.read_csv(out / "layers.csv")
    assert layers["enforcer"].tolist() == ["none", "erg", "qp", "qp:gi_numba"]
    for name in ("split.csv", "worst_case.csv", "deadlines.csv", "erg_operations.csv", "kernel_samples.parquet",
                 "timing_samples.parquet", "report.md", "metadata.json"):
        assert (out / name).is_file(), name
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["kind"] == "kernel_timing" and meta["timing_protocol"]["run_observations"] == 100
    assert "## Real-time deadlines" in (out / "report.md").read_text()


def test_kernel_options_and_tiers_need_kernel(fake, tmp_path, capsys):
    assert cli.main(["time", "--scenario", "fake", "--enforcers", "erg", "--run-observations", "10"]) == 2
    one_error_line(capsys, "--run-observations", "only with --kernel")
    assert cli.main(["time", "--scenario", "fake", "--enforcers", "erg", "--budgets", "kernel_fast"]) == 2
    one_error_line(capsys, "--budgets", "add --kernel")
    assert cli.main(["time", "--kernel", "--scenario", "fake", "--enforcers", "erg", "--run-observations", "0"]) == 2
    one_error_line(capsys, "--run-observations")


# ------------------------------------------------------------------- misc
def test_python_dash_m_bench_help_works():
    proc = subprocess.run([sys.executable, "-m", "bench", "--help"], capture_output=True, text=True, cwd=REPO_ROOT,
                          timeout=60)
    assert proc.returncode == 0
    for command in ("list", "run", "compare", "time", "sweep", "report"):
        assert command in proc.stdout


# --------------------------------------------------------- the real harness
def _real_harness():
    import bench

    if not hasattr(bench, "run"):
        pytest.skip("bench.run (the harness) is not available yet")


def test_real_list_names_the_scenarios(capsys):
    _real_harness()
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    assert "  paper" in out and "  short" in out


def test_real_unknown_scenario_is_exit_2(capsys, tmp_path):
    _real_harness()
    assert cli.main(["run", "--scenario", "nosuch", "--enforcer", "erg", "--out", str(tmp_path / "o")]) == 2
    one_error_line(capsys, "scenario", "nosuch", "paper")


def test_real_unknown_set_key_is_exit_2(capsys, tmp_path):
    _real_harness()
    assert cli.main(["run", "--scenario", "short", "--enforcer", "erg", "--set", "ground.friction=1",
                     "--out", str(tmp_path / "o")]) == 2
    one_error_line(capsys, "ground.friction")


def test_real_compare_on_the_short_scenario(tmp_path):
    _real_harness()
    out = tmp_path / "short"
    argv = ["compare", "--scenario", "short", "--enforcers", "none,erg", "--out", str(out), "--repetitions", "1",
            "--observations", "200", "--no-figures"]
    assert cli.main(argv) == 0
    summary = ResultsTable.load(out / "summary.csv").to_frame()
    assert summary["enforcer"].tolist() == ["none", "erg"]
    assert (summary["status"] == "ok").all(), summary[["enforcer", "error"]]
    assert (out / "report.md").is_file()
    timing = pd.read_csv(out / "timing.csv").set_index("enforcer")
    assert timing.loc["erg", "calls"] == 200 and np.isfinite(timing.loc["none", "median_us"])
    for label in ("none", "erg"):
        log = logs.read_log(out / "logs" / f"{label}.parquet")
        assert len(log) > 0


def test_a_command_started_by_reproduce_arms_itself_and_refuses_a_parent_pid_that_is_no_pid(monkeypatch, capsys):
    """Every command reads bench/runs/lifeline.py's PARENT_PID_ENV as it starts (to die with the reproduce that ran
    it); a value that is not a pid is one line naming the variable, exit 2."""
    from bench.runs import lifeline

    monkeypatch.setenv(lifeline.PARENT_PID_ENV, "not-a-pid")
    assert cli.main(["list"]) == 2
    one_error_line(capsys, lifeline.PARENT_PID_ENV, "'not-a-pid'", "pid")
