"""``grfbench export-qp`` with bad input: one line naming the field, exit 2, and no file (or the previous one) left."""

from __future__ import annotations

import pytest

from bench.cli import main as cli
from bench.runs import export_qp
from bench.store import atomic
from tests.support.cli_fakes import one_error_line


def _export(tmp_path, *extra: str, out: str | None = None) -> int:
    target = out if out is not None else str(tmp_path / "set.parquet")
    return cli.main(["-q", "export-qp", "--scenario", "short", *extra, "--out", target])


@pytest.mark.parametrize("args, needles", [
    (("--enforcer", "erg"), ("--enforcer", "erg", "qp, qp:SOLVER, mpc or mpc:SOLVER")),
    (("--enforcer", "none"), ("--enforcer", "none")),
    (("--enforcer", "qp:gi_numba"), ("--enforcer", "qp:gi_numba", "6-variable")),
    (("--enforcer", "qp:nosuch"), ("nosuch",)),
    (("--every", "0"), ("--every", "0", ">= 1")),
    (("--every", "-3"), ("--every", "-3", ">= 1")),
    (("--max-problems", "0"), ("--max-problems", "0", ">= 1")),
    (("--set", "ground.mu_s=-1"), ("mu_s",)),
    (("--option", "qp.regularization=0"), ("regularization",)),
])
def test_bad_arguments_give_one_line_and_exit_2(tmp_path, capsys, args, needles):
    assert _export(tmp_path, *args) == 2
    one_error_line(capsys, *needles)
    assert not (tmp_path / "set.parquet").exists()


@pytest.mark.parametrize("name, needle", [("set.csv", ".parquet"), ("missing/set.parquet", "does not exist")])
def test_a_bad_out_path_is_refused_before_the_run(tmp_path, capsys, name, needle):
    assert _export(tmp_path, out=str(tmp_path / name)) == 2
    one_error_line(capsys, "--out", needle)


def test_a_directory_as_out_is_refused(tmp_path, capsys):
    (tmp_path / "d.parquet").mkdir()
    assert _export(tmp_path, out=str(tmp_path / "d.parquet")) == 2
    one_error_line(capsys, "--out", "directory")


def test_a_set_too_large_for_memory_is_refused_at_the_first_problem(tmp_path, capsys, monkeypatch):
    """The projection of MAX_EXPORT_BYTES: refused at the first recorded problem, the previous file kept."""
    out = tmp_path / "set.parquet"
    out.write_bytes(b"previous")
    monkeypatch.setattr(export_qp, "MAX_EXPORT_BYTES", 8 * 131 * 10)  # ten default QPs (131 floats each)
    assert _export(tmp_path, "--max-problems", "11") == 2
    one_error_line(capsys, "--max-problems", "11", "at most 10 problems", "MAX_EXPORT_BYTES")
    assert out.read_bytes() == b"previous"


def test_an_interrupted_write_keeps_the_previous_file(tmp_path, monkeypatch):
    """Ctrl-C while the new file is being synced to disk: the previous file stays, no temporary file is left."""
    out = tmp_path / "set.parquet"
    out.write_bytes(b"previous")

    def interrupted(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(atomic.os, "fsync", interrupted)
    assert _export(tmp_path, "--max-problems", "1") == 130
    assert out.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["set.parquet"]
