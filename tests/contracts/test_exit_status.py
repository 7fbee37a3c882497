"""Exit status tells the truth: absurd sizes and bad solver options refused up front, a command whose every
run failed exits non-zero and keeps the previous output, corrupt inputs give one line and exit 2 naming
the file (and row), integer and boolean scenario keys can be swept."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

import governors
from bench.cli import main as cli
from bench.runs import sweep
from bench.scenario import load_scenario
from bench.store import atomic
from tests.support import REPO_ROOT as ROOT
from tests.support.cli_fakes import FAILING, one_error_line


def _previous_output(out: Path) -> bytes:
    out.mkdir(parents=True)
    (out / "metadata.json").write_text('{"kind": "comparison", "marker": "previous"}\n')
    return (out / "metadata.json").read_bytes()


# ------------------------------------------------------------ refused up front
def test_absurd_n_steps_is_refused_up_front_and_keeps_the_output(tmp_path, capsys):
    out = tmp_path / "X"
    before = _previous_output(out)
    status = cli.main(["run", "--scenario", "short", "--enforcer", "erg", "--set", "run.n_steps=1000000000",
                       "--out", str(out)])
    assert status == 2
    one_error_line(capsys, "run.n_steps", "1000000000", "memory")
    assert (out / "metadata.json").read_bytes() == before


def test_a_reasonable_n_steps_is_still_allowed():
    assert load_scenario("short").with_overrides({"run.n_steps": 200}).n_steps == 200


@pytest.mark.skipif("mpc" not in governors.available() or "osqp" not in governors.solvers("mpc"), reason="no CasADi")
@pytest.mark.parametrize("options", ["{bogus = 1}", "{osqp = {bogus = 1}}", '{osqp = {max_iter = "x"}}'])
def test_bad_mpc_solver_options_are_refused_up_front(options, tmp_path, capsys):
    status = cli.main(["run", "--scenario", "short", "--enforcer", "mpc", "--option", f"mpc.solver_options={options}",
                       "--out", str(tmp_path / "o"), "--no-figures"])
    assert status == 2
    one_error_line(capsys, "solver_options")
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------ all runs failed
def test_every_run_failing_exits_1_and_keeps_the_previous_output(fake, tmp_path, capsys):
    out = tmp_path / "X"
    before = _previous_output(out)
    FAILING.update({"none", "erg"})
    status = cli.main(["compare", "--scenario", "fake", "--enforcers", "none,erg", "--no-timing", "--no-figures",
                       "--out", str(out)])
    assert status == 1
    err = capsys.readouterr().err
    assert "every run failed" in err and "blew up" in err
    assert (out / "metadata.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["X"]  # no staging directory left


def test_one_run_of_two_failing_still_writes_the_output(fake, tmp_path):
    FAILING.add("erg")
    status = cli.main(["compare", "--scenario", "fake", "--enforcers", "none,erg", "--no-timing", "--no-figures",
                       "--out", str(tmp_path / "X")])
    assert status == 0
    assert (tmp_path / "X" / "summary.csv").is_file()


# ------------------------------------------------------------ corrupt inputs
@pytest.mark.parametrize("content", [bytes(range(256)) * 4, b"\xff\xfe[run]\nn_steps = 4\n"],
                         ids=["binary", "non-utf8"])
def test_binary_or_non_utf8_scenario_file_is_one_line_exit_2(content, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    assert cli.main(["run", "--scenario", str(path), "--enforcer", "erg", "--out", str(tmp_path / "o")]) == 2
    one_error_line(capsys, str(path))


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory):
    """A real ``run`` output with a log, a summary, timing.csv and timing samples (short scenario, 1 step)."""
    out = tmp_path_factory.mktemp("res") / "D"
    status = cli.main(["run", "--scenario", "short", "--enforcer", "none", "--set", "run.n_steps=1", "--timing",
                       "--repetitions", "1", "--observations", "50", "--no-figures", "--out", str(out)])
    assert status == 0
    return out


def _corrupt(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif how == "garbage":
        path.write_bytes(b"\x00\x01garbage\xff" * 50)
    elif how == "empty":
        path.write_bytes(b"")


CORRUPTIONS = [
    ("logs/none.parquet", "truncate"),
    ("logs/none.parquet", "garbage"),
    ("metadata.json", "truncate"),
    ("metadata.json", "garbage"),
    ("summary.csv", "empty"),
    ("summary.csv", "garbage"),
    ("timing.csv", "garbage"),
    ("timing.csv", "empty"),
    ("timing_samples.parquet", "garbage"),
]


@pytest.mark.parametrize("name,how", CORRUPTIONS, ids=[f"{n}-{h}" for n, h in CORRUPTIONS])
def test_report_on_a_corrupt_file_is_one_line_exit_2_naming_it(name, how, result_dir, tmp_path, capsys):
    where = tmp_path / "D"
    shutil.copytree(result_dir, where)
    _corrupt(where / name, how)
    assert cli.main(["report", str(where)]) == 2
    one_error_line(capsys, Path(name).name)


@pytest.mark.parametrize("column,value", [("fell", "maybe"), ("distance_m", "abc"), ("fallbacks", "1.5"),
                                          ("status", "perhaps")])
def test_corrupted_summary_values_are_refused_naming_file_and_line(column, value, result_dir, tmp_path, capsys):
    where = tmp_path / "D"
    shutil.copytree(result_dir, where)
    frame = pd.read_csv(where / "summary.csv", dtype=str, keep_default_na=False)
    frame.loc[0, column] = value
    frame.to_csv(where / "summary.csv", index=False)
    assert cli.main(["report", str(where)]) == 2
    one_error_line(capsys, "summary.csv", "line 2", value)


def test_truncated_sweep_csv_is_refused(fake, tmp_path, capsys):
    out = tmp_path / "S"
    assert cli.main(["-q", "sweep", "--scenario", "fake", "--grid", "mu_s=0.2,0.3,0.4", "--enforcers", "none",
                     "--no-figures", "--out", str(out)]) == 0
    lines = (out / "sweep.csv").read_text().splitlines(keepends=True)
    for cut in ("".join(lines[:-1]), "".join(lines)[:-40]):  # a whole row lost, and a row cut in the middle
        (out / "sweep.csv").write_text(cut)
        assert cli.main(["report", str(out)]) == 2
        one_error_line(capsys, "sweep.csv")


def test_out_inside_a_read_only_parent_is_one_line_exit_2(fake, tmp_path, capsys, monkeypatch):
    """An existing output whose parent cannot take the staging directory (simulated: root ignores modes)."""
    out = tmp_path / "X"
    before = _previous_output(out)
    real = atomic.tempfile.mkdtemp

    def refuse(*args, **kwargs):
        if "staging" in str(kwargs.get("prefix", "")):
            raise PermissionError(13, "Permission denied")
        return real(*args, **kwargs)

    monkeypatch.setattr(atomic.tempfile, "mkdtemp", refuse)
    status = cli.main(["compare", "--scenario", "fake", "--enforcers", "none", "--no-timing", "--out", str(out)])
    assert status == 2
    one_error_line(capsys, "--out", "Permission denied")
    assert (out / "metadata.json").read_bytes() == before


def test_corrupt_metadata_through_the_console_entry_point_has_no_traceback(result_dir, tmp_path):
    where = tmp_path / "D"
    shutil.copytree(result_dir, where)
    (where / "metadata.json").write_text('{"kind": "compar')
    proc = subprocess.run([sys.executable, "-m", "bench", "report", str(where)], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "metadata.json" in proc.stderr


# ------------------------------------------------------------ sweepable keys
def test_integer_and_boolean_keys_can_be_swept():
    scenario = load_scenario("short")
    key, values = sweep.resolve_grid(scenario, sweep.parse_grid("n_steps=1,2"))
    assert key == "run.n_steps" and values == [1, 2] and all(type(v) is int for v in values)
    assert sweep.resolve_grid(scenario, sweep.parse_grid("n_steps=1:3:1"))[1] == [1, 2, 3]
    key, values = sweep.resolve_grid(scenario, sweep.parse_grid("preload=true,false"))
    assert key == "initial.preload" and values == [True, False]
    assert sweep.parse_grid("mu_s=0.2,0.3")[1] == [0.2, 0.3]


def test_a_bad_grid_value_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "S"
    status = cli.main(["sweep", "--scenario", "short", "--grid", "mu_s=0.2,-1", "--enforcers", "none",
                       "--out", str(out)])
    assert status == 2
    one_error_line(capsys, "--grid", "-1")
    assert not out.exists()
