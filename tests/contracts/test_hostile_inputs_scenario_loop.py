"""Hostile input to the scenario files and the loop through the CLI: one line on stderr naming the file, the key and
what is allowed, exit status 2, nothing written."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.cli import main as cli
from bench.scenario.load import MAX_BASE_DEPTH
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
