"""The numba cache directory keyed by the sources (plant/numba_cache.py)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from plant import numba_cache

ROOT = Path(__file__).resolve().parents[2]


def _copy_packages(tmp_path: Path) -> Path:
    for package in numba_cache.PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            target = tmp_path / path.relative_to(ROOT)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(path.read_bytes())
    return tmp_path


def test_a_change_in_any_package_gives_another_directory(tmp_path):
    root = _copy_packages(tmp_path)
    before = numba_cache.cache_dir(root)
    assert before == numba_cache.cache_dir(root)  # deterministic
    assert before.name.startswith(numba_cache.PREFIX) and len(before.name) == len(numba_cache.PREFIX) + 16
    for edited in ("bench/loop/buffers.py", "governors/tip_fast.py", "plant/gait_fast.py"):
        path = root / edited
        original = path.read_bytes()
        path.write_bytes(original + b"\n# an edit\n")
        assert numba_cache.cache_dir(root) != before, edited
        path.write_bytes(original)
    assert numba_cache.cache_dir(root) == before
    (root / "plant" / "new_module.py").write_text("X = 1\n")
    assert numba_cache.cache_dir(root) != before


def test_files_outside_the_packages_do_not_key_the_cache(tmp_path):
    root = _copy_packages(tmp_path)
    before = numba_cache.cache_dir(root)
    (root / "README.md").write_text("changed")
    (root / "plant" / "notes.txt").write_text("not python")
    assert numba_cache.cache_dir(root) == before


def _assert_prints_ok(code: str) -> None:
    """Run ``code`` in a fresh interpreter on this checkout, without NUMBA_CACHE_DIR or the switch set; it prints ok."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", numba_cache.ENV_SWITCH)}
    env["PYTHONPATH"] = str(ROOT)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_import_plant_sets_the_directory_and_numba_uses_it():
    code = ("import os, plant, numba\n"
            "from numba.core import config\n"
            "from plant import numba_cache\n"
            "from pathlib import Path\n"
            "expected = str(numba_cache.cache_dir(Path(plant.__file__).resolve().parent.parent))\n"
            "assert os.environ['NUMBA_CACHE_DIR'] == expected, (os.environ['NUMBA_CACHE_DIR'], expected)\n"
            "assert config.CACHE_DIR == expected, config.CACHE_DIR\n"
            "print('ok')\n")
    _assert_prints_ok(code)


def test_numba_imported_first_is_reloaded():
    code = ("import numba\n"
            "from numba.core import config\n"
            "assert config.CACHE_DIR == ''\n"
            "import plant\n"
            "assert config.CACHE_DIR.startswith(__import__('tempfile').gettempdir()), config.CACHE_DIR\n"
            "print('ok')\n")
    _assert_prints_ok(code)


def test_a_set_directory_or_the_switch_wins(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert numba_cache.use_source_keyed_cache(ROOT) is None
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "mine")
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv(numba_cache.ENV_SWITCH, "beside")
    assert numba_cache.use_source_keyed_cache(ROOT) is None
    assert "NUMBA_CACHE_DIR" not in os.environ
