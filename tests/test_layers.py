"""The package layers: ``plant`` <- ``governors`` <- ``bench`` (docs/design.md section 2).

Every import of every module (module level and inside functions, absolute and relative) is read with
``ast``; a lower layer never imports a higher one.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("plant", "governors", "bench")
"""Lowest first: a package may import only the packages before it (and itself)."""


def imported_packages(path: Path, package: str) -> set[str]:
    """Top-level names of the project packages that the module at ``path`` imports."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: stays inside the module's own package
                found.add(package)
            elif node.module:
                found.add(node.module.split(".")[0])
    return found & set(LAYERS)


@pytest.mark.parametrize("package", LAYERS)
def test_no_package_imports_a_higher_layer(package):
    allowed = set(LAYERS[: LAYERS.index(package) + 1])
    offenders = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        bad = imported_packages(path, package) - allowed
        if bad:
            offenders[str(path.relative_to(ROOT))] = sorted(bad)
    assert not offenders, f"imports from a higher layer: {offenders}"


def test_the_check_can_fail(tmp_path):
    module = tmp_path / "bad.py"
    module.write_text("def f():\n    from bench import harness\n    import governors.tip\n")
    assert imported_packages(module, "plant") == {"bench", "governors"}
