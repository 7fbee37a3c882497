"""Hostile manifests for ``grfbench reproduce`` (bench/repro/reproduce.py): a result directory outside the
manifest's root.

A manifest command's ``--out`` is relative to the manifest's root (the directory above ``reports/``), and
``reproduce`` replaces that directory with the command's new result. An absolute ``--out``, one that climbs out
with ``..``, one reached through a symlink that points elsewhere, the root itself or the directory holding the
manifest would make it replace a directory that is not a result of this manifest. Each is refused in one line
naming the entry and ``--out``, exit status 2, before anything runs, with and without ``--check``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.cli import main as cli
from bench.repro import reproduce
from bench.repro.manifest import ManifestError, load_manifest
from tests.support.cli_fakes import one_error_line

COMMAND = "grfbench compare --scenario short --enforcers none --no-timing --no-figures --no-logs --set run.n_steps=1"


def _manifest(root: Path, outs: dict[str, str]) -> Path:
    """``root/reports/manifest.toml`` with one entry per (name, --out)."""
    (root / "reports").mkdir(parents=True, exist_ok=True)
    path = root / "reports" / "manifest.toml"
    path.write_text("".join(f"[[result]]\nname = '{name}'\ncommand = \"{COMMAND} --out '{out}'\"\n\n"
                            for name, out in outs.items()))
    return path


def _escapes(tmp_path: Path) -> dict[str, str]:
    """--out values that leave the root ``tmp_path / 'repo'``; the directory they name is ``tmp_path / 'elsewhere'``
    (or the root, or its reports/)."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "repo" / "reports").mkdir(parents=True)
    (tmp_path / "repo" / "reports" / "link").symlink_to(elsewhere, target_is_directory=True)
    return {"absolute": str(elsewhere / "x"), "dotdot": "reports/../../elsewhere/x", "symlink": "reports/link/x",
            "root": ".", "manifest directory": "reports", "above the root": ".."}


CASES = ("absolute", "dotdot", "symlink", "root", "manifest directory", "above the root")


@pytest.mark.parametrize("case", CASES)
def test_an_out_outside_the_manifest_root_is_one_line_exit_2_before_anything_runs(case, tmp_path, capsys):
    out = _escapes(tmp_path)[case]
    path = _manifest(tmp_path / "repo", {"fine": "reports/fine", "evil": out})
    for extra in ([], ["--check"], ["--only", "fine"]):
        assert cli.main(["reproduce", "--manifest", str(path), *extra]) == 2
        one_error_line(capsys, str(path), "evil.command", "--out", repr(out), "inside the manifest's root")
    assert not (tmp_path / "repo" / "reports" / "fine").exists()  # nothing ran, not even the good entry
    assert list((tmp_path / "elsewhere").iterdir()) == []
    with pytest.raises(ManifestError):
        reproduce.resolve_all(load_manifest(path))


def test_an_out_with_dotdot_or_a_symlink_that_stays_inside_the_root_is_allowed(tmp_path):
    root = tmp_path / "repo"
    (root / "results").mkdir(parents=True)
    (root / "reports").mkdir()
    (root / "reports" / "inside").symlink_to(root / "results", target_is_directory=True)
    path = _manifest(root, {"a": "reports/../reports/a", "b": "reports/inside/b", "c": "results/c"})
    planned = reproduce.resolve_all(load_manifest(path))
    real = root.resolve()
    assert [p.out_dir.resolve() for p in planned] == [real / "reports" / "a", real / "results" / "b",
                                                       real / "results" / "c"]
