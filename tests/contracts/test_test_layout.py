"""The layout of tests/ (issue 28): it mirrors the packages, every solver backend has its test file, and no test
module imports another.

* every folder under ``tests/`` other than :data:`OWN_FOLDERS` mirrors a package folder of the checkout
  (``tests/bench/loop`` <-> ``bench/loop/__init__.py``); a folder named ``data`` holds test data beside the tests
  that read it, and no Python;
* every module of :data:`BACKEND_PACKAGES` but ``__init__`` (the registry, tested in ``test_registry.py``) has
  ``tests/<package>/test_<module>.py``, unless it only declares an interface (:data:`INTERFACE_ONLY`, itself
  checked: such a module holds no behaviour);
* an import of ``tests.*`` anywhere under ``tests/`` is one of ``tests.support`` (helpers) or nothing: fixtures
  come from ``conftest.py`` files, which pytest loads, never by importing a test module. Imports are read with
  ``ast`` (absolute and relative) and, for the code a test hands to a subprocess, from the source text.

Each check is a function of the checkout's root, run here on the checkout and on small trees that break it.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from tests.support import REPO_ROOT as ROOT

OWN_FOLDERS = ("contracts", "support", "scripts")
"""Folders of ``tests/`` that mirror no package: cross-cutting contracts, shared helpers, the scripts' tests
(``scripts/`` is not a package)."""
DATA_FOLDER = "data"
"""The name of a folder of test data (files the tests beside it read)."""
BACKEND_PACKAGES = ("governors/qp/backends", "governors/mpc/backends")
"""The solver backends: one module per backend."""
INTERFACE_ONLY = {
    "governors/mpc/backends/base.py": "the MPC backend interface: build and solve raise NotImplementedError",
}
"""Backend modules without a test file of their own, and why: they declare an interface and hold no behaviour."""
ALLOWED_TEST_IMPORTS = ("tests.support",)
"""The only part of ``tests`` a test module may import (and its submodules)."""
IMPORT_IN_TEXT = re.compile(r"\b(?:from|import)\s+(tests(?:\.\w+)*)(?:\s+import\s+([\w, ]+))?")


def _ignored(parts: tuple[str, ...]) -> bool:
    return "__pycache__" in parts or parts[0] in OWN_FOLDERS


def unmirrored_folders(root: Path) -> list[str]:
    """Folders of ``root/tests`` (outside :data:`OWN_FOLDERS`) that mirror no package folder of ``root``, and data
    folders that hold Python."""
    tests = root / "tests"
    problems = []
    for folder in sorted(p for p in tests.rglob("*") if p.is_dir()):
        rel = folder.relative_to(tests)
        if _ignored(rel.parts):
            continue
        if DATA_FOLDER in rel.parts:
            if rel.name == DATA_FOLDER and any(folder.rglob("*.py")):
                problems.append(f"tests/{rel.as_posix()}: a data folder holding Python")
            continue
        if not (root / rel / "__init__.py").is_file():
            problems.append(f"tests/{rel.as_posix()}: no package {rel.as_posix()}/")
    return problems


def backends_without_tests(root: Path) -> list[str]:
    """Backend modules of :data:`BACKEND_PACKAGES` under ``root`` without their ``tests/.../test_<module>.py``."""
    problems = []
    for package in BACKEND_PACKAGES:
        for module in sorted((root / package).glob("*.py")):
            rel = module.relative_to(root).as_posix()
            if module.name == "__init__.py" or rel in INTERFACE_ONLY:
                continue
            if not (root / "tests" / package / f"test_{module.stem}.py").is_file():
                problems.append(f"{rel}: no tests/{package}/test_{module.stem}.py")
    return problems


def _module_name(root: Path, path: Path) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _absolute(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The absolute module a (possibly relative) ``from ... import`` names."""
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(root: Path, path: Path) -> set[str]:
    """Every module ``path`` imports (``from a import b`` counts ``a`` and ``a.b``), by ``ast`` and in its text."""
    module = _module_name(root, path)
    text = path.read_text()
    found: set[str] = set()
    for node in ast.walk(ast.parse(text, filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node, module, path.name == "__init__.py")
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names if alias.name != "*")
    for match in IMPORT_IN_TEXT.finditer(text):  # code written in strings (a subprocess's ``python -c``)
        found.add(match.group(1))
        found.update(f"{match.group(1)}.{name.strip()}" for name in (match.group(2) or "").split(",") if name.strip())
    return found


def _forbidden(name: str) -> bool:
    """A module under ``tests`` that is neither in :data:`ALLOWED_TEST_IMPORTS` nor a package above one of them."""
    if name != "tests" and not name.startswith("tests."):
        return False
    allowed = any(name == ok or name.startswith(ok + ".") for ok in ALLOWED_TEST_IMPORTS)
    above = any(ok.startswith(name + ".") for ok in ALLOWED_TEST_IMPORTS)
    return not (allowed or above)


