"""The ``grfbench`` command line: ``list | run | compare | time | scale | sweep | robust | report | animate | reproduce
| export-qp | qpbenchmark | check-enforcer``.

``main(argv)`` returns the exit status (0 success; 1 a timing budget failed, every run of the command
failed, a worker process died (``sweep``, ``robust``: a rerun finishes), ``reproduce`` found stale results
or a command failed, or ``check-enforcer`` found a check failing; 2 bad input; 130 interrupted) and
never prints a traceback for bad input: an unknown scenario, enforcer, solver, option or ``--set`` key,
a malformed ``--grid``, an unwritable ``--out``, a bad manifest entry or a corrupt result file given to
``report`` give one line on stderr, ``grfbench: error: ...``, and status 2. See "What happens when
things go wrong" in docs/benchmark.md.

This module only parses arguments (:mod:`bench.cli.arguments`) and calls the code that does the work:
:func:`bench.runs.compare.run_comparison` (``run``, ``compare``), :mod:`bench.timing.replay` (``time``),
:mod:`bench.runs.sweep`, :mod:`bench.report`, :mod:`bench.report.animate` and :mod:`bench.repro.reproduce`.
Enforcers are named as in :mod:`bench.loop.enforcers`: ``NAME`` or ``NAME:SOLVER``, options by
``--option qp.eps_abs=1e-6`` (repeatable). Nothing imports this module (tests/contracts/test_layers.py);
``python -m bench`` runs it.
"""

from __future__ import annotations

import shlex
import signal
import sys
from pathlib import Path
from typing import Sequence

from bench.cli.arguments import build_parser, check_counts, is_quiet, parse_horizons
from bench.loop.enforcers import parse_enforcers, reference_label
from bench.runs import compare
from bench.runs import lifeline as _lifeline
from bench.runs import progress as _progress
from bench.runs.compare import (
    RunsFailedError,
    enforcers_metadata,
    load_scenario_with_sets,
    scenario_name,
    scenario_text,
    timing_text,
)
from bench.runs.executors import WorkerLostError
from bench.store.atomic import atomic_directory, check_writable_dir
from bench.store.metadata import collect_metadata
from bench.timing import replay as _replay
from plant.exceptions import GrfbenchError, InputError


def _progress_enabled(args) -> bool:
    """Whether to draw progress bars: the phase lines are on (no ``-q``) and stderr is a terminal."""
    return not is_quiet(args) and _progress.bars()


# ------------------------------------------------------------------ commands
def cmd_list(args) -> int:
    import governors

    load_scenario, list_scenarios, _ = compare.harness()
    names = list_scenarios()
    width = max((len(n) for n in names), default=0)
    print("scenarios:")
    for name in names:
        try:
            description = str(getattr(load_scenario(name), "description", ""))
        except GrfbenchError as exc:  # a broken file is listed, not fatal
            description = f"(does not load: {str(exc).splitlines()[0]})"
        print(f"  {name:<{width}}  {description}")
    found = governors.discovered_plugins()
    print("enforcers (available here):")
    for name in governors.available():
        plugin = found.get(name)
        print(f"  {name}" + (f"  (plugin: {_distribution_text(plugin)})" if plugin is not None else ""))
    for name, reason in governors.unavailable().items():
        print(f"  ({name}: unavailable: {reason})")
    for name in ("qp", "mpc"):
        if name in governors.available():
            print(f"solvers for {name}: {', '.join(governors.solvers(name)) or '(none)'}")
    _list_plugins(found)
    return 0


def _distribution_text(plugin) -> str:
    """``"dist 1.2"`` of a :class:`governors.plugins.Plugin`."""
    return f"{plugin.distribution} {plugin.version}".strip()


