"""``grfbench export-qp``: the QPs an enforcer solves in its own closed loop, as a qpbenchmark test set.

The closed loop of the scenario is run with the enforcer whose problems are exported (``qp`` by default: the problems
are those the QP enforcer meets on the trajectory it makes itself), and at every ``every``-th walking control step
the enforcer's own hook (:meth:`governors.qp.QpEnforcer.qp_problem`, :meth:`governors.mpc.MpcEnforcer.qp_problem`:
the rows its backends solve from) gives the step's problem as dense matrices. They are written as a Parquet file
that ``qpbenchmark.ParquetTestSet`` reads (docs/qpbenchmark.md), in the layout of qpbenchmark's own
``ProblemList.to_parquet``: one row per problem, columns ``P, q, G, h, A, b, lb, ub, name``, each matrix a float64
list flattened row-major (qpbenchmark reshapes ``P``, ``G``, ``A`` to ``(size / n, n)`` with ``n = len(q)``), an absent
part (``A, b`` of the soft QP, ``A, b, lb, ub`` of the MPC) a null; ``name`` is
``<scenario>-<enforcer>-step<row>`` (the control row of the run, ``:`` of ``qp:daqp`` written ``_``).

Only steps that the enforcer solved are exported (no fallback, no held MPC plan), so every problem has the
enforcer's own solution next to it (:attr:`ExportedProblem.solution`), which the tests compare with qpsolvers'.
The file is written atomically (:func:`bench.store.atomic.atomic_write_bytes`): an error or an interrupt leaves the
previous file, or none.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from bench.loop.commands import command_check
from bench.loop.enforcers import parse_enforcers
from bench.loop.plan import plan_run
from bench.loop.run import drive
from bench.runs.compare import load_scenario_with_sets, scenario_name
from bench.store.atomic import atomic_write_bytes
from governors.dense_qp import DenseQp
from plant.exceptions import InputError

COLUMNS = ("P", "q", "G", "h", "A", "b", "lb", "ub", "name")
"""The columns of a qpbenchmark Parquet test set, in its order (``qpbenchmark.problem_list.ProblemList.KEYS``)."""

EXPORTABLE = ("qp", "mpc")
"""The enforcers with a QP to export (their ``qp_problem`` hook)."""

DEFAULT_ENFORCER = "qp"
"""The enforcer whose closed loop and problems are exported without ``--enforcer``."""

MAX_EXPORT_BYTES = 2 * 1024**3
"""Largest test set [bytes of float64 matrices] held in memory before the write.