def imports_of_test_modules(root: Path) -> list[str]:
    """``file: imports name`` for every import, by a Python file under ``root/tests``, of a module under ``tests``
    other than :data:`ALLOWED_TEST_IMPORTS`."""
    problems = []
    for path in sorted((root / "tests").rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        problems += [f"{rel}: imports {name}" for name in sorted(_imports(root, path)) if _forbidden(name)]
    return problems


def interface_only_problems(root: Path) -> list[str]:
    """Modules of :data:`INTERFACE_ONLY` that are missing or hold behaviour: a function body other than a docstring,
    ``raise NotImplementedError`` and ``self.<name> = <argument>``."""
    problems = []
    for rel in INTERFACE_ONLY:
        path = root / rel
        if not path.is_file():
            problems.append(f"{rel}: missing (drop it from INTERFACE_ONLY)")
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                args = {a.arg for a in node.args.args + node.args.kwonlyargs}
                if not all(_declares_only(statement, args) for statement in node.body):
                    problems.append(f"{rel}: {node.name} has behaviour (give the module its test file)")
    return problems


def _declares_only(statement: ast.stmt, args: set[str]) -> bool:
    if isinstance(statement, ast.Expr) and isinstance(statement.value, ast.Constant):
        return True  # docstring
    if isinstance(statement, ast.Raise) and statement.exc is not None:
        exc = statement.exc.func if isinstance(statement.exc, ast.Call) else statement.exc
        return isinstance(exc, ast.Name) and exc.id == "NotImplementedError"
    if isinstance(statement, ast.Assign) and len(statement.targets) == 1:
        target, value = statement.targets[0], statement.value
        return (isinstance(target, ast.Attribute) and isinstance(target.value, ast.Name) and target.value.id == "self"
                and isinstance(value, ast.Name) and value.id in args)
    return False


# ------------------------------------------------------------------ the checkout
def test_every_test_folder_mirrors_a_package_folder():
    assert unmirrored_folders(ROOT) == []


def test_every_backend_module_has_its_test_file():
    assert backends_without_tests(ROOT) == []
    assert interface_only_problems(ROOT) == []


def test_no_test_module_imports_another_test_module():
    assert imports_of_test_modules(ROOT) == []


# ------------------------------------------------------------------ the checks can fail
def _tree(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def test_a_test_folder_without_its_package_is_reported(tmp_path):
    root = _tree(tmp_path, {
        "bench/__init__.py": "", "bench/loop/__init__.py": "",
        "tests/bench/loop/test_run.py": "", "tests/bench/gone/test_x.py": "", "tests/bench/loop/data/case.json": "{}",
        "tests/bench/loop/data/stray.py": "", "tests/support/logs.py": "", "tests/contracts/test_y.py": "",
        "tests/scripts/test_z.py": "", "tests/bench/gone/__pycache__/x.pyc": "",
    })
    assert unmirrored_folders(root) == ["tests/bench/gone: no package bench/gone/",
                                        "tests/bench/loop/data: a data folder holding Python"]


def test_a_backend_without_its_test_file_is_reported(tmp_path):
    root = _tree(tmp_path, {
        "governors/qp/backends/__init__.py": "", "governors/qp/backends/base.py": "",
        "governors/qp/backends/new_solver.py": "", "tests/governors/qp/backends/test_base.py": "",
        "governors/mpc/backends/__init__.py": "", "governors/mpc/backends/base.py": "",
    })
    assert backends_without_tests(root) == [
        "governors/qp/backends/new_solver.py: no tests/governors/qp/backends/test_new_solver.py"]


def test_behaviour_in_an_interface_only_module_is_reported(tmp_path):
    root = _tree(tmp_path, {"governors/mpc/backends/base.py": (
        "class B:\n    def __init__(self, horizon):\n        '''doc'''\n        self.horizon = horizon\n\n"
        "    def build(self, model):\n        raise NotImplementedError\n\n"
        "    def solve(self, obs):\n        return obs.x_p * 2\n")})
    assert interface_only_problems(root) == [
        "governors/mpc/backends/base.py: solve has behaviour (give the module its test file)"]
    assert interface_only_problems(tmp_path / "elsewhere") == [
        "governors/mpc/backends/base.py: missing (drop it from INTERFACE_ONLY)"]


T = "tests"  # the examples below are built from it, so that this file's own text imports nothing


@pytest.mark.parametrize("source, imported", [
    (f"from {T}.bench.store.test_results import synthetic_log\n", f"{T}.bench.store.test_results"),
    (f"import {T}.bench.cli.test_main as test_main\n", f"{T}.bench.cli.test_main"),
    (f"from {T}.bench.cli import test_main\n", f"{T}.bench.cli.test_main"),
    (f"from {T} import bench\n", f"{T}.bench"),
    ("from .test_other import helper\n", f"{T}.bench.loop.test_other"),
    ("from . import conftest\n", f"{T}.bench.loop.conftest"),
    (f"CODE = 'import sys; from {T}.bench.cli.test_main import *; sys.exit(0)'\n", f"{T}.bench.cli.test_main"),
])
def test_an_import_of_a_test_module_is_reported(tmp_path, source, imported):
    fine = f"from {T}.support.logs import synthetic_log\nfrom {T}.support import REPO_ROOT\nfrom {T} import support\n"
    root = _tree(tmp_path, {"tests/bench/loop/test_run.py": source, "tests/bench/loop/test_fine.py": fine})
    problems = imports_of_test_modules(root)
    assert f"tests/bench/loop/test_run.py: imports {imported}" in problems
    assert not [p for p in problems if p.startswith("tests/bench/loop/test_fine.py")], problems
