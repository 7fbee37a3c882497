"""Hostile input to the scenario files and the loop through the CLI: one line on stderr naming the file, the key and
what is allowed, exit status 2, nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bench
from bench.cli import main as cli
from bench.scenario.load import MAX_BASE_DEPTH
from governors.base import Command
from plant.exceptions import InputError
from tests.support.cli_fakes import one_error_line


def _chain(folder: Path, n_files: int, last_base: str) -> Path:
    for k in range(n_files):
        base = f"c{k + 1}.toml" if k < n_files - 1 else last_base
        (folder / f"c{k}.toml").write_text(f'[scenario]\nbase = "{base}"\n')
    return folder / "c0.toml"


@pytest.mark.parametrize("n_files, last_base, needles", [
    (MAX_BASE_DEPTH + 2, "paper", (f"c{MAX_BASE_DEPTH}.toml: scenario.base", f"at most {MAX_BASE_DEPTH} bases")),
    (450, "paper", (f"c{MAX_BASE_DEPTH}.toml: scenario.base", f"at most {MAX_BASE_DEPTH} bases")),
    (30, "c0.toml", ("c29.toml: scenario.base", "lead back")),
])
def test_a_deep_or_cyclic_base_chain_is_one_line_exit_2(tmp_path, capsys, n_files, last_base, needles):
    top = _chain(tmp_path, n_files, last_base)
    status = cli.main(["run", "--scenario", str(top), "--enforcer", "none", "--out", str(tmp_path / "o")])
    assert status == 2
    one_error_line(capsys, *needles)
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------ a misbehaving enforcer through the Python API
class Returning:
    """An enforcer whose ``command`` returns ``make(obs)`` (a plain object, not a built-in enforcer)."""

    name = "mine"

    def __init__(self, make):
        self.make = make
        self.calls = 0

    def reset(self, obs):
        pass

    def command(self, obs):
        self.calls += 1
        return self.make(obs)


def _pd(obs) -> np.ndarray:
    return obs.K @ (obs.x_r - obs.x_p)


@pytest.mark.parametrize("make, needles", [
    (lambda obs: None, ("command()", "None", "a governors.base.Command")),
    (lambda obs: _pd(obs), ("command()", "<array of shape (3,)>", "a governors.base.Command")),
    (lambda obs: Command(a=np.zeros(4)), ("command().a", "(4,)", "shape (3,)")),
    (lambda obs: Command(a=np.zeros((3, 1))), ("command().a", "(3, 1)", "shape (3,)")),
    (lambda obs: Command(a=["x", "y", "z"]), ("command().a", "['x', 'y', 'z']", "3 real numbers")),
    (lambda obs: Command(a=_pd(obs), grf=np.zeros(7)), ("command().grf", "(7,)", "shape (2, 3)")),
    (lambda obs: Command(a=_pd(obs), x_w=np.zeros(5)), ("command().x_w", "(5,)", "shape (6,)")),
    (lambda obs: Command(a=_pd(obs), iterations="many"), ("command().iterations", "'many'", "an integer")),
    (lambda obs: Command(a=_pd(obs), status=3), ("command().status", "3", "a string")),
    (lambda obs: Command(a=_pd(obs), fallback="yes"), ("command().fallback", "'yes'", "true or false")),
    (lambda obs: Command(a=_pd(obs), solver_time_us="fast"), ("command().solver_time_us", "'fast'", "NaN")),
])
def test_a_bad_command_is_one_input_error_naming_the_enforcer_and_the_field(make, needles):
    with pytest.raises(InputError) as info:
        bench.run("short", Returning(make))
    message = str(info.value)
    assert message.startswith("enforcer 'mine': command()") and "\n" not in message, message
    for needle in needles:
        assert needle in message, message


def test_a_non_finite_command_is_the_enforcers_logged_fallback_not_a_fall():
    def sometimes_nan(obs):
        a = _pd(obs)
        return Command(a=np.full(3, np.nan) if enforcer.calls % 7 == 0 else a)

    enforcer = Returning(sometimes_nan)
    result = bench.run("short", enforcer)
    walking = result.log[result.log["stance_pair"] >= 0]
    faulty = walking["solver_status"].str.startswith("non_finite_command; fallback: ")
    assert result.summary["fell"] is False and result.summary["fell_reason"] == ""
    assert int(faulty.sum()) == enforcer.calls // 7 > 0
    assert result.summary["fallbacks"] == enforcer.calls // 7
    assert walking["fallback"][faulty].all() and not walking["fallback"][~faulty].any()
    assert (walking["solver_status"][~faulty] == "ok").all()
    assert np.isfinite(walking[["a_x", "a_y", "a_z"]].to_numpy()).all()
