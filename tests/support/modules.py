"""Throw-away Python modules for the tests of guarded imports and registries."""

from __future__ import annotations

import sys


def module_file(tmp_path, monkeypatch, name: str, source: str) -> str:
    """Write ``source`` as module ``name`` under ``tmp_path``, importable for this test only (``monkeypatch``
    restores ``sys.path`` and ``sys.modules``); returns ``name``."""
    (tmp_path / f"{name}.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, name, raising=False)
    return name
