"""Reproducing the committed results: the manifest of ``reports/``, ``grfbench reproduce``, what changed.

* :mod:`bench.repro.manifest`: ``reports/manifest.toml``, every committed result and its command;
* :mod:`bench.repro.reproduce`: rerun the stale ones (``--check``: list them without running);
* :mod:`bench.repro.changes`: what changed between two versions of a result table, timing aside.
"""
