"""The ``grfbench`` command line: ``list | run | compare | time | sweep | report | reproduce``.

``main(argv)`` returns the exit status (0 success; 1 a timing budget failed, every run of the command
failed, or ``reproduce`` found stale results or a command failed; 2 bad input; 130 interrupted) and
never prints a traceback for bad input: an unknown scenario, enforcer, solver, option or ``--set`` key,
a malformed ``--grid``, an unwritable ``--out``, a bad manifest entry or a corrupt result file given to
``report`` give one line on stderr, ``grfbench: error: ...``, and status 2. See "What happens when
things go wrong" in docs/benchmark.md.

Enforcers are named by their registry name (``governors.available()``), optionally with a solver:
``qp:daqp`` is ``governors.make("qp", solver="daqp")`` and is labelled ``qp:daqp`` in the outputs.
Other enforcer options: ``--option qp.eps_abs=1e-6`` (repeatable).
"""

from __future__ import annotations

import argparse
import shlex
import signal
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from plant.exceptions import GrfbenchError, InputError, UnknownNameError

from . import replay as _replay
from .report import REFERENCE_ENFORCER
from .results import (
    ResultsTable,
    atomic_directory,
    check_writable_dir,
    collect_metadata,
    write_log,
)

#: Enforcer whose run is replayed for the fair timing and that ratios refer to: the report's reference
#: enforcer (the one whose run gets the paper's figures), defined there once.
REFERENCE = REFERENCE_ENFORCER


class UsageError(GrfbenchError):
    """Bad command-line syntax (argparse's complaints, as one line)."""


class RunsFailedError(GrfbenchError):
    """Every run of a command failed: exit status 1, and a previous output is left as it was."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump; main() turns it into status 2
        raise UsageError(f"{message} (see `{self.prog} --help`)")


# ------------------------------------------------------------------ parsing
def parse_assignment(text: str, field_name: str) -> tuple[str, Any]:
    """``"key=value"`` -> ``(key, value)``; the value is read as a TOML literal (number, bool, string, array), else kept as text."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key or not raw:
        raise InputError(field_name, text, "KEY=VALUE")
    return key, parse_value(raw)


