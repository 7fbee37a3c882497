"""scripts/compare_logs.py: the main-versus-branch log check finds a one-ulp change and ignores the timing columns."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd

from tests.support import REPO_ROOT

SCRIPT = REPO_ROOT / "scripts" / "compare_logs.py"


def _module():
    spec = importlib.util.spec_from_file_location("compare_logs", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _write(module, directory: Path, change=None) -> None:
    directory.mkdir()
    for label, _ in module.CASES:
        for enforcer in module.ENFORCERS:
            df = pd.DataFrame({"a_x": np.array([0.1, np.nan, 0.3]), "compute_ns": np.array([5, 6, 7]),
                               "solver_status": pd.array(["ok", "ok", "held"], dtype="string")})
            if change is not None and (label, enforcer) == change[0]:
                change[1](df)
            df.to_parquet(module._file(directory, label, enforcer))


def test_identical_logs_pass_and_timing_is_ignored(tmp_path, capsys):
    m = _module()
    _write(m, tmp_path / "a")

    def retime(df):
        df["compute_ns"] = [50, 60, 70]

    _write(m, tmp_path / "b", ((m.CASES[0][0], "erg"), retime))
    assert m.compare(tmp_path / "a", tmp_path / "b") == 0
    assert "DIFFERENT" not in capsys.readouterr().out


def test_a_one_ulp_change_fails_naming_the_column(tmp_path, capsys):
    m = _module()
    _write(m, tmp_path / "a")

    def nudge(df):
        df.loc[0, "a_x"] = np.nextafter(0.1, 1.0)

    _write(m, tmp_path / "b", ((m.CASES[1][0], "mpc:gi_numba"), nudge))
    assert m.compare(tmp_path / "a", tmp_path / "b") == 1
    out = capsys.readouterr().out
    assert "mpc:gi_numba: DIFFERENT in ['a_x']" in out


def test_bad_usage_exits_2(capsys):
    assert _module().main(["nonsense"]) == 2
