"""The first-run compile guard (issue 29): a workload of bench/timing/compile.py, run on an empty numba cache,
compiles within its budget in bench/timing/budgets.toml ([compile]); a failure prints the measured-vs-budget
table. ``import`` is in the default run (an eager signature would compile at every import); the closed-loop
workloads compile for minutes and are ``slow``."""

from __future__ import annotations

import pytest

from bench.timing import budgets as budget_file
from bench.timing import compile_workloads as workloads
from bench.timing.compile import measure
from bench.timing.compile_table import command_row
from plant.exceptions import InputError


@pytest.mark.parametrize("name", ["import", pytest.param("run:erg", marks=pytest.mark.slow)])
def test_first_run_compiles_within_its_budget(name, tmp_path):
    budgets = budget_file.load_budgets()
    (workload,) = workloads.select(workloads.default_workloads(), [name])
    (run,) = measure([workload], tmp_path, again=False, timeout_s=1800.0)
    row = command_row(run, None, workloads.project_packages())
    assert row.status == "ok", run.stderr_tail
    check = budget_file.check_compile(budgets, name, row.compile_cpu_s)
    if check.status != "ok":
        kernels = sorted((r for r in run.records if r.get("kind") == "compile"), key=lambda r: -r["self_cpu_s"])
        slowest = "\n".join(f"  {r['self_cpu_s']:6.1f} CPU s  {r['kernel']}" for r in kernels[:8])
        pytest.fail(budget_file.format_checks([check], "first-run compile budget") + "\nslowest compiles:\n" + slowest)


def test_compile_budgets_are_read_and_checked(tmp_path):
    budgets = budget_file.load_budgets()
    assert {"import", "run:erg"} <= set(budgets.compile_cpu_s)
    known = {w.name for w in workloads.default_workloads()}
    assert set(budgets.compile_cpu_s) <= known  # every budget names a workload that exists
    assert budget_file.check_compile(budgets, "import", 0.0).status == "ok"
    assert budget_file.check_compile(budgets, "import", 1e6).status == "FAIL"  # the check can fail
    with pytest.raises(InputError, match="compile"):
        budget_file.check_compile(budgets, "no such workload", 1.0)
    bad = tmp_path / "budgets.toml"
    bad.write_text('[compile]\nimport = -1.0\n[fast]\n')
    with pytest.raises(InputError, match="compile.import"):
        budget_file.load_budgets(bad)
