"""No function of the packages is longer than :data:`MAX_FUNCTION_LINES` lines (the developers' guide).

Every function and method of ``plant/``, ``governors/``, ``bench/`` and ``studies/`` (nested ones too) is read
with ``ast``; its length runs from its ``def`` line to its last line, docstring and comments included,
decorators not. Generated or table code may be exempted in :data:`ALLOWED`, each entry with the reason.
"""

from __future__ import annotations

import ast
from pathlib import Path

from tests.support import REPO_ROOT as ROOT

PACKAGES = ("plant", "governors", "bench", "studies")
"""The packages whose functions are measured."""

MAX_FUNCTION_LINES = 80
"""The longest a function may be [lines]."""

ALLOWED: dict[str, str] = {}
"""``"path/to/module.py:qualified.name"`` -> why this function may be longer (generated or table code only).
Empty: every function keeps the limit."""


def function_lengths(path: Path, root: Path) -> dict[str, int]:
    """``"module path:qualified name"`` -> length in lines of every function and method defined in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    where = path.relative_to(root).as_posix()
    out: dict[str, int] = {}

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    out[f"{where}:{name}"] = child.end_lineno - child.lineno + 1
                visit(child, name + ".")
            else:
                visit(child, prefix)

    visit(tree, "")
    return out


def too_long(root: Path, packages: tuple[str, ...] = PACKAGES, limit: int = MAX_FUNCTION_LINES,
             allowed: dict[str, str] = ALLOWED) -> dict[str, int]:
    """Every function of ``packages`` under ``root`` longer than ``limit`` lines and not in ``allowed``."""
    out: dict[str, int] = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            if "__pycache__" in path.parts:
                continue
            lengths = function_lengths(path, root)
            out.update({name: n for name, n in lengths.items() if n > limit and name not in allowed})
    return out


def test_no_function_is_longer_than_the_limit():
    offenders = too_long(ROOT)
    listing = "\n".join(f"  {name}: {n} lines" for name, n in sorted(offenders.items()))
    assert not offenders, f"functions over {MAX_FUNCTION_LINES} lines (split them):\n{listing}"


def test_every_allowed_function_exists_and_is_still_long():
    lengths: dict[str, int] = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            lengths.update(function_lengths(path, ROOT))
    stale = [name for name in ALLOWED if lengths.get(name, 0) <= MAX_FUNCTION_LINES]
    assert not stale, f"ALLOWED entries that are gone or short now (remove them): {stale}"


def test_the_length_check_can_fail(tmp_path):
    package = tmp_path / "pkg"
    package.mkdir()
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    (package / "mod.py").write_text(
        f"def long():\n{body}\n\n\ndef short():\n    return 1\n\n\n"
        f"class Holder:\n    def method(self):\n{body.replace('    ', '        ')}\n\n"
        f"    def fine(self):\n        def inner():\n{body.replace('    ', '            ')}\n        return inner\n"
    )
    found = too_long(tmp_path, ("pkg",))
    n = MAX_FUNCTION_LINES
    assert found == {"pkg/mod.py:long": n + 1, "pkg/mod.py:Holder.method": n + 1, "pkg/mod.py:Holder.fine": n + 3,
                     "pkg/mod.py:Holder.fine.inner": n + 1}
    exempt = too_long(tmp_path, ("pkg",), allowed={"pkg/mod.py:long": "a table"})
    assert exempt.keys() == found.keys() - {"pkg/mod.py:long"}