def _list_plugins(found) -> None:
    """The ``plugins:`` section of ``grfbench list``: every entry point of the group, with its state."""
    from governors.plugins import ENTRY_POINT_GROUP

    print(f"plugins (entry points {ENTRY_POINT_GROUP}):" + ("" if found else " (none installed; docs/plugins.md)"))
    for plugin in found.values():
        where = f"{plugin.name} = {plugin.target}  ({_distribution_text(plugin)})"
        if plugin.refused:
            print(f"  {where}: refused: {plugin.refused}")
        elif plugin.cls is None:
            print(f"  {where}: unavailable: {plugin.error}")
        else:
            print(f"  {where}")


def _comparison_from_args(args, *, enforcers_arg: str | None, timing: bool) -> int:
    """:func:`bench.runs.compare.run_comparison` with the arguments ``run`` and ``compare`` share; they differ in the
    enforcers and timing flags."""
    return compare.run_comparison(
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
        verb=args.command,
    )


def cmd_run(args) -> int:
    return _comparison_from_args(args, enforcers_arg=args.enforcer, timing=args.timing)


def cmd_compare(args) -> int:
    return _comparison_from_args(args, enforcers_arg=args.enforcers, timing=not args.no_timing)


def cmd_time(args) -> int:
    from bench import report
    from bench.timing import budgets as _budgets

    tier = _budgets.load_budgets(args.budgets_file).tier(args.budgets) if args.budgets else None
    if args.kernel:
        from bench.runs.kernel import run_kernel_timing

        return run_kernel_timing(scenario_arg=args.scenario, sets=args.set, enforcers_arg=args.enforcers,
                                 option_args=args.option, out=args.out, repetitions=args.repetitions,
                                 max_observations=args.observations, block_size=args.block_size,
                                 run_observations=args.run_observations, record_with=args.record_with,
                                 progress=_progress_enabled(args), command=args.command_line, tier=tier)
    if tier is not None and tier.layer != "call":
        raise InputError("--budgets", args.budgets,
                         f"a tier of the Python-call layer without --kernel (tier {tier.name} "
                         f"times the {tier.layer} layer: add --kernel)")
    if args.run_observations is not None:
        raise InputError("--run-observations", args.run_observations, "only with --kernel")
    scenario, overrides = load_scenario_with_sets(args.scenario, args.set)
    specs = parse_enforcers(args.enforcers, args.option)
    out_dir = check_writable_dir(args.out) if args.out else None
    reference = reference_label(specs)
    record_with = args.record_with or reference
    record_spec = next((s for s in specs if s.label == record_with), None)
    if record_spec is None:
        record_spec = parse_enforcers(record_with)[0]
    what = f"time {scenario_name(scenario, args.scenario)}"
    _progress.phase(f"{what}: recording the {record_spec.label} run ...")
    result = compare.harness()[2](scenario, record_spec.make(), record_observations=True)
    obs = _replay.subsample(result.observations or [], args.observations)
    if not obs:
        raise InputError("--scenario", args.scenario, "a scenario whose run records observations")
    _progress.phase(f"replay timing: {len(obs)} observations, {args.repetitions} repetitions, "
                    f"{len(specs)} enforcers ...")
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
    print(timing_text(frame))
    if out_dir is not None:
        from bench.store.atomic import atomic_write_text

        with atomic_directory(out_dir) as stage:
            protocol = {"recorded_with": record_spec.label, "observations": len(obs),
                        "repetitions": args.repetitions, "block_size": args.block_size}
            meta = collect_metadata(
                scenario_name=scenario_name(scenario, args.scenario),
                scenario_text=scenario_text(scenario),
                extra={
                    "kind": "timing",
                    "command": args.command_line,
                    "overrides": overrides,
                    "enforcers": enforcers_metadata(specs),
                    "timing_protocol": protocol,
                },
            )
            report.write_metadata(stage, meta)
            atomic_write_text(stage / report.TIMING_CSV, frame.to_csv(index=False))
            replayed.samples_frame().to_parquet(stage / report.TIMING_SAMPLES, index=False)
        _progress.phase(f"timing written to {out_dir}")
        print(f"wrote {out_dir}/{report.TIMING_CSV}")
    if tier is not None:
        checks = _budgets.check_budgets(frame, tier)
        print(_budgets.format_checks(checks, f"timing budgets, tier {tier.name}"))
        return 1 if _budgets.failures(checks) else 0
    return 0


