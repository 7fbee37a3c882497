"""A comparison: every enforcer on one scenario, closed loop, fair replay timing, report; written atomically.

:func:`run_comparison` is the body of ``grfbench compare`` and ``grfbench run`` (in the manner of
qpbenchmark's ``benchmark.py``: the command line only parses arguments and calls it). The scenario helpers
here (:func:`harness`, :func:`load_scenario_with_sets`, :func:`scenario_text`, ...) serve every command
that loads a scenario: ``time``, ``sweep`` and ``reproduce`` too.
"""

from __future__ import annotations

import sys
import time
from contextlib import nullcontext
from pathlib import Path
from typing import Any, Callable, Sequence

from bench import report
from bench.loop.enforcers import default_enforcers, parse_assignment, parse_enforcers, reference_label
from bench.runs import progress as _progress
from bench.runs.warm_background import background_warmup
from bench.store.atomic import atomic_directory, check_writable_dir
from bench.store.logs import write_log
from bench.store.metadata import collect_metadata
from bench.store.summary import ResultsTable
from bench.timing import replay as _replay
from plant.exceptions import GrfbenchError


class RunsFailedError(GrfbenchError):
    """Every run of a command failed: exit status 1, and a previous output is left as it was."""


class HarnessMissingError(GrfbenchError):
    """The closed-loop harness (bench.loop.run / bench.scenario) is not importable."""


# --------------------------------------------------------------- scenarios
def harness():
    """``(load_scenario, list_scenarios, run)`` of the harness (one place, so tests can substitute fakes)."""
    try:
        from bench.loop.run import run
        from bench.scenario import list_scenarios, load_scenario
    except ImportError as exc:
        raise HarnessMissingError(f"the closed-loop harness is not available: {exc}") from None
    return load_scenario, list_scenarios, run


def load_scenario_with_sets(name: str, sets: Sequence[str]):
    """Load scenario ``name`` and apply the ``--set KEY=VALUE`` overrides; returns (scenario, overrides dict)."""
    load_scenario = harness()[0]
    scenario = load_scenario(name)
    overrides = dict(parse_assignment(s, "--set") for s in sets)
    if overrides:
        scenario = scenario.with_overrides(overrides)
    return scenario, overrides


def scenario_text(scenario: Any) -> str:
    """The scenario file's text for the metadata (:meth:`bench.scenario.Scenario.to_toml_text`; '' without it)."""
    writer = getattr(scenario, "to_toml_text", None)
    return str(writer()) if callable(writer) else ""


def scenario_mu_s(scenario: Any) -> float | None:
    """The scenario's friction coefficient mu_s (drawn as the friction bound in the figures)."""
    ground = getattr(scenario, "ground", None)
    value = getattr(ground, "mu_s", None)
    return float(value) if value is not None else None


def scenario_name(scenario: Any, fallback: str) -> str:
    """The scenario's name, or ``fallback`` (the name or path it was given by) when it has none."""
    value = getattr(scenario, "name", None)
    return str(value) if value else fallback


def enforcers_metadata(specs: Sequence[Any]) -> dict[str, dict[str, Any]]:
    """label -> ``{"name", "options"}`` of every spec run, as stored in ``metadata.json`` and fingerprinted; an
    enforcer that is not built in adds ``"provenance"`` (:func:`governors.provenance`: a plugin's distribution and
    version, or ``"unpackaged module"`` for ``module:Class``), so a results directory says what ran. (Built-ins add
    nothing: their code is in the fingerprint's sources already, and their committed results stay current.)"""
    import governors

    out = {}
    for s in specs:
        entry: dict[str, Any] = {"name": s.name, "options": s.options}
        origin = governors.provenance(s.name)
        if origin["source"] != "built-in":
            entry["provenance"] = origin
        out[s.label] = entry
    return out


# ------------------------------------------------------------------ output
def timing_text(frame) -> str:
    """The replay table as the commands print it."""
    cols = ["enforcer", "calls", "median_us", "p95_us", "p99_us", "max_us", "median_ratio_to_ref"]
    return frame[cols].to_string(index=False, float_format=lambda v: f"{v:.3g}")


def progress_bar(items, enabled: bool, desc: str):
    """``items`` with a tqdm bar when ``enabled``."""
    if not enabled:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, unit="run", leave=False)