The set is built in memory (the problems, then pandas' frame and the Parquet buffer: about three copies at the
peak), so 2 GiB of matrices is a peak of about 6 GiB, a quarter of this machine's 23 GiB and within any 8 GiB one.
A QP of the default problem is 131 floats (1.0 kB; the 45,000 walking steps of ``slippery`` are 47 MB), the MPC's
condensed QP at ``N = 10`` 4,030 (32 kB; all of ``slippery``: 1.5 GB); at ``horizon = 200`` 1.56 M (12.5 MB) per
problem, so its every step would need half a terabyte. The projection is made at the first exported problem, before the
run goes on."""


@dataclass(frozen=True)
class ExportedProblem:
    """One exported step: its name, its QP, and the enforcer's solution of it.

    Attributes
    ----------
    name : str
        ``<scenario>-<enforcer>-step<row>``.
    row : int
        The run's control row.
    problem : DenseQp
        The QP as the enforcer's backends receive it.
    solution : ndarray (n,)
        The enforcer's solution: the stacked GRF [N] (surface frame on a slope) for ``qp``, the plan's inputs
        ``a_0..a_{N-1}`` [m/s^2] for ``mpc``.
    """

    name: str
    row: int
    problem: DenseQp
    solution: np.ndarray
    observation: Any = None
    """The step's observation (kept on request: ``grfbench qpbenchmark`` replays them through this project's own
    backends)."""


@dataclass
class ExportOutcome:
    """What :func:`export_problems` recorded.

    Attributes
    ----------
    problems : list of ExportedProblem
    rows_run : int
        Control rows the loop ran (fewer than the scenario's when ``max_problems`` stopped it early).
    fell : bool
        The run fell (the problems up to the fall are kept).
    skipped : int
        Due steps not exported because the enforcer fell back (or held its plan) there.
    """

    problems: list[ExportedProblem] = field(default_factory=list)
    rows_run: int = 0
    fell: bool = False
    skipped: int = 0


class _Enough(Exception):
    """Raised by the recorder when ``max_problems`` are recorded: ends the loop early."""


class ProblemRecorder:
    """Wraps an enforcer in the closed loop: passes every call through, records every ``every``-th step's QP.

    Parameters
    ----------
    enforcer : QpEnforcer or MpcEnforcer
        The enforcer that drives the loop.
    kind : str
        ``"qp"`` or ``"mpc"``.
    prefix : str
        The problems' name prefix, ``<scenario>-<enforcer>``.
    first_row : int
        The run's first walking row (the enforcer's first call).
    every, max_problems : int
        Export every this many walking steps, at most this many problems.
    expected_problems : int
        How many problems the run would give (for the memory projection, :data:`MAX_EXPORT_BYTES`).
    keep_observations : bool
        Keep each exported step's observation (:attr:`ExportedProblem.observation`).
    """

    def __init__(self, enforcer: Any, kind: str, prefix: str, first_row: int, every: int, max_problems: int,
                 expected_problems: int, keep_observations: bool = False) -> None:
        self.enforcer = enforcer
        self.name = getattr(enforcer, "name", kind)
        self.kind = kind
        self.prefix = prefix
        self.first_row = first_row
        self.every = every
        self.max_problems = max_problems
        self.expected_problems = expected_problems
        self.keep_observations = keep_observations
        self.outcome = ExportOutcome()
        self._calls = 0

    def reset(self, obs) -> None:
        self.enforcer.reset(obs)

    def command(self, obs):
        cmd = self.enforcer.command(obs)
        walk_step = self._calls
        self._calls += 1
        if walk_step % self.every == 0:
            self._record(obs, cmd, self.first_row + walk_step)
        return cmd

    def _record(self, obs, cmd, row: int) -> None:
        """Keep this step's problem with the enforcer's solution (if it solved it)."""
        solution = self._solution(cmd)
        problem = None if solution is None else self.enforcer.qp_problem(obs)
        if problem is None:
            self.outcome.skipped += 1
            return
        problems = self.outcome.problems
        if not problems:
            check_projected_size(problem, self.expected_problems)
        problems.append(ExportedProblem(f"{self.prefix}-step{row:06d}", row, problem, solution,
                                        obs if self.keep_observations else None))
        if len(problems) >= self.max_problems:
            raise _Enough()

    def _solution(self, cmd) -> np.ndarray | None:
        """The enforcer's solution of this step in the exported variables, None if it did not solve one."""
        if cmd.fallback or cmd.status == "held":
            return None
        if self.kind == "mpc":
            plan = self.enforcer.plan
            return None if plan is None else plan.reshape(-1)
        if cmd.grf is None:
            return None
        frame = self.enforcer.backend.frame  # the solver's variables: the surface frame on a slope
        return np.concatenate((frame @ cmd.grf[0], frame @ cmd.grf[1]))


def problem_floats(problem: DenseQp) -> int:
    """The float64 entries of ``problem``'s matrices and vectors."""
    return sum(int(np.size(part)) for part in problem.arrays() if part is not None)