def parse_value(raw: str) -> Any:
    """A TOML literal (``0.3``, ``true``, ``"a"``, ``[1, 2]``) or, failing that, the text itself."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


@dataclass(frozen=True)
class EnforcerSpec:
    """One enforcer to run: its output label, registry name and options."""

    label: str
    name: str
    options: dict[str, Any] = field(default_factory=dict)

    def make(self):
        """A fresh instance (``governors.make``)."""
        import governors

        return governors.make(self.name, **self.options)


DEFAULT_COMPARISON = (
    "none",
    "erg",
    "erg_recover",
    "qp",
    "qp:daqp_direct",
    "qp:gi_numba",
    "mpc",
    "mpc:qpoases",
    "mpc:gi_numba",
)
"""What ``compare`` and ``time`` run without ``--enforcers``: every enforcer with its default backend, plus
the fastest backends of the QP and the MPC, so that optimization is compared at its best too."""


def default_enforcers() -> list[str]:
    """:data:`DEFAULT_COMPARISON` filtered to what this machine can build, then any other available enforcer."""
    import governors

    available = governors.available()
    solvers = {name: governors.solvers(name) for name in available}
    items = []
    for item in DEFAULT_COMPARISON:
        name, _, solver = item.partition(":")
        if name in solvers and (not solver or solver in solvers[name]):
            items.append(item)
    return items + [name for name in available if name not in items]


def parse_enforcers(text: str | None, option_args: Sequence[str] = ()) -> list[EnforcerSpec]:
    """Parse ``"none,erg,qp:daqp"`` (None: :func:`default_enforcers`) and ``--option name.key=value``.

    Every spec is built once here, so an unknown name, solver or option fails before anything runs.
    """
    import governors

    if text is None:
        items = default_enforcers()
    else:
        items = [item.strip() for item in text.split(",") if item.strip()]
        if not items:
            raise InputError("--enforcers", text, "a comma-separated list of enforcer names, e.g. none,erg,qp,mpc")
    extra: dict[str, dict[str, Any]] = {}
    for arg in option_args:
        key, value = parse_assignment(arg, "--option")
        name, dot, opt = key.partition(".")
        if not dot or not opt:
            raise InputError("--option", arg, "ENFORCER.OPTION=VALUE, e.g. qp.eps_abs=1e-6")
        extra.setdefault(name, {})[opt] = value
    specs = []
    seen = set()
    for item in items:
        name, colon, solver = item.partition(":")
        if name not in governors.registered() or name not in governors.available():
            raise UnknownNameError("enforcer", item, governors.available())
        options = dict(extra.get(name, {}))
        if colon:
            if not solver:
                raise InputError("enforcer", item, "NAME or NAME:SOLVER")
            available_solvers = governors.solvers(name)
            if solver not in available_solvers:
                raise UnknownNameError(f"solver of {name}", solver, available_solvers)
            options["solver"] = solver
        if item in seen:
            raise InputError("--enforcers", text, f"each enforcer once ({item!r} repeats)")
        seen.add(item)
        spec = EnforcerSpec(item, name, options)
        spec.make()  # validates options now (UnknownNameError / InputError)
        specs.append(spec)
    for name in extra:
        if name not in {s.name for s in specs}:
            raise InputError("--option", name, f"an enforcer being run ({', '.join(s.label for s in specs)})")
    return specs


def _reference(specs: Sequence[EnforcerSpec]) -> str:
    """The label timing ratios refer to: :data:`REFERENCE` when it is run, else the first enforcer."""
    return REFERENCE if any(s.label == REFERENCE for s in specs) else specs[0].label


def _progress_enabled(args) -> bool:
    return not args.quiet and sys.stderr.isatty()


# --------------------------------------------------------------- scenarios
class HarnessMissingError(GrfbenchError):
    """The closed-loop harness (bench.harness / bench.scenario) is not importable."""


def _harness():
    """``(load_scenario, list_scenarios, run)`` of the harness (one place, so tests can substitute fakes)."""
    try:
        from . import run
        from .scenario import list_scenarios, load_scenario
    except ImportError as exc:
        raise HarnessMissingError(f"the closed-loop harness is not available: {exc}") from None
    return load_scenario, list_scenarios, run


def _load_scenario(name: str, sets: Sequence[str]):
    """Load scenario ``name`` and apply ``--set`` overrides; returns (scenario, overrides dict)."""
    load_scenario = _harness()[0]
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
    value = getattr(scenario, "name", None)
    return str(value) if value else fallback


# ------------------------------------------------------------------ commands
def cmd_list(args) -> int:
    import governors

    list_scenarios = _harness()[1]
    print("scenarios:")
    for name in list_scenarios():
        print(f"  {name}")
    print("enforcers (available here):")
    for name in governors.available():
        print(f"  {name}")
    for name, reason in governors.unavailable().items():
        print(f"  ({name}: unavailable: {reason})")
    for name in ("qp", "mpc"):
        if name in governors.available():
            print(f"solvers for {name}: {', '.join(governors.solvers(name)) or '(none)'}")
    return 0


def run_comparison(
    *,
    scenario_arg: str,
    sets: Sequence[str],
    enforcers_arg: str | None,
    option_args: Sequence[str],
    out: str,
    timing: bool,
    repetitions: int,
    max_observations: int,
    block_size: int,
    progress: bool,
    command: str,
    figures: bool = True,
    keep_logs: bool = True,
    runner: Callable[..., Any] | None = None,
) -> int:
    """Shared body of ``run`` and ``compare``: closed-loop runs, optional replay timing, report, atomically."""
    from . import report

    scenario, overrides = _load_scenario(scenario_arg, sets)
    specs = parse_enforcers(enforcers_arg, option_args)
    out_dir = check_writable_dir(out)
    if runner is None:
        runner = _harness()[2]
    reference = _reference(specs)
    table = ResultsTable()
    logs = {}
    observations = None
    with atomic_directory(out_dir) as stage:
        if keep_logs:
            (stage / "logs").mkdir()
        for spec in _bar(specs, progress, "closed-loop runs"):
            replayed_run = timing and spec.label == reference  # its observations are replayed
            try:
                result = runner(scenario, spec.make(), record_observations=replayed_run)
                table.update(spec.label, result.summary, wall_time_s=getattr(result, "wall_time_s", float("nan")))
                if keep_logs:
                    write_log(result.log, stage / "logs" / f"{spec.label}.parquet")
                logs[spec.label] = result.log
                if replayed_run:
                    observations = result.observations
            except Exception as exc:  # recorded in the summary; the others go on
                table.update(spec.label, None, status="failed", error=f"{type(exc).__name__}: {exc}")
                print(f"grfbench: warning: {spec.label} failed: {type(exc).__name__}: {' '.join(str(exc).split())}", file=sys.stderr)
        if not logs:  # every run failed: nothing to report, keep the previous output
            errors = "; ".join(f"{r['enforcer']}: {r['error']}" for r in table.to_frame().to_dict("records"))
            raise RunsFailedError(f"every run failed ({' '.join(errors.split())[:400]}); {out_dir} left as it was")
        timing_frame = samples = protocol = None
        if timing:
            if not observations:
                print(f"grfbench: warning: no observations recorded ({reference} run failed): fair timing skipped", file=sys.stderr)
            else:
                obs = _replay.subsample(observations, max_observations)
                factories = {s.label: s.make for s in specs}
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
        metadata = collect_metadata(
            scenario_name=scenario_name(scenario, scenario_arg),
            scenario_text=scenario_text(scenario),
            extra={
                "kind": "comparison",
                "command": command,
                "overrides": overrides,
                "enforcers": {s.label: {"name": s.name, "options": s.options} for s in specs},
                "mu_s": scenario_mu_s(scenario),
                "timing_protocol": protocol,
            },
        )
        report.write_metadata(stage, metadata)
        table.save(stage / report.SUMMARY_CSV)
        report.write_report(
            stage,
            summary=table.to_frame(),
            logs=logs,
            metadata=metadata,
            timing=timing_frame,
            timing_samples=samples,
            timing_protocol=protocol,
            figures=figures,
        )
    frame = table.to_frame()
    print(f"wrote {out_dir}/report.md ({len(frame)} enforcers, {int((frame['status'] != 'ok').sum())} failed)")
    if timing_frame is not None:
        print(_timing_text(timing_frame))
    return 0


def _timing_text(frame) -> str:
    cols = ["enforcer", "calls", "median_us", "p95_us", "p99_us", "max_us", "median_ratio_to_ref"]
    return frame[cols].to_string(index=False, float_format=lambda v: f"{v:.3g}")


def _bar(items, enabled: bool, desc: str):
    if not enabled:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, unit="run", leave=False)


def _comparison_from_args(args, *, enforcers_arg: str | None, timing: bool) -> int:
    """:func:`run_comparison` with the arguments ``run`` and ``compare`` share; they differ in the enforcers and timing flags."""
    return run_comparison(
        scenario_arg=args.scenario,
        sets=args.set,
        enforcers_arg=enforcers_arg,
        option_args=args.option,
        out=args.out,
        timing=timing,
        repetitions=args.repetitions,
        max_observations=args.observations,
        block_size=args.block_size,
        progress=_progress_enabled(args),
        command=args.command_line,
        figures=not args.no_figures,
        keep_logs=not args.no_logs,
    )


def cmd_run(args) -> int:
    return _comparison_from_args(args, enforcers_arg=args.enforcer, timing=args.timing)


def cmd_compare(args) -> int:
    return _comparison_from_args(args, enforcers_arg=args.enforcers, timing=not args.no_timing)


def cmd_time(args) -> int:
    from . import budgets as _budgets
    from . import report

    tier = _budgets.load_budgets(args.budgets_file).tier(args.budgets) if args.budgets else None
    scenario, overrides = _load_scenario(args.scenario, args.set)
    specs = parse_enforcers(args.enforcers, args.option)
    out_dir = check_writable_dir(args.out) if args.out else None
    reference = _reference(specs)
    record_with = args.record_with or reference
    record_spec = next((s for s in specs if s.label == record_with), None)
    if record_spec is None:
        record_spec = parse_enforcers(record_with)[0]
    result = _harness()[2](scenario, record_spec.make(), record_observations=True)
    obs = _replay.subsample(result.observations or [], args.observations)
    if not obs:
        raise InputError("--scenario", args.scenario, "a scenario whose run records observations")
    replayed = _replay.replay_timing(
        obs,
        {s.label: s.make for s in specs},
        repetitions=args.repetitions,
        block_size=args.block_size,
        reference=reference,
        progress=_progress_enabled(args),
    )
    frame = replayed.table()
    print(
        f"replayed {len(obs)} observations of the {record_spec.label} run, {args.repetitions} repetitions, "
        f"blocks of {args.block_size}, interleaved; ratios to {reference}"
    )
    print(_timing_text(frame))
    if out_dir is not None:
        from .results import atomic_write_text

        with atomic_directory(out_dir) as stage:
            protocol = {"recorded_with": record_spec.label, "observations": len(obs), "repetitions": args.repetitions, "block_size": args.block_size}
            meta = collect_metadata(
                scenario_name=scenario_name(scenario, args.scenario),
                scenario_text=scenario_text(scenario),
                extra={
                    "kind": "timing",
                    "command": args.command_line,
                    "overrides": overrides,
                    "enforcers": {s.label: {"name": s.name, "options": s.options} for s in specs},
                    "timing_protocol": protocol,
                },
            )
            report.write_metadata(stage, meta)
            atomic_write_text(stage / report.TIMING_CSV, frame.to_csv(index=False))
            replayed.samples_frame().to_parquet(stage / report.TIMING_SAMPLES, index=False)
        print(f"wrote {out_dir}/{report.TIMING_CSV}")
    if tier is not None:
        checks = _budgets.check_budgets(frame, tier)
        print(_budgets.format_checks(checks, f"timing budgets, tier {tier.name}"))
        return 1 if _budgets.failures(checks) else 0
    return 0


def cmd_sweep(args) -> int:
    from . import sweep

    scenario, overrides = _load_scenario(args.scenario, args.set)
    grid = [sweep.parse_grid(g) for g in args.grid]
    if len(grid) != 1:
        raise InputError("--grid", " ".join(args.grid), "exactly one --grid KEY=START:STOP:STEP (one swept parameter)")
    key, values = sweep.resolve_grid(scenario, grid[0])
    specs = parse_enforcers(args.enforcers, args.option)
    out_dir = check_writable_dir(args.out)
    summary = sweep.run_sweep(
        scenario_arg=args.scenario,
        overrides=overrides,
        key=key,
        values=values,
        enforcers=specs,
        out_dir=out_dir,
        jobs=args.jobs,
        progress=_progress_enabled(args),
        command=args.command_line,
        scenario=scenario,
        runner=_harness()[2],
        figures=not args.no_figures,
    )
    print(f"wrote {out_dir}/report.md: {summary.ran} cases run, {summary.skipped} already done, {summary.failed} failed")
    if summary.table is not None and len(summary.table) and summary.failed == len(summary.table):
        print("grfbench: error: every case of the sweep failed (see the error column of sweep.csv)", file=sys.stderr)
        return 1
    return 0


def cmd_report(args) -> int:
    from . import report

    from .results import output_lock

    if not Path(args.dir).is_dir():
        raise InputError("DIR", args.dir, "an existing result directory")
    with output_lock(args.dir, field="DIR"):  # not while another grfbench writes it
        path = report.regenerate(args.dir)
    print(f"wrote {path}")
    return 0


def cmd_reproduce(args) -> int:
    from . import reproduce

    return reproduce.reproduce(
        manifest_path=args.manifest,
        only=args.only,
        jobs=args.jobs,
        force=args.force,
        check_only=args.check,
        progress=_progress_enabled(args),
    )


# -------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="grfbench", description="Friction-constraint enforcers on a trotting quadruped: run, compare, time, sweep, report, reproduce.")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sub.add_parser("list", help="scenarios, enforcers available here, solvers for qp and mpc")

    def common(p, *, enforcers: bool = True):
        p.add_argument("--scenario", required=True, help="scenario name (see `grfbench list`) or path to a .toml file")
        p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override, dotted key (repeatable)")
        p.add_argument("--option", action="append", default=[], metavar="ENFORCER.KEY=VALUE", help="enforcer option (repeatable)")
        if enforcers:
            p.add_argument("--enforcers", default=None, help="comma-separated enforcers, NAME or NAME:SOLVER (default: every available enforcer plus the fastest qp and mpc backends, see DEFAULT_COMPARISON)")

    def replay_opts(p):
        p.add_argument("--repetitions", type=int, default=_replay.DEFAULT_REPETITIONS, help="replay passes over the sequence (default %(default)s)")
        p.add_argument("--observations", type=int, default=_replay.DEFAULT_MAX_OBSERVATIONS, help="cap on the replayed sequence, evenly subsampled (default %(default)s)")
        p.add_argument("--block-size", type=int, default=_replay.DEFAULT_BLOCK_SIZE, help="observations per interleaving block (default %(default)s)")

    def output_opts(p, *, logs: bool = True):
        if logs:
            p.add_argument("--no-logs", action="store_true", help="do not keep logs/*.parquet (~25 MB per enforcer on the paper scenario); `grfbench report` then cannot redraw the log figures")
        p.add_argument("--no-figures", action="store_true", help="skip the figures (draw them later with `grfbench report DIR`)")

    p = sub.add_parser("run", help="one closed-loop run of one enforcer")
    common(p, enforcers=False)
    p.add_argument("--enforcer", required=True, help="NAME or NAME:SOLVER")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--timing", action="store_true", help="also replay-time the enforcer")
    output_opts(p)
    replay_opts(p)

    p = sub.add_parser("compare", help="every enforcer on one scenario, fair replay timing, report")
    common(p)
    p.add_argument("--out", required=True, help="output directory (replaced atomically)")
    p.add_argument("--no-timing", action="store_true", help="skip the replay timing")
    output_opts(p)
    replay_opts(p)

    p = sub.add_parser("time", help="fair replay timing only")
    common(p)
    p.add_argument("--record-with", default=None, help="enforcer whose run is recorded (default: erg if timed, else the first)")
    p.add_argument("--out", default=None, help="optional output directory for timing.csv")
    p.add_argument("--budgets", default=None, metavar="TIER", help="check a tier of the budgets file (exit 1 on failure)")
    p.add_argument("--budgets-file", default=None, help="budgets TOML (default: the packaged bench/budgets.toml)")
    replay_opts(p)

    p = sub.add_parser("sweep", help="closed-loop runs over a parameter grid (process pool, resumable)")
    common(p)
    p.add_argument("--grid", action="append", required=True, metavar="KEY=START:STOP:STEP", help="swept parameter, or KEY=V1,V2,...")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default %(default)s)")
    p.add_argument("--out", required=True, help="output directory (finished cases are kept and skipped on rerun)")
    output_opts(p, logs=False)

    p = sub.add_parser("report", help="regenerate report.md, figures and summary.tex of a result directory")
    p.add_argument("dir", help="a directory written by compare, run or sweep")

    p = sub.add_parser("reproduce", help="rerun the committed results of reports/manifest.toml whose fingerprint is stale; --check only lists them")
    p.add_argument("--only", action="extend", nargs="+", default=[], metavar="NAME", help="only these results of the manifest (repeatable)")
    p.add_argument("--jobs", type=int, default=1, help="commands run at once (default %(default)s; more than 1 perturbs the replay timing)")
    p.add_argument("--manifest", default=None, help="manifest file (default: reports/manifest.toml of the source tree)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--force", action="store_true", help="rerun current results too")
    mode.add_argument("--check", action="store_true", help="run nothing: list stale results, exit 1 if any")
    return parser


_COMMANDS = {
    "list": cmd_list,
    "run": cmd_run,
    "compare": cmd_compare,
    "time": cmd_time,
    "sweep": cmd_sweep,
    "report": cmd_report,
    "reproduce": cmd_reproduce,
}


def _check_counts(args) -> None:
    for name in ("repetitions", "observations", "block_size", "jobs"):
        value = getattr(args, name, None)
        if value is not None and value < 1:
            raise InputError(f"--{name.replace('_', '-')}", value, "an integer >= 1")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 budget failure, every run failed or stale/failed reproduce,
    2 bad input, 130 interrupted, 143 terminated by SIGTERM)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    previous = _terminate_like_interrupt()
    try:
        args = build_parser().parse_args(argv)
        args.command_line = "grfbench " + shlex.join(argv)
        _check_counts(args)
        return _COMMANDS[args.command](args)
    except RunsFailedError as exc:
        print(f"grfbench: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    except GrfbenchError as exc:
        print(f"grfbench: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    except Terminated:
        print("grfbench: terminated (SIGTERM); nothing half-written was kept", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("grfbench: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill PID``, a logout, a batch system's time limit): unwinds like Ctrl-C, so staging
    directories are removed and no case is recorded half-done."""


def _terminate_like_interrupt():
    """Turn SIGTERM into :class:`Terminated` while ``main`` runs (main thread only); returns the previous handler."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        raise Terminated()

    try:
        return signal.signal(signal.SIGTERM, handler)
    except (ValueError, OSError):
        return None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
