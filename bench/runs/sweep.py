"""Parameter sweeps: every enforcer at every value of one scenario parameter, in a process pool, resumable.

Each case (enforcer, value) is one closed-loop run; its summary is written atomically to its own
file ``DIR/cases/<case>.json`` as soon as it finishes, with a fingerprint of everything that
defines it (scenario text, overrides, enforcer options, parameter and value, and the hash of the
fingerprinted sources, :func:`bench.store.fingerprint.sources_digest`, so a code change reruns it). A rerun skips every
case whose file exists with the same fingerprint, so an interrupted sweep resumes where it stopped
and a finished one costs nothing. A case that raised is recorded (status ``failed``) and is a
finished case too; delete its file to rerun it. When all cases are done the sweep table
``DIR/sweep.csv`` and the report (``report.md``, ``figures/sweep.png``) are (re)written. ``metadata.json``
is written at the start without its ``fingerprint`` and again with it once ``sweep.csv`` is complete, so
an interrupted sweep never checks as current (``grfbench reproduce --check``).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import pandas as pd

from bench.runs import progress as _progress
from bench.runs.executors import ProcessExecutor
from bench.runs.warm import WarmRun, warm_cache
from bench.scenario import SECTIONS
from bench.store.atomic import atomic_write_json, atomic_write_text, is_grfbench_output, output_lock
from bench.store.fingerprint import sources_digest
from bench.store.metadata import collect_metadata
from bench.store.summary import ResultsTable
from plant.exceptions import InputError, ScenarioError

CASES_DIR = "cases"
_GRID_HELP = "KEY=START:STOP:STEP (e.g. mu_s=0.1:0.6:0.05) or KEY=V1,V2,... with numbers"
_MAX_CASES_PER_PARAMETER = 1000


def parse_grid(text: str, field: str = "--grid") -> tuple[str, list[float]]:
    """Parse ``"mu_s=0.1:0.6:0.05"`` (inclusive of STOP within a 1e-9 step tolerance) or ``"mu_s=0.1,0.2"``.

    Raises
    ------
    InputError
        Naming ``field`` (``--grid``; ``--vary`` for ``grfbench robust``) for a malformed text, a non-positive step,
        STOP < START or a non-finite number.
    """
    key, sep, spec = str(text).partition("=")
    key, spec = key.strip(), spec.strip()
    if (not sep or not key or not spec
            or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*|\[\d+\])*", key)):
        raise InputError(field, text, _GRID_HELP)
    try:
        if ":" in spec:
            parts = spec.split(":")
            if len(parts) != 3:
                raise ValueError
            integers = all(re.fullmatch(r"[+-]?\d+", p.strip()) for p in parts)
            start, stop, step = (float(p) for p in parts)
            if not all(math.isfinite(v) for v in (start, stop, step)):
                raise ValueError
            if step <= 0 or stop < start:
                raise InputError(field, text, "START <= STOP and STEP > 0 in " + _GRID_HELP)
            count = int(math.floor((stop - start) / step + 1e-9)) + 1
            if count > _MAX_CASES_PER_PARAMETER:
                raise InputError(field, text, f"at most {_MAX_CASES_PER_PARAMETER} values")
            if integers:  # integer keys (run.n_steps, ...) stay integers
                values = [int(start) + k * int(step) for k in range(count)]
            else:
                values = [round(start + k * step, 12) for k in range(count)]
        else:
            values = [_grid_value(v) for v in spec.split(",")]
            if not values:
                raise ValueError
    except InputError:
        raise
    except ValueError:
        raise InputError(field, text, _GRID_HELP) from None
    if len(set(values)) != len(values):
        raise InputError(field, text, "distinct values")
    return key, values


def _grid_value(text: str) -> int | float | bool:
    """One value of ``KEY=V1,V2``: an integer (``3``), a boolean (``true``/``false``) or a finite float."""
    raw = text.strip()
    if raw.lower() in ("true", "false"):
        return raw.lower() == "true"
    if re.fullmatch(r"[+-]?\d+", raw):
        return int(raw)
    value = float(raw)
    if not math.isfinite(value):
        raise ValueError
    return value


_BELIEF_SECTION = "model"
"""The scenario section that holds beliefs, not truths (bench.scenario.events): a bare grid key never means it."""


def _scenario_keys() -> list[str]:
    """Every dotted key a scenario override accepts (:data:`bench.scenario.SECTIONS`)."""
    return [f"{s}.{k}" for s, keys in SECTIONS.items() for k in keys]


def resolve_grid(scenario: Any, grid: tuple[str, list[float]], field: str = "--grid") -> tuple[str, list[float]]:
    """Return the full dotted scenario key of a grid (``mu_s`` -> ``ground.mu_s``) after checking it applies.

    A key with a dot is used as given; a bare key must match the last part of exactly one scenario key, the
    keys of ``[model]`` (what the enforcers believe) aside when a true quantity has the same name: ``mu_s`` is
    ``ground.mu_s``, the model's is ``model.mu_s``.
    """
    key, values = grid
    candidates = [key]
    if "." not in key:
        names = _scenario_keys()
        matches = [n for n in names if n == key or n.endswith("." + key)]
        truth = [n for n in matches if not n.startswith(_BELIEF_SECTION + ".")]
        if len(matches) > 1 and len(truth) == 1:
            matches = truth
        if len(matches) > 1:
            raise InputError(field, key, f"an unambiguous key: one of {', '.join(matches)}")
        if matches:
            candidates = matches
    full = candidates[0]
    for value in values:  # every value now, before anything is written
        try:
            scenario.with_overrides({full: value})
        except ScenarioError as exc:
            if exc.allowed.startswith("a dotted key"):
                raise InputError(field, key, f"a scenario key ({' '.join(str(exc).split())})") from None
            raise InputError(field, f"{key}={value}",
                             f"values the scenario accepts ({' '.join(str(exc).split())})") from None
    return full, values


@dataclass(frozen=True)
class SweepCase:
    """One case: an enforcer at one value of the swept parameter."""

    case_id: str
    label: str
    name: str
    options: dict[str, Any]
    key: str
    value: float
    scenario: Any
    fingerprint: str
    path: str
    runner: Callable[..., Any] | None = None


@dataclass
class SweepSummary:
    """What a sweep did: cases run now, skipped (already done) and failed (in total)."""

    ran: int = 0
    skipped: int = 0
    failed: int = 0
    table: Any = field(default=None)


def case_id(label: str, key: str, value: float) -> str:
    """File-safe id of a case, e.g. ``erg__ground.mu_s=0.25``."""
    safe = re.sub(r"[^A-Za-z0-9_.=+-]", "_", f"{label}__{key}={value:.10g}")
    return safe


def _fingerprint(
    scenario_text: str, overrides: Mapping[str, Any], label: str, options: Mapping[str, Any], key: str, value: float,
    sources: str = ""
) -> str:
    blob = json.dumps(
        {"scenario": scenario_text, "overrides": dict(overrides), "label": label, "options": dict(options), "key": key,
         "value": value, "sources": sources},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _done(path: Path, fingerprint: str) -> bool:
    try:
        return json.loads(path.read_text()).get("fingerprint") == fingerprint
    except (OSError, ValueError):
        return False


def run_case(case: SweepCase) -> dict[str, Any]:
    """Run one case and write its file atomically (also in a worker process). Never raises for a failed run."""
    import time

    import governors

    record: dict[str, Any] = {
        "case": case.case_id,
        "enforcer": case.label,
        "key": case.key,
        "value": case.value,
        "fingerprint": case.fingerprint,
    }
    start = time.perf_counter()
    try:
        runner = case.runner
        if runner is None:
            from bench.loop.run import run as runner
        result = runner(case.scenario, governors.make(case.name, **case.options))
        record.update(status="ok", error="", summary=dict(result.summary),
                      wall_time_s=float(getattr(result, "wall_time_s", time.perf_counter() - start)))
    except Exception as exc:  # recorded; the other cases go on
        record.update(status="failed", error=f"{type(exc).__name__}: {exc}", summary={},
                      wall_time_s=time.perf_counter() - start)
    atomic_write_json(case.path, record)
    return record


def run_sweep(
    *,
    scenario_arg: str,
    overrides: Mapping[str, Any],
    key: str,
    values: Sequence[float],
    enforcers: Sequence[Any],
    out_dir: str | Path,
    jobs: int = 1,
    progress: bool = False,
    command: str = "",
    scenario: Any = None,
    runner: Callable[..., Any] | None = None,
    parameter_label: str | None = None,
    figures: bool = True,
) -> SweepSummary:
    """Run every (enforcer, value) case not already done, then write ``sweep.csv`` and the report.

    Parameters
    ----------
    scenario_arg : str
        The scenario as given (name or path), for the metadata.
    overrides : mapping
        ``--set`` overrides already applied to ``scenario``.
    key, values
        Full dotted scenario key and its values.
    enforcers : sequence of :class:`bench.loop.enforcers.EnforcerSpec`
        What to run at every value.
    out_dir : path
        Sweep directory (created; must be new, empty or a previous grfbench output).
    jobs : int
        Worker processes; 1 runs the cases in this process.
    scenario : Scenario
        The loaded scenario (with ``overrides``); each case applies ``{key: value}`` to it.
    runner : callable, optional
        ``runner(scenario, enforcer) -> Result``; default :func:`bench.run` (must be picklable for jobs > 1).
    parameter_label : str, optional
        Column name of the parameter in the table (default: the last part of ``key``).
    figures : bool
        Draw ``figures/sweep.png``.
    """

    if int(jobs) < 1:
        raise InputError("--jobs", jobs, "an integer >= 1")
    out = Path(out_dir)
    with output_lock(out):  # one writer at a time; leftovers of a killed run removed
        return _run_sweep_locked(out, scenario_arg=scenario_arg, overrides=overrides, key=key, values=values,
                                 enforcers=enforcers, jobs=jobs, progress=progress, command=command,
                                 scenario=scenario, runner=runner, parameter_label=parameter_label, figures=figures)


def _run_sweep_locked(out: Path, *, scenario_arg, overrides, key, values, enforcers, jobs, progress, command,
                      scenario, runner, parameter_label, figures) -> SweepSummary:
    from bench import report
    from bench.runs.compare import enforcers_metadata, scenario_mu_s, scenario_name, scenario_text

    if out.exists() and not is_grfbench_output(out):
        raise InputError("--out", str(out),
                         "a new directory, an empty one or a previous grfbench output (metadata.json)")
    text = scenario_text(scenario)
    label_col = parameter_label or key.rsplit(".", 1)[-1]
    cases = _cases(out / CASES_DIR, scenario, text, overrides, key, values, enforcers, runner)
    (out / CASES_DIR).mkdir(parents=True, exist_ok=True)  # only now: every case's scenario was built without error
    for derived in (report.SWEEP_CSV, "report.md", "summary.tex"):
        # the table and report describe the previous definition until every case of this one is done:
        # remove them first, so an interrupted rerun never leaves old results under the new metadata
        with contextlib.suppress(FileNotFoundError):
            (out / derived).unlink()
    todo = [c for c in cases if not _done(Path(c.path), c.fingerprint)]
    summary = SweepSummary(ran=len(todo), skipped=len(cases) - len(todo))
    metadata = collect_metadata(
        scenario_name=scenario_name(scenario, scenario_arg),
        scenario_text=text,
        extra={
            "kind": "sweep",
            "command": command,
            "overrides": dict(overrides),
            "sweep_key": key,
            "sweep_parameter": label_col,
            "sweep_values": list(values),
            "enforcers": enforcers_metadata(enforcers),
            "mu_s": scenario_mu_s(scenario),
            "jobs": int(jobs),
        },
    )
    # marks the directory as grfbench output from the start; fingerprinted only once sweep.csv is complete
    report.write_metadata(out, {k: v for k, v in metadata.items() if k != "fingerprint"})
    what = f"sweep {scenario_name(scenario, scenario_arg)}"
    jobs_text = f"{int(jobs)} job{'s' if int(jobs) != 1 else ''}"
    _progress.phase(f"{what}: {len(cases)} cases ({len(enforcers)} enforcers x {len(values)} values of {key}), "
                    f"{summary.skipped} already done, {len(todo)} to run on {jobs_text}")
    _run_cases(todo, int(jobs), progress)
    frame = _sweep_table(cases, label_col)
    summary.failed = int((frame["status"] != "ok").sum())
    summary.table = frame
    atomic_write_text(out / report.SWEEP_CSV, frame.to_csv(index=False))
    _progress.phase("report and figures ..." if figures else "report ...")
    report.write_report(out, summary=frame, logs={}, metadata=metadata, sweep=frame, sweep_parameter=label_col,
                        figures=figures)
    report.write_metadata(out, metadata)
    _progress.phase(f"report written to {out}")
    return summary


def _cases(cases_dir: Path, scenario: Any, text: str, overrides: Mapping[str, Any], key: str, values: Sequence[float],
           enforcers: Sequence[Any], runner: Callable[..., Any] | None) -> list[SweepCase]:
    """Every (value, enforcer) case of the sweep, each with its scenario (``{key: value}`` applied, so a bad value
    is refused here, before anything is written) and fingerprint."""
    sources = sources_digest()
    cases = []
    for value in values:
        case_scenario = scenario.with_overrides({key: value})
        for spec in enforcers:
            cid = case_id(spec.label, key, value)
            cases.append(
                SweepCase(
                    cid,
                    spec.label,
                    spec.name,
                    dict(spec.options),
                    key,
                    float(value),
                    case_scenario,
                    _fingerprint(text, overrides, spec.label, spec.options, key, float(value), sources),
                    str(cases_dir / f"{cid}.json"),
                    runner,
                )
            )
    return cases


def _run_cases(todo: Sequence[SweepCase], jobs: int, progress: bool) -> None:
    """Run ``todo`` here (one job, or one case) or in a pool of ``jobs`` workers, with a progress bar."""
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc="sweep cases", unit="case")
    try:
        if jobs == 1 or len(todo) <= 1:
            for k, case in enumerate(todo, 1):
                _say_case(run_case(case), k, len(todo))
                if bar:
                    bar.update(1)
        else:
            _run_pool(todo, jobs, bar)
    finally:
        if bar:
            bar.close()


def _say_case(record: Mapping[str, Any], k: int, n: int) -> None:
    """The phase line of the ``k``-th of ``n`` finished cases: ``case erg, mu_s = 0.3: 1.2 s, ok (3 of 12)``."""
    key = str(record.get("key", "")).rsplit(".", 1)[-1]
    _progress.phase(f"case {record.get('enforcer')}, {key} = {record.get('value')}: "
                    f"{float(record.get('wall_time_s') or 0.0):.1f} s, {record.get('status')} ({k} of {n})")


def _sweep_table(cases: Sequence[SweepCase], label_col: str) -> pd.DataFrame:
    """The table of every case from its stored record, sorted by the parameter (enforcers in the given order)."""
    table = ResultsTable([label_col])
    for case in cases:
        record = json.loads(Path(case.path).read_text())
        table.update(
            case.label,
            record.get("summary") or {},
            parameters={label_col: case.value},
            status=record.get("status", "failed"),
            error=record.get("error", ""),
            wall_time_s=record.get("wall_time_s", float("nan")),
        )
    return table.to_frame().sort_values([label_col], kind="stable").reset_index(drop=True)


# ------------------------------------------------------------------ the worker pool
def _run_pool(todo: Sequence[SweepCase], jobs: int, bar) -> None:
    """Run ``todo`` in ``jobs`` worker processes (:class:`bench.runs.executors.ProcessExecutor`: on Ctrl-C or any
    error the queued cases are cancelled and the running workers terminated at once). A case whose worker
    is killed writes no file, so a rerun runs it again."""
    warm_cache((WarmRun(case.name, case.options, case.scenario, runner=case.runner) for case in todo),
               progress=bar is not None)  # the workers then load the kernels this process compiles once
    with ProcessExecutor(jobs) as executor:
        for k, (_, record) in enumerate(executor.map_unordered(run_case, todo), 1):
            _say_case(record, k, len(todo))
            if bar:
                bar.update(1)
