"""``grfbench export-qp``: the QP and MPC enforcers' own closed-loop problems, read back by qpbenchmark's own
``ParquetTestSet`` and solved by two qpsolvers backends to the enforcer's solution (1e-6)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import governors
from bench.cli import main as cli
from bench.runs import export_qp

qpbenchmark = pytest.importorskip("qpbenchmark")
qpsolvers = pytest.importorskip("qpsolvers")

MATCH = 1e-6
"""Largest difference [N for the QP, m/s^2 for the MPC] between qpsolvers' solution and the enforcer's."""


class ExportedSet(qpbenchmark.ParquetTestSet):
    """The smallest concrete ParquetTestSet (qpbenchmark's is abstract in its title, description, sparse_only)."""

    description = "grfbench export-qp test"
    sparse_only = False
    title = "grfbench export-qp test"


def _export(tmp_path, enforcer: str, every: int = 20, max_problems: int = 3):
    outcome, name = export_qp.export_problems("short", (), enforcer, (), every, max_problems)
    path = export_qp.write_test_set(outcome.problems, tmp_path / "set.parquet")
    return outcome, name, path


def _solve_each_with(path, solutions: dict[str, np.ndarray], solvers: tuple[str, ...]) -> int:
    """Solve every problem qpbenchmark reads from ``path`` with each solver; returns the number of problems."""
    count = 0
    for problem in ExportedSet(path):
        for solver in solvers:
            sol = qpsolvers.solve_problem(problem, solver=solver)
            assert sol.found, (problem.name, solver)
            assert np.max(np.abs(sol.x - solutions[problem.name])) < MATCH, (problem.name, solver)
        count += 1
    return count


def test_qp_problems_read_back_by_qpbenchmark_match_the_enforcers_forces(tmp_path):
    outcome, name, path = _export(tmp_path, "qp")
    assert name == "short" and len(outcome.problems) == 3
    assert [p.name for p in outcome.problems] == [f"short-qp-step{row:06d}" for row in (2500, 2520, 2540)]
    solutions = {p.name: p.solution for p in outcome.problems}
    assert _solve_each_with(path, solutions, ("quadprog", "clarabel")) == 3


def test_the_file_has_qpbenchmarks_layout(tmp_path):
    outcome, _, path = _export(tmp_path, "qp", max_problems=2)
    frame = pd.read_parquet(path, engine="pyarrow")
    assert list(frame.columns) == list(export_qp.COLUMNS)
    row, first = frame.iloc[0], outcome.problems[0].problem
    for key, part in zip(export_qp.COLUMNS[:-1], first.arrays()):
        assert row[key].dtype == np.float64 and np.array_equal(row[key], part.reshape(-1)), key  # row-major
    read_back = next(iter(ExportedSet(path)))
    assert read_back.P.shape == (6, 6) and read_back.G.shape == (8, 6) and read_back.A.shape == (3, 6)


def test_soft_distribution_rows_are_exported_without_equalities(tmp_path):
    outcome, _ = export_qp.export_problems("short", (), "qp:quadprog", ("qp.soft_distribution=true",), 20, 2)
    path = export_qp.write_test_set(outcome.problems, tmp_path / "soft.parquet")
    frame = pd.read_parquet(path, engine="pyarrow")
    assert frame["A"].isna().all() and frame["b"].isna().all()
    problem = next(iter(ExportedSet(path)))
    assert problem.A is None and problem.b is None
    sol = qpsolvers.solve_problem(problem, solver="clarabel")
    assert np.max(np.abs(sol.x - outcome.problems[0].solution)) < MATCH


def test_the_qpsolvers_backends_solve_the_exported_problem():
    """The same code path: a qp:quadprog run's forces are the exported problem's solution to 1e-9 N."""
    outcome, _ = export_qp.export_problems("short", (), "qp:quadprog", (), 20, 2)
    for item in outcome.problems:
        sol = qpsolvers.solve_problem(qpsolvers.Problem(*item.problem.arrays()), solver="quadprog")
        assert np.max(np.abs(sol.x - item.solution)) < 1e-9


@pytest.mark.skipif("mpc" not in governors.available() or "gi_numba" not in governors.solvers("mpc"),
                    reason="no MPC")
def test_mpc_condensed_problems_read_back_by_qpbenchmark_match_the_plan(tmp_path):
    outcome, _, path = _export(tmp_path, "mpc:gi_numba")
    assert [p.name for p in outcome.problems] == [f"short-mpc_gi_numba-step{row:06d}" for row in (2500, 2520, 2540)]
    frame = pd.read_parquet(path, engine="pyarrow")
    assert frame[["A", "b", "lb", "ub"]].isna().all().all()
    first = next(iter(ExportedSet(path)))
    assert first.P.shape == (30, 30) and first.G.shape == (100, 30)
    solutions = {p.name: p.solution for p in outcome.problems}
    assert _solve_each_with(path, solutions, ("quadprog", "clarabel")) == 3


@pytest.mark.skipif("mpc" not in governors.available() or "osqp" not in governors.solvers("mpc"), reason="no CasADi")
def test_the_casadi_mpc_exports_the_same_condensed_problem(tmp_path):
    """mpc (CasADi's OSQP, tolerances 1e-7) solves the exported problem: its plan matches quadprog's to 1e-4."""
    outcome, _ = export_qp.export_problems("short", (), "mpc", (), 20, 2)
    for item in outcome.problems:
        sol = qpsolvers.solve_problem(qpsolvers.Problem(*item.problem.arrays()), solver="quadprog")
        assert np.max(np.abs(sol.x - item.solution)) < 1e-4


def test_the_cli_writes_the_file(tmp_path, capsys):
    out = tmp_path / "cli.parquet"
    status = cli.main(["-q", "export-qp", "--scenario", "short", "--every", "10", "--max-problems", "2",
                       "--out", str(out)])
    assert status == 0
    assert "2 problems" in capsys.readouterr().out
    assert [p.name for p in ExportedSet(out)] == ["short-qp-step002500", "short-qp-step002510"]
