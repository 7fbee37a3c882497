"""``grfbench qpbenchmark``: this project's force QPs benchmarked by qpbenchmark itself, one result directory.

The command exports the QP enforcer's own closed-loop problems (:mod:`bench.runs.export_qp`, every
``--every``-th walking step), runs qpbenchmark on them unmodified and in-process (``qpbenchmark.run`` over a
``ParquetTestSet`` of the file, every installed solver qpbenchmark knows, its four settings ``default``,
``high_accuracy``, ``low_accuracy``, ``mid_accuracy``), writes qpbenchmark's own ``results.csv`` and report
(``<scenario>.md``, ``qpbenchmark.Report``) and this project's ``solvers.csv`` / ``report.md``: per solver and
settings the success rate (qpbenchmark's rule: found, primal and dual residuals and duality gap below the settings'
tolerances), qpbenchmark's shifted-geometric-mean runtime factor (shift 10, relative to the best solver), the
absolute shifted geometric mean and median of its runtimes [us], and next to them this project's own figures for
the same problems: the steps' observations replayed through this project's backend of that solver
(:data:`PROJECT_BACKENDS`), the solver-internal time the backend reports and the whole ``command`` call [us].

Everything is staged and swapped in at the end (:func:`bench.store.atomic.atomic_directory`): an error or an
interrupt leaves the previous directory. docs/qpbenchmark.md.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pandas as pd

from bench.loop.enforcers import parse_enforcers, spec_for
from bench.runs import export_qp
from bench.runs.compare import enforcers_metadata, load_scenario_with_sets, scenario_name, scenario_text
from bench.store.atomic import atomic_directory, atomic_write_bytes, atomic_write_text
from bench.store.metadata import collect_metadata
from plant.exceptions import InputError

DEFAULT_EVERY = 200
"""Export every 200th walking step without ``--every``: the time budget of a few minutes.

``slippery`` walks 50,000 control steps. qpbenchmark makes 28 calls per problem (7 solvers x 4 settings): measured
on this 2-core machine under load (load average about 5, another test run beside it), every 100th step (500
problems, 14,000 calls) took 5 min 7 s in qpbenchmark, 22 ms a call (its qpsolvers call, the residual and
duality-gap checks, the bookkeeping; clarabel, highs and osqp take 2-6 ms of it), 7 min 20 s for the whole command.
Every 200th step halves the calls (250 problems, 7,000): measured at load average 4.7 without the test run, 31 s in
qpbenchmark (4.4 ms a call) and 2 min 14 s for the whole command (the compile check, the 55,000-row closed loop, the
replay of eight backends: 17 s, clarabel and highs through qpsolvers at 1-1.3 ms a call). Every step would be 1.4 M
calls, 2 to 8 hours by the two measurements. Every
200th step is every 20 ms, 12-13 samples per 0.25 s trot phase: the set still covers every part of the gait, both
friction-bound and free steps."""

TEST_SET_SUFFIX = ".parquet"
RESULTS_FILE = "results.csv"
"""qpbenchmark's results (``qpbenchmark.Results.write``): one row per problem, solver and settings."""
SUMMARY_FILE = "solvers.csv"
REPORT_FILE = "report.md"
AUTHOR = "grfbench"
"""The author field of qpbenchmark's report."""

RUNTIME_SHIFT_US = 10.0
"""Shift of the absolute shifted geometric mean of runtimes [us] (qpbenchmark's ``sh = 10``, in the unit the
problems' microsecond runtimes need; qpbenchmark's own factor uses ``sh = 10`` on seconds-scale ratios)."""

PROJECT_BACKENDS = {
    "osqp": "qp",
    "daqp": "qp:daqp_direct",
    "quadprog": "qp:quadprog_direct",
    "clarabel": "qp:clarabel",
    "highs": "qp:highs",
    "piqp": "qp:piqp",
    "proxqp": "qp:proxqp",
}
"""qpbenchmark solver -> this project's QP backend of it: the direct APIs where the project has one (OSQP set up
once per run, DAQP and quadprog called without the qpsolvers wrapper), else the qpsolvers backend (its time is
qpsolvers' call, no solver-internal figure). ``qp:gi_numba`` (no qpbenchmark counterpart) is added as its own row."""

REPLAY_PASSES = 2
"""Passes of the replay over the exported observations; the last is kept (the first compiles and warms up)."""


def _import_qpbenchmark():
    """qpbenchmark, or a one-line :class:`InputError` saying how to install it."""
    try:
        import qpbenchmark
    except ImportError:
        raise InputError("qpbenchmark", "not installed", "the optional extra: pip install 'grfbench[qpbench]' "
                         "(qpbenchmark with proxsuite, piqp, highspy)") from None
    return qpbenchmark


def make_test_set(path: Path, title: str, description: str):
    """A ``qpbenchmark.ParquetTestSet`` of the file ``path`` (its abstract title, description and sparse_only set)."""
    qpbenchmark = _import_qpbenchmark()

    class GrfbenchTestSet(qpbenchmark.ParquetTestSet):
        """The exported force QPs (dense: every installed solver qpbenchmark knows)."""

        sparse_only = False

        @property
        def title(self) -> str:
            return title

        @property
        def description(self) -> str:
            return description

    return GrfbenchTestSet(path)


