"""Where numba caches the compiled kernels: one directory per state of the sources (set on ``import plant``).

numba invalidates a cached function when its own source file changes, not when a function or a module-level constant
it takes from another module does (a buffer offset of ``bench/loop/buffers.py``, a kernel of
``governors/tip_fast.py``). A cache kept across such a change can run stale machine code: seen in this project after
a ``git pull`` that grew the plant state (NaN log rows, a closed loop that aborted) until the ``__pycache__`` caches
were deleted by hand. So, unless ``NUMBA_CACHE_DIR`` is set already, importing this module (``plant/__init__.py``
does, before any kernel is defined; :func:`use_source_keyed_cache`) points numba at ``<temp
dir>/grfbench-numba-src-<digest>``, the digest a SHA-256 over the checkout's path and the path and bytes of every
``.py`` file of the three packages ``plant``, ``governors`` and ``bench`` (about 150 files, ~10 ms). Any change to
them gives a new, empty directory: the next run compiles (and says so, :func:`bench.runs.progress.first_run`), it
never runs machine code of other sources. Directories of older sources are left in the temp dir (another checkout
may use them); deleting them only costs a compile. ``GRFBENCH_NUMBA_CACHE=beside`` keeps numba's default (the
``__pycache__`` beside each source).
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from pathlib import Path

ENV_SWITCH = "GRFBENCH_NUMBA_CACHE"
"""Environment variable: ``beside`` keeps numba's default cache location (``__pycache__`` beside each source)."""
PACKAGES = ("plant", "governors", "bench")
"""The packages whose sources key the cache (every compiled kernel and every constant one reads lives in them)."""
PREFIX = "grfbench-numba-src-"
"""The name of a cache directory: this prefix, then the first 16 hex digits of :func:`sources_digest`."""


def sources_digest(root: Path) -> str:
    """SHA-256 (hex) over ``root`` (the directory holding the packages, resolved: each checkout its own directory),
    then the relative path and the bytes of every ``.py`` file of :data:`PACKAGES` under it, in sorted order."""
    digest = hashlib.sha256(str(root.resolve()).encode() + b"\0")  # numba files its cache by the source's path too
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(b"\0")
            digest.update(path.read_bytes())
            digest.update(b"\0")
    return digest.hexdigest()


def cache_dir(root: Path) -> Path:
    """The cache directory of the sources under ``root``: ``<temp dir>/grfbench-numba-src-<16 hex digits>``."""
    return Path(tempfile.gettempdir()) / f"{PREFIX}{sources_digest(root)[:16]}"


def use_source_keyed_cache(root: Path | None = None) -> str | None:
    """Point numba's cache at :func:`cache_dir` of ``root`` (default: the directory holding this package) unless
    ``NUMBA_CACHE_DIR`` is set or ``GRFBENCH_NUMBA_CACHE=beside``; returns the directory set, or None. If numba
    was imported already its configuration is reloaded (numba reads ``NUMBA_CACHE_DIR`` when a kernel is
    defined)."""
    if os.environ.get("NUMBA_CACHE_DIR") or os.environ.get(ENV_SWITCH) == "beside":
        return None
    root = Path(__file__).resolve().parent.parent if root is None else root
    where = str(cache_dir(root))
    os.environ["NUMBA_CACHE_DIR"] = where
    if "numba" in sys.modules:
        from numba.core import config

        config.reload_config()
    return where


use_source_keyed_cache()