def check_projected_size(problem: DenseQp, expected_problems: int) -> None:
    """Refuse a set whose matrices would pass :data:`MAX_EXPORT_BYTES` (``expected_problems`` like ``problem``).

    Raises
    ------
    InputError
        Naming ``--max-problems``, the projected size and what would fit.
    """
    per_problem = 8 * problem_floats(problem)
    if per_problem * expected_problems <= MAX_EXPORT_BYTES:
        return
    fits = max(MAX_EXPORT_BYTES // per_problem, 1)
    raise InputError("--max-problems", expected_problems,
                     f"at most {fits} problems of {per_problem / 1e3:.1f} kB each (MAX_EXPORT_BYTES = "
                     f"{MAX_EXPORT_BYTES / 2**30:.0f} GiB in memory before the write; "
                     f"{expected_problems} would be {per_problem * expected_problems / 2**30:.1f} GiB): "
                     "a larger --every or a smaller --max-problems")


def check_count(field_name: str, value: Any) -> int:
    """``value`` as an integer >= 1, else an :class:`~plant.exceptions.InputError` naming ``field_name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(field_name, value, "an integer >= 1")
    return int(value)


def check_out_file(out: str | Path) -> Path:
    """``--out``: a ``.parquet`` file name in an existing, writable directory, not a directory itself."""
    path = Path(out)
    if path.suffix != ".parquet":
        raise InputError("--out", str(out), "a file name ending in .parquet")
    if path.is_dir():
        raise InputError("--out", str(out), "a file name (it is a directory)")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("--out", str(out), f"a file in an existing directory ({str(parent)!r} does not exist)")
    return path


def build_enforcer(label: str, option_args: Sequence[str]) -> tuple[Any, str]:
    """The enforcer of ``--enforcer`` (``qp``, ``qp:SOLVER``, ``mpc``, ``mpc:SOLVER``) with its ``--option``s."""
    name = label.partition(":")[0] if isinstance(label, str) else label
    if name not in EXPORTABLE:
        raise InputError("--enforcer", label, "qp, qp:SOLVER, mpc or mpc:SOLVER (the enforcers that solve a QP)")
    spec = parse_enforcers(label, option_args, field="--enforcer")[0]
    enforcer = spec.make()
    if name == "qp":
        from governors.qp.backends import RowsBackend

        if not isinstance(enforcer.backend, RowsBackend):
            raise InputError("--enforcer", label, "a qp backend of the 6-variable problem (any but gi_numba, which "
                             "solves it in 3 net-force variables)")
    return enforcer, spec.label


def export_problems(scenario_arg: str, sets: Sequence[str] = (), enforcer: str = DEFAULT_ENFORCER,
                    option_args: Sequence[str] = (), every: int = 1,
                    max_problems: int | None = None, keep_observations: bool = False
                    ) -> tuple[ExportOutcome, str]:
    """Run the closed loop of ``scenario_arg`` with ``enforcer`` and record its QPs (the module docstring).

    Parameters
    ----------
    scenario_arg : str
        A scenario name or TOML path.
    sets : sequence of str
        ``--set KEY=VALUE`` overrides.
    enforcer : str
        ``qp``, ``qp:SOLVER``, ``mpc`` or ``mpc:SOLVER``.
    option_args : sequence of str
        ``--option ENFORCER.KEY=VALUE``.
    every : int
        Export every this many walking control steps (>= 1).
    max_problems : int or None
        At most this many problems (>= 1; None: every due step); the loop stops when they are recorded.
    keep_observations : bool
        Keep each exported step's observation.

    Returns
    -------
    (ExportOutcome, str)
        The problems and the scenario's name.

    Raises
    ------
    InputError
        On a bad argument, or a set too large for memory (:data:`MAX_EXPORT_BYTES`).
    """
    every = check_count("--every", every)
    max_problems = math.inf if max_problems is None else check_count("--max-problems", max_problems)
    scenario, _ = load_scenario_with_sets(scenario_arg, sets)
    enf, label = build_enforcer(enforcer, option_args)
    plan = plan_run(scenario)
    walking = plan.rows.n_rows - plan.rows.stand_rows
    expected = int(min(max_problems, -(-walking // every)))
    name = scenario_name(scenario, str(scenario_arg))
    recorder = ProblemRecorder(enf, label.partition(":")[0], f"{name}-{label.replace(':', '_')}",
                               plan.rows.stand_rows, every, max_problems, expected, keep_observations)
    try:
        loop = drive(plan, recorder, False, command_check(enf, label))
        recorder.outcome.rows_run, recorder.outcome.fell = loop.n_rows, loop.fell
    except _Enough:
        recorder.outcome.rows_run = recorder.first_row + recorder._calls
    return recorder.outcome, name


def parquet_bytes(problems: Sequence[ExportedProblem]) -> bytes:
    """The test set as Parquet bytes in qpbenchmark's layout (``ProblemList.to_parquet``; the module docstring)."""
    import pandas as pd

    data: dict[str, list] = {key: [] for key in COLUMNS}
    for item in problems:
        for key, part in zip(COLUMNS[:-1], item.problem.arrays()):
            data[key].append(None if part is None else np.ascontiguousarray(part, dtype=np.float64).reshape(-1))
        data["name"].append(item.name)
    buffer = io.BytesIO()
    pd.DataFrame(data, columns=list(COLUMNS)).to_parquet(buffer, engine="pyarrow", index=False)
    return buffer.getvalue()


def write_test_set(problems: Sequence[ExportedProblem], out: str | Path) -> Path:
    """Write ``problems`` to ``out`` atomically (never half-written); returns the path."""
    path = check_out_file(out)
    if not problems:
        raise InputError("--every", "(no problem)", "a run with at least one solved step to export")
    atomic_write_bytes(path, parquet_bytes(problems))
    return path


def describe(outcome: ExportOutcome, path: Path, scenario: str) -> str:
    """The one line ``grfbench export-qp`` prints."""
    n = len(outcome.problems)
    sizes = sorted({(p.problem.n_variables, 0 if p.problem.G is None else p.problem.G.shape[0])
                    for p in outcome.problems})
    shape = ", ".join(f"{nv} variables x {m} inequality rows" for nv, m in sizes)
    fell = " (the run fell)" if outcome.fell else ""
    return (f"wrote {path}: {n} problems ({shape}) of {scenario}, {outcome.rows_run} control rows run{fell}, "
            f"{outcome.skipped} due steps skipped (fallback or held)")


def run_export(*, scenario_arg: str, sets: Sequence[str], enforcer: str, option_args: Sequence[str], every: int,
               max_problems: int | None, out: str | Path) -> str:
    """``grfbench export-qp``: check ``out``, record the problems (:func:`export_problems`), write them atomically
    (:func:`write_test_set`); returns the line to print."""
    check_out_file(out)
    outcome, name = export_problems(scenario_arg, sets, enforcer, option_args, every, max_problems)
    path = write_test_set(outcome.problems, out)
    return describe(outcome, path, name)
