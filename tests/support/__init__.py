"""Helpers shared by test modules of several packages (synthetic logs, random states, CLI fakes, paths)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
"""The checkout's root: the directory that holds ``pyproject.toml``, ``bench/`` and ``tests/``."""