# -------------------------------------------------------------- comparison
def run_comparison(*, scenario_arg: str, sets: Sequence[str], enforcers_arg: str | None, option_args: Sequence[str],
                   out: str, timing: bool, repetitions: int, max_observations: int, block_size: int, progress: bool,
                   command: str, figures: bool = True, keep_logs: bool = True,
                   runner: Callable[..., Any] | None = None, verb: str = "compare") -> int:
    """Closed-loop runs, optional replay timing and the report, written atomically into ``out``; returns 0.

    Parameters
    ----------
    scenario_arg, sets
        The scenario (name or path) and its ``--set KEY=VALUE`` overrides.
    enforcers_arg, option_args
        ``--enforcers`` (None: :func:`bench.loop.enforcers.default_enforcers`) and the ``--option`` arguments.
    out : str
        The result directory (replaced as a whole, or left as it was on failure).
    timing : bool
        Replay the reference enforcer's observations to every enforcer (:mod:`bench.timing.replay`).
    repetitions, max_observations, block_size : int
        The replay protocol.
    progress : bool
        Progress bars on stderr.
    command : str
        The command line, for the metadata.
    figures, keep_logs : bool
        Draw the figures; keep ``logs/*.parquet``.
    runner : callable, optional
        ``runner(scenario, enforcer, record_observations=...) -> Result``; default :func:`bench.run`.
    verb : str
        The command (``compare`` or ``run``) its phase lines name (:mod:`bench.runs.progress`).

    Raises
    ------
    RunsFailedError
        If every run failed (``out`` is left as it was).
    """
    settings = dict(scenario_arg=scenario_arg, timing=timing, repetitions=repetitions,
                    max_observations=max_observations, block_size=block_size, progress=progress, command=command,
                    figures=figures, keep_logs=keep_logs, verb=verb)
    scenario, overrides = load_scenario_with_sets(scenario_arg, sets)
    out_dir = check_writable_dir(out)
    # a first run's second core; a substituted runner (tests' fakes) compiles nothing
    warmup = background_warmup(scenario, _labels(enforcers_arg)) if runner is None else nullcontext()
    with warmup:
        specs = parse_enforcers(enforcers_arg, option_args)  # builds every enforcer: the ERG's kernel compiles
        return _compare(scenario, overrides, specs, runner or harness()[2], out_dir, **settings)


def _labels(enforcers_arg: str | None) -> list[str]:
    """The labels of ``--enforcers`` (None: the default comparison), unparsed."""
    labels = default_enforcers() if enforcers_arg is None else enforcers_arg.split(",")
    return [label.strip() for label in labels]


def _compare(scenario: Any, overrides: dict[str, Any], specs: Sequence[Any], runner: Callable[..., Any],
             out_dir: Path, *, scenario_arg: str, timing: bool, repetitions: int, max_observations: int,
             block_size: int, progress: bool, command: str, figures: bool, keep_logs: bool, verb: str) -> int:
    """The body of :func:`run_comparison` once the scenario, the enforcers and the runner are known."""
    reference = reference_label(specs)
    table = ResultsTable()
    what = f"{verb} {scenario_name(scenario, scenario_arg)}"
    with atomic_directory(out_dir) as stage:  # a refused --out is one error line, before any phase line
        _progress.phase(f"{what}: {len(specs)} enforcer{'s' if len(specs) != 1 else ''} "
                        f"({', '.join(s.label for s in specs)}){', replay timing' if timing else ''}")
        logs, observations = _run_enforcers(scenario, specs, runner, table, stage, keep_logs=keep_logs,
                                            record=reference if timing else None, progress=progress)
        if not logs:  # every run failed: nothing to report, keep the previous output
            errors = "; ".join(f"{r['enforcer']}: {r['error']}" for r in table.to_frame().to_dict("records"))
            raise RunsFailedError(f"every run failed ({' '.join(errors.split())[:400]}); {out_dir} left as it was")
        timing_frame = samples = protocol = None
        if timing:
            if not observations:
                print(f"grfbench: warning: no observations recorded ({reference} run failed): fair timing skipped",
                      file=sys.stderr)
            else:
                timing_frame, samples, protocol = _replay_timing(observations, specs, reference, stage,
                                                                 repetitions=repetitions, block_size=block_size,
                                                                 max_observations=max_observations, progress=progress)
        metadata = collect_metadata(scenario_name=scenario_name(scenario, scenario_arg),
                                    scenario_text=scenario_text(scenario),
                                    extra={"kind": "comparison", "command": command, "overrides": overrides,
                                           "enforcers": enforcers_metadata(specs), "mu_s": scenario_mu_s(scenario),
                                           "timing_protocol": protocol})
        report.write_metadata(stage, metadata)
        table.save(stage / report.SUMMARY_CSV)
        _progress.phase("report and figures ..." if figures else "report ...")
        report.write_report(stage, summary=table.to_frame(), logs=logs, metadata=metadata, timing=timing_frame,
                            timing_samples=samples, timing_protocol=protocol, figures=figures)
    _progress.phase(f"report written to {out_dir}")
    frame = table.to_frame()
    print(f"wrote {out_dir}/report.md ({len(frame)} enforcers, {int((frame['status'] != 'ok').sum())} failed)")
    if timing_frame is not None:
        print(timing_text(timing_frame))
    return 0