def run_qpbenchmark(test_set_path: Path, out_dir: Path, name: str, description: str):
    """qpbenchmark on the test set file: its ``results.csv`` and ``<name>.md`` report into ``out_dir``."""
    qpbenchmark = _import_qpbenchmark()
    test_set = make_test_set(test_set_path, f"grfbench {name}", description)
    results = qpbenchmark.Results(str(out_dir / RESULTS_FILE), test_set)
    qpbenchmark.run(test_set, results)
    qpbenchmark.Report(AUTHOR, results).write(str(out_dir / f"{name}.md"))
    return test_set, results


def shifted_geometric_mean(values: np.ndarray, shift: float) -> float:
    """``exp(mean(log(v + sh))) - sh`` (qpbenchmark's ``shgeom``); NaN for no values."""
    if values.size == 0:
        return math.nan
    return float(np.exp(np.mean(np.log(values + shift))) - shift)


def solver_rows(test_set, results) -> list[dict[str, Any]]:
    """One row per solver and settings from qpbenchmark's results (the module docstring's columns)."""
    df = results.df.fillna(value=np.nan)
    factors = results.build_shgeom_df(metric="runtime", shift=10.0, not_found_values={
        s: tol.runtime for s, tol in test_set.tolerances.items()})
    rows = []
    for (solver, settings), group in df.groupby(["solver", "settings"]):
        tol = test_set.tolerances[settings]
        ok = (group["found"].astype(bool) & (group["primal_residual"] < tol.primal)
              & (group["dual_residual"] < tol.dual) & (group["duality_gap"] < tol.gap))
        runtime_us = np.where(group["found"].astype(bool), group["runtime"].to_numpy(float), tol.runtime) * 1e6
        rows.append({
            "solver": solver, "settings": settings, "problems": len(group),
            "success_rate_pct": 100.0 * float(ok.mean()),
            "shgeom_runtime_factor": float(factors.at[solver, settings]),
            "shgeom_runtime_us": shifted_geometric_mean(runtime_us, RUNTIME_SHIFT_US),
            "median_runtime_us": float(np.median(group["runtime"].to_numpy(float)) * 1e6),
        })
    return rows


def replay_backend(label: str, observations: Sequence[Any]) -> dict[str, Any]:
    """This project's enforcer ``label`` over ``observations``: solved count, medians of the solver-internal time
    the backend reports and of the whole ``command`` call [us] (the last of :data:`REPLAY_PASSES`)."""
    enforcer = spec_for(label).make()
    internal, command_ns, solved = [], [], 0
    for _ in range(REPLAY_PASSES):
        enforcer.reset(observations[0])
        internal, command_ns, solved = [], [], 0
        perf = time.perf_counter_ns
        for obs in observations:
            start = perf()
            cmd = enforcer.command(obs)
            command_ns.append(perf() - start)
            internal.append(cmd.solver_time_us)
            solved += not cmd.fallback
    values = np.asarray(internal, dtype=float)
    return {"project_backend": label, "project_solved": solved,
            "project_solver_internal_median_us": float(np.median(values)) if np.isfinite(values).all() else math.nan,
            "project_command_median_us": float(np.median(command_ns)) / 1e3}


def project_rows(observations: Sequence[Any], solvers: Sequence[str]) -> dict[str, dict[str, Any]]:
    """:func:`replay_backend` of every project backend of ``solvers`` (:data:`PROJECT_BACKENDS`) and ``gi_numba``."""
    import governors

    available = set(governors.solvers("qp"))
    labels = {s: PROJECT_BACKENDS[s] for s in solvers if s in PROJECT_BACKENDS}
    labels["(gi_numba)"] = "qp:gi_numba"
    return {s: replay_backend(label, observations) for s, label in labels.items()
            if label == "qp" or label.partition(":")[2] in available}


def summary_frame(test_set, results, observations: Sequence[Any]) -> pd.DataFrame:
    """The ``solvers.csv`` table: qpbenchmark's figures per solver and settings, this project's next to them."""
    rows = solver_rows(test_set, results)
    project = project_rows(observations, sorted({r["solver"] for r in rows}))
    for row in rows:
        row.update(project.get(row["solver"], {"project_backend": ""}))
    if "(gi_numba)" in project:
        rows.append({"solver": "(gi_numba)", "settings": "project only", **project["(gi_numba)"]})
    return pd.DataFrame(rows)


def _fmt(value: Any, digits: int = 1) -> str:
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.{digits}f}"
    return str(value)


