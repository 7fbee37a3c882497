"""bench.runs.warm_background: on a first run with two cores, a second process compiles the plant's and the MPC's
kernels; it is started only then, stopped when the command ends, and a failure of it is said, never fatal."""

from __future__ import annotations

import os
import subprocess

import pytest

from bench.cli import main as cli
from bench.runs import lifeline, progress
from bench.runs import warm_background as wb
from bench.scenario import load_scenario


def test_the_plant_then_the_labels_that_compile_at_their_first_step():
    labels = ["none", "erg", "qp:gi_numba", "mpc", "mpc:gi_numba"]
    assert wb.labels_to_warm(labels) == ["none", "mpc", "mpc:gi_numba", "erg", "qp:gi_numba"]  # + one per family
    assert wb.labels_to_warm(["erg"]) == ["none", "erg"]


@pytest.mark.parametrize("first, cores, switch, expected", [
    (True, 2, None, True), (False, 2, None, False), (True, 1, None, False), (True, 2, "0", False),
    (True, 8, "1", True),
])
def test_only_a_first_run_with_a_second_core_and_not_switched_off(monkeypatch, first, cores, switch, expected):
    monkeypatch.setattr(progress, "first_run", lambda *a, **k: first)
    environ = {} if switch is None else {wb.ENV_SWITCH: switch}
    assert wb.wanted(cpu_count=cores, environ=environ) is expected


class _Scenario:
    """A scenario whose resolved text is ``text``."""

    def __init__(self, text: str):
        self.text = text

    def to_toml_text(self) -> str:
        return self.text


@pytest.fixture
def first_run(monkeypatch):
    monkeypatch.setattr(progress, "first_run", lambda *a, **k: True)
    monkeypatch.delenv(wb.ENV_SWITCH, raising=False)
    monkeypatch.setattr(wb.os, "cpu_count", lambda: 2)


def test_a_failed_background_compile_is_one_warning_line(first_run, capsys):
    with wb.background_warmup(_Scenario("[ground\nnot toml"), ["none"]) as child:
        assert child is not None
        child.wait(timeout=120)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("grfbench: warning: the background compile failed (exit 1: ")
    assert err[0].endswith("this command compiled its kernels itself")


def test_a_child_still_running_is_stopped_when_the_command_ends_and_is_not_a_failure(first_run, capsys):
    with wb.background_warmup(load_scenario("short"), ["none"]) as child:
        assert child is not None and child.poll() is None  # just started: it imports for about a second
    assert child.poll() is not None  # terminated, not left behind
    assert capsys.readouterr().err == ""


def test_nothing_is_started_without_a_first_run_or_a_scenario_text(monkeypatch):
    monkeypatch.setattr(progress, "first_run", lambda *a, **k: False)
    with wb.background_warmup(load_scenario("short"), ["none"]) as child:
        assert child is None
    monkeypatch.setattr(progress, "first_run", lambda *a, **k: True)
    with wb.background_warmup(object(), ["none"]) as child:  # a fake scenario: nothing to hand over
        assert child is None


def test_main_runs_one_shortened_loop_per_label(tmp_path, monkeypatch):
    import bench.loop.run

    calls = []
    monkeypatch.setattr(bench.loop.run, "run", lambda scenario, enforcer: calls.append((scenario.n_steps,
                                                                                         enforcer.name)))
    path = tmp_path / "s.toml"
    path.write_text(load_scenario("short").to_toml_text())
    assert wb.main([str(path), "none", "mpc:gi_numba"]) == 0
    assert [name for _, name in calls] == ["none", "mpc"] and {n for n, _ in calls} == {1}
    assert wb.main([str(path)]) == 2  # no label: the usage line


def test_a_real_first_compare_starts_it_and_ends_clean(first_run, tmp_path, capsys, monkeypatch):
    started, tied = [], []
    real_popen = subprocess.Popen

    def recording_popen(argv, **kwargs):  # subprocess.Popen of every module (git, uname, ...): keep ours
        if "bench.runs.warm_background" in argv:
            started.append(argv)
            tied.append(kwargs.get("start_new_session") and kwargs["env"].get(lifeline.PARENT_PID_ENV))
        return real_popen(argv, **kwargs)

    monkeypatch.setattr(wb.subprocess, "Popen", recording_popen)
    argv = ["-q", "compare", "--scenario", "short", "--enforcers", "none,erg,mpc:gi_numba", "--no-timing",
            "--no-figures", "--out", str(tmp_path / "cmp")]
    assert cli.main(argv) == 0
    assert len(started) == 1 and started[0][1:3] == ["-m", "bench.runs.warm_background"]
    assert started[0][4:] == ["none", "mpc:gi_numba", "erg"]  # erg: its family's compiled episode
    assert tied == [str(os.getpid())]  # dies with the command (bench/runs/lifeline.py), even on its kill -9
    assert "warning" not in capsys.readouterr().err
