"""The first-run compile measurement (bench/timing/compile*.py): on an empty cache it sees a known kernel compile,
with its callee nested and an eager signature at import; on the warm cache no compile; the checkout's own
``__pycache__`` untouched; the tables count each second once. A toy module of its own, in tmp_path."""

from __future__ import annotations

import math
import textwrap

import pytest

from bench.loop.enforcers import DEFAULT_COMPARISON
from bench.timing import compile as compile_tool
from bench.timing import compile_events as events
from bench.timing import compile_table as tables
from bench.timing import compile_workloads as workloads
from bench.timing.compile_workloads import Workload, WorkloadRun

TOY = textwrap.dedent('''
    from numba import njit


    @njit(cache=True)
    def add_one(x):
        return x + 1.0


    @njit(cache=True)
    def twice_plus_one(x):
        return 2.0 * add_one(x)


    @njit("float64(float64)", cache=True)
    def eager_triple(x):
        return 3.0 * x
''')


@pytest.fixture(scope="module")
def toy_runs(tmp_path_factory):
    """Both runs of a workload that imports the toy module and calls ``twice_plus_one`` once."""
    base = tmp_path_factory.mktemp("compile")
    (base / "src").mkdir()
    (base / "src" / "toy_kernels.py").write_text(TOY)
    script = (f"import sys; sys.path.insert(0, {str(base / 'src')!r}); "
              "import toy_kernels; toy_kernels.twice_plus_one(1.0)")
    toy = Workload("toy", ("-c", script), "the toy module")
    runs = compile_tool.measure([toy], base / "scratch", timeout_s=600)
    return base, runs


def _compiles(run: WorkloadRun) -> dict[str, dict]:
    return {r["kernel"]: r for r in run.records if r["kind"] == "compile"}


def test_empty_cache_compiles_the_kernel_its_callee_and_the_eager_signature(toy_runs):
    _, (first, _) = toy_runs
    assert first.ok, first.stderr_tail
    compiles = _compiles(first)
    outer, inner, eager = (compiles[f"toy_kernels.{n}"] for n in ("twice_plus_one", "add_one", "eager_triple"))
    assert inner["parent"] == outer["id"] and outer["parent"] == 0
    assert outer["cpu_s"] >= outer["self_cpu_s"] + inner["cpu_s"] - 1e-6  # self excludes the nested compile
    assert outer["wall_s"] > 0 and inner["self_wall_s"] > 0
    assert 0.0 < outer["llvm_cpu_s"] <= outer["self_cpu_s"] + 1e-6  # LLVM's part of its own compile
    assert eager["imported"] == "toy_kernels" and eager["signature_short"] == "(f8)"
    assert outer["imported"] == "" and outer["trigger"] == "__main__:<module>"
    assert {r["kind"] for r in first.records} >= {"process", "init", "load", "save"}


def test_warm_cache_compiles_nothing_and_loads_each_kernel(toy_runs):
    _, (_, again) = toy_runs
    assert again.ok, again.stderr_tail
    assert _compiles(again) == {}
    hits = {r["kernel"] for r in again.records if r["kind"] == "load" and r["hit"]}
    assert {"toy_kernels.twice_plus_one", "toy_kernels.eager_triple"} <= hits


def test_the_cache_lives_outside_the_measured_sources(toy_runs):
    base, _ = toy_runs
    assert not (base / "src" / "__pycache__").exists()  # neither numba's index files nor bytecode


def test_tables_count_each_second_once(toy_runs):
    _, runs = toy_runs
    (row,) = tables.command_rows(runs, packages=["toy_kernels"])
    compiles = [r for r in runs[0].records if r["kind"] == "compile"]
    assert row.compile_cpu_s == pytest.approx(sum(r["self_cpu_s"] for r in compiles))
    assert row.compile_cpu_s <= sum(r["cpu_s"] for r in compiles if r["parent"] == 0) + 1e-6
    assert row.again_compiles == 0 and row.kernels == 3 and row.import_cpu_s > 0
    kernels = {r.kernel: r for r in tables.kernel_rows(runs, packages=["toy_kernels"])}
    assert kernels["toy_kernels.eager_triple"].at_import == "toy_kernels"
    assert kernels["toy_kernels.twice_plus_one"].at_first_call and kernels["toy_kernels.add_one"].commands == "toy"
    report = compile_tool.report_text(runs, "a machine", ["toy_kernels"])
    assert "`toy_kernels.twice_plus_one`" in report and "No kernel compiled again" in report


def test_call_site_names_the_importing_module_and_the_caller():
    import sys

    def caller():
        return events.call_site(sys._getframe())

    imported, trigger = caller()
    assert imported == "" and trigger.endswith("caller")


def test_default_workloads_are_discovered():
    every = workloads.default_workloads()
    names = [w.name for w in every]
    assert {"import", "compare", "mujoco", "time-kernel", "robust-pool", "robust-dask", "tests-collect"} <= set(names)
    assert [w.name for w in every if not w.default] == ["tests"]
    assert [n for n in names if n.startswith("run:")] == [f"run:{label}" for label in DEFAULT_COMPARISON]
    modules = set(every[0].argv[2:])
    assert ({"governors.erg_fast", "plant.dynamics_fast", "bench.loop.run"} <= modules
            and "bench.__main__" not in modules)
    assert [w.name for w in workloads.select(every, ["run:*"])] == names[2:2 + len(DEFAULT_COMPARISON)]
    with pytest.raises(KeyError):
        workloads.select(every, ["nope"])


def test_needed_by_groups_the_runs():
    every = ["import", "compare", "run:a", "run:b"]
    assert tables.needed_by({"compare", "run:a", "run:b"}, every) == "compare, run:*"
    assert tables.needed_by({"run:a"}, every) == "run:a"
    assert tables.needed_by(set(every), every) == "all"


def test_short_types():
    import numba as nb

    assert events.short_type(nb.types.Array(nb.types.float64, 2, "C", readonly=True)) == "f8[:, :] C ro"
    assert events.short_type(nb.types.int64) == "i8"
    assert tables.markdown_table(("a",), [(math.nan,)]).endswith("| nan |")