def report_text(summary: pd.DataFrame, name: str, n_problems: int, every: int, cpu: str, command: str) -> str:
    """``report.md``: what was benchmarked and the default / high-accuracy tables."""
    lines = [f"# qpbenchmark on the `{name}` force QPs", "",
             f"`{command}`", "",
             f"{n_problems} problems: the QP enforcer's own problems at every {every}th walking control step of its "
             f"closed loop on `{name}` (6 variables: the stance GRF [N]; 8 friction-pyramid rows, 3 TIP "
             "distribution equalities, normal-force bounds), run through qpbenchmark unmodified. CPU: "
             f"{cpu}. qpbenchmark's own report: `{name}.md`, its results: `{RESULTS_FILE}`.", "",
             "Runtime: qpbenchmark's timed `qpsolvers.solve_problem` call; factor: its shifted geometric mean "
             "relative to the best solver (shift 10); absolute shgeom: shift 10 us, a failure counted at the time "
             "limit. Project: the same steps' observations replayed through this project's backend of that solver "
             "(the solver-internal time it reports, and the whole enforcer call).", ""]
    for settings in ("default", "high_accuracy"):
        part = summary[summary["settings"].isin([settings, "project only"])]
        lines += [f"## {settings}", "",
                  "| solver | success [%] | shgeom factor | shgeom [us] | median [us] | project backend | "
                  "project solver-internal median [us] | project call median [us] |",
                  "|---|---:|---:|---:|---:|---|---:|---:|"]
        for _, r in part.iterrows():
            lines.append(f"| {r['solver']} | {_fmt(r.get('success_rate_pct'))} | "
                         f"{_fmt(r.get('shgeom_runtime_factor'), 2)} | {_fmt(r.get('shgeom_runtime_us'))} | "
                         f"{_fmt(r.get('median_runtime_us'))} | {r.get('project_backend', '') or '-'} | "
                         f"{_fmt(r.get('project_solver_internal_median_us'))} | "
                         f"{_fmt(r.get('project_command_median_us'))} |")
        lines.append("")
    return "\n".join(lines)


def benchmark(*, scenario_arg: str, sets: Sequence[str], enforcer: str, option_args: Sequence[str],
              every: int | None, max_problems: int | None, out: str | Path, command: str) -> str:
    """``grfbench qpbenchmark``: export, qpbenchmark, this project's summary, all into ``out`` (the module docstring);
    returns the line to print. ``every`` None is :data:`DEFAULT_EVERY`."""
    _import_qpbenchmark()
    every = DEFAULT_EVERY if every is None else export_qp.check_count("--every", every)
    if enforcer.partition(":")[0] != "qp":
        raise InputError("--enforcer", enforcer, "qp or qp:SOLVER (the force QP; export the MPC's with export-qp)")
    scenario, overrides = load_scenario_with_sets(scenario_arg, sets)
    spec = parse_enforcers(enforcer, option_args, field="--enforcer")[0]
    with atomic_directory(out) as stage:
        outcome, name = export_qp.export_problems(scenario_arg, sets, enforcer, option_args, every, max_problems,
                                                  keep_observations=True)
        if not outcome.problems:
            raise InputError("--every", every, "a run with at least one solved step to export")
        test_set_path = stage / f"{name}{TEST_SET_SUFFIX}"
        atomic_write_bytes(test_set_path, export_qp.parquet_bytes(outcome.problems))
        description = (f"The QP enforcer's ({spec.label}) force-distribution problems at every {every}th walking "
                       f"control step of its closed loop on the grfbench scenario {name}")
        test_set, results = run_qpbenchmark(test_set_path, stage, name, description)
        summary = summary_frame(test_set, results, [p.observation for p in outcome.problems])
        atomic_write_text(stage / SUMMARY_FILE, summary.to_csv(index=False))
        meta = collect_metadata(scenario_name=scenario_name(scenario, scenario_arg),
                                scenario_text=scenario_text(scenario),
                                extra={"kind": "qpbenchmark", "command": command, "overrides": overrides,
                                       "enforcers": definition_enforcers(spec, every, max_problems),
                                       "problems": len(outcome.problems), "qpbenchmark": _versions()})
        atomic_write_text(stage / REPORT_FILE, report_text(summary, name, len(outcome.problems), every, meta["cpu"],
                                                           command) + "\n")
        from bench.store.atomic import atomic_write_json

        atomic_write_json(stage / "metadata.json", meta)
    return f"wrote {out}: {len(outcome.problems)} problems of {name} benchmarked by qpbenchmark ({SUMMARY_FILE})"


def definition_enforcers(spec, every: int, max_problems: int | None) -> dict[str, Any]:
    """The ``enforcers`` the fingerprint hashes: the exporting enforcer and, as one more entry, the export's
    ``every`` and ``max_problems`` (so that another sampling makes the result stale)."""
    return {**enforcers_metadata([spec]), "(export)": {"every": int(every), "max_problems": max_problems}}


def _versions() -> dict[str, str]:
    """qpbenchmark's and its solvers' versions."""
    from importlib import metadata

    out = {}
    for package in ("qpbenchmark", "qpsolvers", "osqp", "daqp", "quadprog", "clarabel", "highspy", "piqp",
                    "proxsuite"):
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "not installed"
    return out