def cmd_scale(args) -> int:
    from bench.runs.kernel import run_scale

    horizons = parse_horizons(args.horizons)
    return run_scale(scenario_arg=args.scenario, sets=args.set, enforcers_arg=args.enforcers,
                     mpc_enforcers_arg=args.mpc_enforcers, option_args=args.option, out=args.out,
                     repetitions=args.repetitions, max_observations=args.observations, block_size=args.block_size,
                     horizons=horizons, progress=_progress_enabled(args), command=args.command_line,
                     figures=not args.no_figures)


def cmd_sweep(args) -> int:
    from bench.runs import sweep

    scenario, overrides = load_scenario_with_sets(args.scenario, args.set)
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
        runner=compare.harness()[2],
        figures=not args.no_figures,
    )
    print(f"wrote {out_dir}/report.md: {summary.ran} cases run, {summary.skipped} already done, "
          f"{summary.failed} failed")
    if summary.table is not None and len(summary.table) and summary.failed == len(summary.table):
        print("grfbench: error: every case of the sweep failed (see the error column of sweep.csv)", file=sys.stderr)
        return 1
    return 0


def cmd_robust(args) -> int:
    from bench.runs import executors, robust

    scenario, overrides = load_scenario_with_sets(args.scenario, args.set)
    specs = parse_enforcers(args.enforcers, args.option)
    plan = robust.make_plan(scenario=scenario, scenario_arg=args.scenario, overrides=overrides, vary=args.vary,
                            enforcers=specs, trials=args.trials, seed=0 if args.seed is None else args.seed,
                            success=args.success)
    out_dir = check_writable_dir(args.out)
    with executors.make_executor(args.jobs or 1, args.dask, jobs_given=args.jobs is not None) as executor:
        outcome = robust.run_robust(plan, out_dir, executor=executor, batch=args.batch,
                                    progress=_progress_enabled(args), command=args.command_line,
                                    figures=not args.no_figures)
    print(robust.describe_outcome(outcome, out_dir))
    if outcome.total and outcome.failed == outcome.total:
        print("grfbench: error: every trial failed (see the error column of trials.parquet)", file=sys.stderr)
        return 1
    return 0


def cmd_report(args) -> int:
    from bench import report
    from bench.report import robust as robust_report
    from bench.store.atomic import output_lock
    from bench.store.metadata import read_result_metadata

    if not Path(args.dir).is_dir():
        raise InputError("DIR", args.dir, "an existing result directory")
    with output_lock(args.dir, field="DIR"):  # not while another grfbench writes it
        robust_map = read_result_metadata(args.dir).get("kind") == "robust"
        path = (robust_report if robust_map else report).regenerate(args.dir)
    print(f"wrote {path}")
    return 0


def cmd_animate(args) -> int:
    from bench.report import animate

    info = animate.animate_result(args.dir, enforcers=args.enforcers, t0_s=args.t0, t1_s=args.t1, speed=args.speed,
                                  fps=args.fps, dpi=args.dpi, fmt=args.format, out=args.out,
                                  command=args.command_line, progress=_progress_enabled(args))
    _progress.phase(f"animation written to {info.path} ({info.frames} frames in {info.render_s:.1f} s)")
    print(f"wrote {info.path} ({info.frames} frames, {info.width_px} x {info.height_px} px, "
          f"{info.bytes / 1e6:.2f} MB, rendered in {info.render_s:.1f} s)")
    return 0


def cmd_reproduce(args) -> int:
    from bench.repro import reproduce

    return reproduce.reproduce(
        manifest_path=args.manifest,
        only=args.only,
        jobs=args.jobs,
        force=args.force,
        check_only=args.check,
        progress=_progress_enabled(args),
    )


