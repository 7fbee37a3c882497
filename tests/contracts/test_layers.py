"""The package layers (docs/design.md section 2), no import cycle, and nothing imports the command line.

Every import of every module (module level and inside functions, absolute and relative) is read with
``ast``:

* between packages: ``plant`` <- ``governors`` <- ``bench`` <- ``studies``; a lower layer never imports a higher
  one;
* inside ``bench``, the folders follow the data flow (:data:`BENCH_LAYERS`): a scenario, the closed loop, its log
  and metrics, the results store, the timing, the reports, the runs (compare, sweep, robust, kernel), the command
  grammar, reproduction, the command line; a module imports only modules of its own folder or of the folders
  before it;
* no module imports ``bench.cli.main`` (the command line sits on top: it imports the code that does the work,
  never the other way round); ``bench/__main__.py``, the ``python -m bench`` launcher, is the one exception;
* the module import graph of the packages has no cycle (no strongly connected component with more than one
  module, and no module importing itself).

An import names the most specific module it reaches: ``from bench import report`` in ``bench/runs/sweep.py`` is
``bench.report``, ``from bench import run`` (a function of ``bench/__init__.py``) is ``bench``; importing a
submodule is not counted as importing its package's ``__init__`` too (Python runs it, but the graph shows
what each module's code asks for).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.support import REPO_ROOT as ROOT

LAYERS = ("plant", "governors", "bench", "studies")
"""Lowest first: a package may import only the packages before it (and itself)."""

BENCH_LAYERS = ("bench.scenario", "bench.analysis", "bench.loop", "bench", "bench.store", "bench.timing",
                "bench.contract", "bench.report", "bench.runs", "bench.cli.arguments", "bench.repro", "bench.cli",
                "bench.__main__")
"""The folders of ``bench`` in data-flow order, lowest first: a module of one may import modules of the same folder
and of those before it. ``bench`` is the package's own ``__init__`` (``bench.run``, ``bench.load_scenario``): it sits
on the loop. ``bench.contract``, the enforcer contract any enforcer can be checked against, drives enforcers over
the observations ``bench.timing.replay`` makes. ``bench.cli.arguments``, the command grammar, sits below
``bench.repro`` (``reproduce`` parses the manifest's commands with it); the rest of ``bench.cli`` is the top."""

COMMAND_LINE = "bench.cli.main"
LAUNCHERS = ("bench.__main__",)
"""Modules that may import :data:`COMMAND_LINE`: only the ``python -m bench`` entry point."""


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


# ------------------------------------------------------------------ the module graph
def module_name(path: Path, root: Path) -> str:
    """Dotted module name of a file under ``root`` (``bench/report/__init__.py`` -> ``bench.report``)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_modules(root: Path, packages: tuple[str, ...] = LAYERS) -> dict[str, Path]:
    """Every module of ``packages`` under ``root``: dotted name -> file."""
    out = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            if "__pycache__" not in path.parts:
                out[module_name(path, root)] = path
    return out


def _resolve(target: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of ``target`` that is a project module (None: not the project's)."""
    parts = target.split(".")
    while parts:
        name = ".".join(parts)
        if name in modules:
            return name
        parts.pop()
    return None


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """Project modules the module ``name`` (file ``path``) imports, anywhere in its code."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), filename=str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            # ``from X import Y``: the module X.Y if Y is one, else X
            targets = [f"{base}.{alias.name}" for alias in node.names]
        for target in targets:
            resolved = _resolve(target, modules)
            if resolved is not None:
                found.add(resolved)
    return found


def import_graph(root: Path = ROOT, packages: tuple[str, ...] = LAYERS) -> dict[str, set[str]]:
    """module -> the project modules it imports."""
    modules = project_modules(root, packages)
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def strongly_connected_components(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm (iterative): every strongly connected component, each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                components.append(sorted(component))
    return components


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The components that are cycles: more than one module, or one module importing itself."""
    return [c for c in strongly_connected_components(graph) if len(c) > 1 or c[0] in graph.get(c[0], ())]


# ------------------------------------------------------------------ the tests
@pytest.mark.parametrize("package", LAYERS)
def test_no_package_imports_a_higher_layer(package):
    allowed = set(LAYERS[: LAYERS.index(package) + 1])
    offenders = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        bad = imported_packages(path, package) - allowed
        if bad:
            offenders[str(path.relative_to(ROOT))] = sorted(bad)
    assert not offenders, f"imports from a higher layer: {offenders}"


def bench_layer(module: str) -> int:
    """Index in :data:`BENCH_LAYERS` of the folder that holds ``module`` (the longest matching prefix)."""
    matches = [layer for layer in BENCH_LAYERS if module == layer or module.startswith(layer + ".")]
    if not matches:
        raise AssertionError(f"{module} is in no folder of BENCH_LAYERS: add its folder there and to docs/design.md")
    return BENCH_LAYERS.index(max(matches, key=len))


def bench_layer_offenders(graph: dict[str, set[str]]) -> dict[str, list[str]]:
    """module -> the ``bench`` modules it imports from a later folder of :data:`BENCH_LAYERS`."""
    offenders = {}
    for name, targets in graph.items():
        if name != "bench" and not name.startswith("bench."):
            continue
        bad = sorted(t for t in targets
                     if (t == "bench" or t.startswith("bench.")) and bench_layer(t) > bench_layer(name))
        if bad:
            offenders[name] = bad
    return offenders


def test_bench_folders_follow_the_data_flow():
    offenders = bench_layer_offenders(import_graph())
    assert not offenders, f"imports from a later folder of bench (BENCH_LAYERS): {offenders}"


def test_every_bench_module_is_in_a_folder_of_the_data_flow():
    for name in import_graph():
        if name == "bench" or name.startswith("bench."):
            bench_layer(name)


def test_the_folder_check_can_fail():
    graph = {"bench.loop.run": {"bench.store.summary", "bench.scenario"}, "bench.cli.arguments": {"bench.cli.main"},
             "bench.repro.reproduce": {"bench.cli.arguments"}}
    assert bench_layer_offenders(graph) == {"bench.loop.run": ["bench.store.summary"],
                                           "bench.cli.arguments": ["bench.cli.main"]}


def test_the_check_can_fail(tmp_path):
    module = tmp_path / "bad.py"
    module.write_text("def f():\n    from bench import harness\n    import governors.tip\n")
    assert imported_packages(module, "plant") == {"bench", "governors"}


def test_nothing_imports_the_command_line():
    graph = import_graph()
    assert COMMAND_LINE in graph
    importers = sorted(name for name, targets in graph.items() if COMMAND_LINE in targets and name not in LAUNCHERS)
    assert not importers, f"{COMMAND_LINE} is imported by {importers}: move what they need out of it"


def test_the_graph_sees_every_module_and_relative_imports():
    graph = import_graph()
    assert {"plant", "governors", "bench", "studies", "bench.loop.run", "bench.report.writer"} <= set(graph)
    assert "bench.scenario" in graph["bench.loop.run"] and "bench.report.figures" in graph["bench.report.writer"]


@pytest.mark.parametrize("package", LAYERS)
def test_no_import_cycle(package):
    graph = import_graph()  # the whole graph: a cycle through another package's modules counts too
    cycles = [c for c in import_cycles(graph) if any(m == package or m.startswith(package + ".") for m in c)]
    assert not cycles, f"import cycles: {cycles}"


def _tree(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_the_cycle_and_command_line_checks_can_fail(tmp_path):
    _tree(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "from . import b\n",
        "pkg/b.py": "def f():\n    from .c import g\n",  # inside a function: counted
        "pkg/c.py": "import pkg.a\n",
        "pkg/d.py": "from pkg import a\nfrom . import cli\n",
        "pkg/cli.py": "from .d import x\n",
        "pkg/e.py": "from . import e\n",
        "pkg/sub/__init__.py": "from .. import a\n",
        "pkg/sub/f.py": "from ..sub import g\nfrom . import f\n",
    })
    graph = import_graph(tmp_path, ("pkg",))
    assert graph["pkg.a"] == {"pkg.b"} and graph["pkg.b"] == {"pkg.c"} and graph["pkg.c"] == {"pkg.a"}
    assert graph["pkg.sub"] == {"pkg.a"} and graph["pkg.sub.f"] == {"pkg.sub", "pkg.sub.f"}
    assert sorted(import_cycles(graph)) == [["pkg.a", "pkg.b", "pkg.c"], ["pkg.cli", "pkg.d"], ["pkg.e"], ["pkg.sub.f"]]
    assert sorted(n for n, t in graph.items() if "pkg.cli" in t) == ["pkg.d"]
    del graph["pkg.c"]  # break one cycle: the rest stay
    assert ["pkg.a", "pkg.b", "pkg.c"] not in import_cycles(graph)
