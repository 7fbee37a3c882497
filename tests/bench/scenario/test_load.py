"""Scenario files' inheritance: a base chain has a depth limit and a cycle is refused, each as one ScenarioError
naming the file and ``scenario.base``, never a RecursionError."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.scenario import load_scenario
from bench.scenario.load import MAX_BASE_DEPTH
from plant.exceptions import ScenarioError


def write_chain(folder: Path, n_files: int, last_base: str = "paper") -> Path:
    """Files ``c0.toml`` -> ``c1.toml`` -> ... -> ``c{n_files - 1}.toml`` -> ``last_base``; returns ``c0.toml``."""
    for k in range(n_files):
        base = f"c{k + 1}.toml" if k < n_files - 1 else last_base
        (folder / f"c{k}.toml").write_text(f'[scenario]\nbase = "{base}"\n')
    return folder / "c0.toml"


def test_a_chain_of_the_most_bases_allowed_loads(tmp_path):
    sc = load_scenario(write_chain(tmp_path, MAX_BASE_DEPTH))
    assert len(sc.bases) == MAX_BASE_DEPTH and sc.bases[-1] == load_scenario("paper").source


@pytest.mark.parametrize("n_files", [MAX_BASE_DEPTH + 2, 1200])
def test_a_chain_deeper_than_the_limit_is_one_scenario_error_naming_the_file_and_the_key(tmp_path, n_files):
    with pytest.raises(ScenarioError) as info:
        load_scenario(write_chain(tmp_path, n_files))
    error = info.value
    assert error.key == "scenario.base" and error.path == str(tmp_path / f"c{MAX_BASE_DEPTH}.toml")
    assert error.value == f"c{MAX_BASE_DEPTH + 1}.toml"
    assert f"at most {MAX_BASE_DEPTH} bases" in str(error) and str(tmp_path / "c0.toml") in str(error)
    assert "\n" not in str(error) and len(str(error)) < 600


def test_a_long_cycle_is_refused_in_one_short_line(tmp_path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(write_chain(tmp_path, 40, last_base="c0.toml"))
    assert info.value.key == "scenario.base" and "lead back" in str(info.value) and len(str(info.value)) < 600