def cmd_export_qp(args) -> int:
    from bench.runs import export_qp

    print(export_qp.run_export(scenario_arg=args.scenario, sets=args.set, enforcer=args.enforcer,
                               option_args=args.option, every=args.every, max_problems=args.max_problems,
                               out=args.out))
    return 0


def cmd_qpbenchmark(args) -> int:
    from bench.runs import qpbench

    print(qpbench.benchmark(scenario_arg=args.scenario, sets=args.set, enforcer=args.enforcer,
                            option_args=args.option, every=args.every, max_problems=args.max_problems, out=args.out,
                            command=args.command_line))
    return 0


def cmd_check_enforcer(args) -> int:
    from bench.contract import checks
    from bench.loop.enforcers import parse_assignment, spec_for

    spec = spec_for(args.name, dict(parse_assignment(arg, "--option") for arg in args.option))
    try:
        spec.make()  # an unknown option or a bad option value is bad input (exit 2) ...
    except GrfbenchError:
        raise
    except Exception:  # noqa: BLE001 - ... but the enforcer's own bug is the "builds" check's failure (exit 1)
        pass
    origin = _origin_text(spec.name)
    _progress.phase(f"check-enforcer {spec.label}: building and driving fresh instances ...")
    rows = checks.run_contract(spec.make)
    print(f"enforcer contract of {spec.label} ({origin}): {checks.SLIPPERY_STEPS} slippery observations "
          f"(mu_s {checks.SLIPPERY_MU_S}), {checks.HOSTILE_STEPS} for the hostile cases")
    print(checks.format_table(rows))
    return 0 if all(row.passed for row in rows) else 1


def _origin_text(name: str) -> str:
    """Where enforcer ``name`` comes from, as ``check-enforcer`` says it (:func:`governors.provenance`)."""
    import governors

    origin = governors.provenance(name)
    if origin["source"] == "plugin":
        return f"plugin {origin['target']} of {origin['distribution']} {origin['version']}".strip()
    return origin["source"] if origin["source"] == "built-in" else f"{origin['target']}, {origin['source']}"


def _say_first_run(args) -> None:
    """The "compiling kernels" line of a command that compiles on a first run (:func:`bench.runs.progress.first_run`),
    said before the command builds its enforcers (an eager kernel compiles at its module's import)."""
    if args.command not in _COMPILING:
        return
    estimate = "time --kernel" if getattr(args, "kernel", False) else args.command
    _progress.say_compiling(f"{estimate} {args.scenario}", estimate)


_COMPILING = ("run", "compare", "time", "scale", "sweep", "robust", "export-qp", "qpbenchmark")
"""The verbs whose own process runs the closed loop and the enforcers (``reproduce`` says it for its commands)."""

_COMMANDS = {
    "list": cmd_list,
    "run": cmd_run,
    "compare": cmd_compare,
    "time": cmd_time,
    "scale": cmd_scale,
    "sweep": cmd_sweep,
    "robust": cmd_robust,
    "report": cmd_report,
    "animate": cmd_animate,
    "reproduce": cmd_reproduce,
    "export-qp": cmd_export_qp,
    "qpbenchmark": cmd_qpbenchmark,
    "check-enforcer": cmd_check_enforcer,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 budget failure, every run failed or stale/failed reproduce,
    2 bad input, 130 interrupted, 143 terminated by SIGTERM)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    previous = _terminate_like_interrupt()
    try:
        _lifeline.arm_from_environment()  # started by `grfbench reproduce`: die with it (SIGTERM), even on kill -9
        args = build_parser().parse_args(argv)
        args.command_line = "grfbench " + shlex.join(argv)
        check_counts(args)
        with _progress.reporting(enabled=not is_quiet(args), start_s=_progress.process_start_s()):
            _say_first_run(args)
            return _COMMANDS[args.command](args)
    except (RunsFailedError, WorkerLostError) as exc:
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
