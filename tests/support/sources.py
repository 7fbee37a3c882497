"""A copy of the fingerprinted sources, for tests that edit a source and watch the fingerprint change."""

from __future__ import annotations

import shutil
from pathlib import Path

from bench.store import fingerprint


def copy_sources(dest: Path) -> Path:
    """Copy every fingerprinted file of this source tree to ``dest`` (same relative paths)."""
    for name in fingerprint.source_files():
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(fingerprint.SOURCE_ROOT / name, target)
    return dest
