"""bench/store/atomic.py: atomic files and directories, the previous output kept on failure, output checks."""

from __future__ import annotations

import pytest

from bench.store import atomic
from bench.store.atomic import atomic_directory, atomic_write_text, check_writable_dir
from bench.store.files import METADATA_FILE
from plant.exceptions import InputError


def test_atomic_write_leaves_previous_file_on_failure(tmp_path, monkeypatch):
    path = tmp_path / "f.txt"
    atomic_write_text(path, "old")

    def broken_replace(src, dst):
        raise OSError("disk full (injected)")

    monkeypatch.setattr(atomic.os, "replace", broken_replace)
    with pytest.raises(OSError, match="injected"):
        atomic_write_text(path, "new")
    monkeypatch.undo()
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]  # no temp file left behind


def test_atomic_directory_keeps_previous_output_when_the_body_raises(tmp_path):
    out = tmp_path / "out"
    with atomic_directory(out) as stage:
        (stage / METADATA_FILE).write_text("{}")
        (stage / "summary.csv").write_text("first")
    with pytest.raises(RuntimeError):
        with atomic_directory(out) as stage:
            (stage / METADATA_FILE).write_text("{}")
            (stage / "summary.csv").write_text("half")
            raise RuntimeError("crash in the middle (injected)")
    assert (out / "summary.csv").read_text() == "first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    with atomic_directory(out) as stage:
        (stage / METADATA_FILE).write_text("{}")
        (stage / "summary.csv").write_text("second")
    assert (out / "summary.csv").read_text() == "second"


def test_atomic_directory_refuses_to_replace_a_foreign_directory(tmp_path):
    (tmp_path / "precious.txt").write_text("keep me")
    with pytest.raises(InputError, match="other files"):
        with atomic_directory(tmp_path):
            pass
    assert (tmp_path / "precious.txt").read_text() == "keep me"


def test_check_writable_dir_names_the_field(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputError, match="--out"):
        check_writable_dir(blocker)
    with pytest.raises(InputError, match="--out"):
        check_writable_dir(blocker / "sub")
    assert check_writable_dir(tmp_path / "new" / "dir") == tmp_path / "new" / "dir"
