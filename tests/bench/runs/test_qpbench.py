"""``grfbench qpbenchmark``: qpbenchmark itself, unmodified, benchmarks the exported force QPs into one result
directory that ``grfbench reproduce --check`` can judge."""

from __future__ import annotations

import contextlib
import json
import shutil

import pandas as pd
import pytest

from bench.cli import main as cli
from bench.repro import reproduce
from bench.repro.manifest import load_manifest
from bench.runs import qpbench
from tests.support.cli_fakes import one_error_line

pytest.importorskip("qpbenchmark")

COMMAND = "grfbench qpbenchmark --scenario short --every 50 --max-problems 2 --out reports/q"


def _manifest(root, command: str = COMMAND):
    (root / "reports").mkdir(parents=True, exist_ok=True)
    path = root / "reports" / "manifest.toml"
    path.write_text(f'[[result]]\nname = "q"\ndescription = "test"\ncommand = "{command}"\n')
    return path


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    """The command of :data:`COMMAND` run once in a fresh root (two problems: 56 qpbenchmark calls, the replay of
    eight backends; 5-10 s on a loaded machine, hence slow)."""
    root = tmp_path_factory.mktemp("root")
    _manifest(root)
    with contextlib.chdir(root):
        status = cli.main(COMMAND.split()[1:])  # as the manifest says it (reproduce compares the command)
    assert status == 0
    return root, root / "reports" / "q"


@pytest.mark.slow
def test_the_directory_holds_qpbenchmarks_results_and_report_and_the_summary(result):
    _, out = result
    assert sorted(p.name for p in out.iterdir()) == ["metadata.json", "report.md", "results.csv", "short.md",
                                                     "short.parquet", "solvers.csv"]
    results = pd.read_csv(out / "results.csv")
    assert len(results) == 2 * results["solver"].nunique() * results["settings"].nunique()
    assert set(results["settings"]) == {"default", "high_accuracy", "low_accuracy", "mid_accuracy"}
    summary = pd.read_csv(out / "solvers.csv")
    default = summary[summary["settings"] == "default"].set_index("solver")
    assert {"daqp", "quadprog", "clarabel"} <= set(default.index)
    assert default["success_rate_pct"].between(0, 100).all() and (default["problems"] == 2).all()
    assert default.at["daqp", "project_backend"] == "qp:daqp_direct"
    assert default["project_command_median_us"].gt(0).all()
    assert "(gi_numba)" in set(summary["solver"])
    assert "## default" in (out / "report.md").read_text() and "Success rate" in (out / "short.md").read_text()


@pytest.mark.slow
def test_the_result_is_current_for_reproduce_check_and_stale_for_another_sampling(result):
    root, out = result
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["kind"] == "qpbenchmark" and meta["enforcers"]["(export)"] == {"every": 50, "max_problems": 2}
    (state,) = reproduce.check(reproduce.resolve_all(load_manifest(root / "reports" / "manifest.toml")))
    assert state.reasons == ()
    other = _manifest(root / "other", COMMAND.replace("--every 50", "--every 60"))
    shutil.copytree(out, root / "other" / "reports" / "q")
    (state,) = reproduce.check(reproduce.resolve_all(load_manifest(other)))
    assert "options changed" in state.reasons[0]


@pytest.mark.parametrize("args, needles", [
    (("--enforcer", "mpc"), ("--enforcer", "mpc", "qp or qp:SOLVER")),
    (("--every", "0"), ("--every", "0", ">= 1")),
    (("--max-problems", "0"), ("--max-problems", "0", ">= 1")),
])
def test_bad_arguments_give_one_line_and_exit_2(tmp_path, capsys, args, needles):
    out = tmp_path / "q"
    assert cli.main(["-q", "qpbenchmark", "--scenario", "short", *args, "--out", str(out)]) == 2
    one_error_line(capsys, *needles)
    assert not out.exists()


def test_without_qpbenchmark_one_line_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_qpbenchmark(name, *args, **kwargs):
        if name == "qpbenchmark":
            raise ImportError("No module named 'qpbenchmark'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_qpbenchmark)
    assert cli.main(["-q", "qpbenchmark", "--scenario", "short", "--out", str(tmp_path / "q")]) == 2
    one_error_line(capsys, "qpbenchmark", "grfbench[qpbench]")


def test_an_interrupt_in_qpbenchmark_keeps_the_previous_directory(tmp_path, monkeypatch):
    out = tmp_path / "q"
    out.mkdir()
    (out / "metadata.json").write_text('{"kind": "qpbenchmark", "marker": "previous"}\n')

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(qpbench, "run_qpbenchmark", interrupted)
    assert cli.main(["-q", "qpbenchmark", "--scenario", "short", "--every", "100", "--max-problems", "1",
                     "--out", str(out)]) == 130
    assert [p.name for p in tmp_path.iterdir()] == ["q"]
    assert [p.name for p in out.iterdir()] == ["metadata.json"] and "previous" in (out / "metadata.json").read_text()