def _run_enforcers(scenario: Any, specs: Sequence[Any], runner: Callable[..., Any], table: ResultsTable, stage: Path,
                   *, keep_logs: bool, record: str | None, progress: bool) -> tuple[dict[str, Any], Any]:
    """One closed-loop run per spec, each row into ``table`` (a failed run recorded as such, the others going on)
    and its log into ``stage/logs`` (with ``keep_logs``); returns the logs by label and the observations of the
    ``record`` run (None if it failed or none is recorded)."""
    logs = {}
    observations = None
    if keep_logs:
        (stage / "logs").mkdir()
    for spec in progress_bar(specs, progress, "closed-loop runs"):
        replayed_run = spec.label == record  # its observations are replayed
        start_s = time.perf_counter()
        try:
            result = runner(scenario, spec.make(), record_observations=replayed_run)
            table.update(spec.label, result.summary, wall_time_s=getattr(result, "wall_time_s", float("nan")))
            if keep_logs:
                write_log(result.log, stage / "logs" / f"{spec.label}.parquet")
            logs[spec.label] = result.log
            if replayed_run:
                observations = result.observations
            _progress.phase(f"run {spec.label}: {time.perf_counter() - start_s:.1f} s, {_run_status(result)}")
        except Exception as exc:  # recorded in the summary; the others go on
            _progress.phase(f"run {spec.label}: {time.perf_counter() - start_s:.1f} s, failed")
            table.update(spec.label, None, status="failed", error=f"{type(exc).__name__}: {exc}")
            print(f"grfbench: warning: {spec.label} failed: {type(exc).__name__}: {' '.join(str(exc).split())}",
                  file=sys.stderr)
    return logs, observations


def _run_status(result: Any) -> str:
    """``ok``, or ``fell at 3.21 s`` when the run's summary says the body left its bounds."""
    summary = getattr(result, "summary", None) or {}
    if not summary.get("fell"):
        return "ok"
    fell_s = float(summary.get("fell_time_s", float("nan")))
    return f"fell at {fell_s:.2f} s" if fell_s == fell_s else "fell"


def _replay_timing(observations: Sequence[Any], specs: Sequence[Any], reference: str, stage: Path, *,
                   repetitions: int, block_size: int, max_observations: int, progress: bool):
    """The fair timing of every spec on the reference run's ``observations`` (:mod:`bench.timing.replay`), its
    samples written to ``stage``; returns ``(table, samples, protocol)``."""
    obs = _replay.subsample(observations, max_observations)
    factories = {s.label: s.make for s in specs}
    _progress.phase(f"replay timing: {len(obs)} observations of the {reference} run, {repetitions} repetitions, "
                    f"{len(specs)} enforcers ...")
    replayed = _replay.replay_timing(
        obs, factories, repetitions=repetitions, block_size=block_size, reference=reference, progress=progress
    )
    timing_frame, samples = replayed.table(), replayed.samples_frame()
    samples.to_parquet(stage / report.TIMING_SAMPLES, index=False)
    protocol = {
        "recorded_with": reference,
        "recorded_observations": len(observations),
        "observations": len(obs),
        "repetitions": repetitions,
        "block_size": block_size,
        "gc_disabled_in_blocks": True,
    }
    return timing_frame, samples, protocol
