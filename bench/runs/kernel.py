"""``grfbench time --kernel``: record a run, measure every layer (:mod:`bench.timing.kernel_layers`), print and
write the tables, the samples and ``report.md``; optionally check a kernel budget tier.

Output directory (``--out``, replaced atomically like every result directory):

* ``kernel.csv``, ``layers.csv``, ``split.csv``, ``worst_case.csv``, ``deadlines.csv``, ``erg_operations.csv``:
  the tables of :mod:`bench.timing.kernel_tables`;
* ``kernel_samples.parquet``: every timed kernel step (``enforcer``, ``call_ns``, ``code``, ``count``);
  ``timing_samples.parquet``: every timed Python call (the replay's samples);
* ``metadata.json`` (kind ``kernel_timing``, the protocol, the fingerprint) and ``report.md``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Sequence

import pandas as pd

from bench.runs import progress as _progress
from bench.timing import kernel_tables as _tables
from bench.timing.kernel_layers import EmbeddedTiming, embedded_timing, rows_description
from plant.exceptions import InputError

KERNEL_CSV = "kernel.csv"
"""The kernel table: the result table of ``grfbench time --kernel`` (what ``grfbench reproduce`` checks)."""
TABLE_FILES = {"kernel": KERNEL_CSV, "layers": "layers.csv", "split": "split.csv", "worst_case": "worst_case.csv",
               "deadlines": "deadlines.csv", "erg_operations": "erg_operations.csv"}
"""Table name -> file of the output directory."""
KERNEL_SAMPLES = "kernel_samples.parquet"


def tables_of(et: EmbeddedTiming) -> dict[str, pd.DataFrame]:
    """Every table of a measurement, by the names of :data:`TABLE_FILES`."""
    ops = _tables.erg_operation_count()
    return {
        "kernel": _tables.kernel_table(et),
        "layers": _tables.layers_table(et),
        "split": _tables.split_table(et),
        "worst_case": _tables.worst_case_table(et),
        "deadlines": _tables.deadline_table(et),
        "erg_operations": pd.DataFrame({"item": list(ops), "value": list(ops.values())}),
    }


def kernel_samples_frame(et: EmbeddedTiming) -> pd.DataFrame:
    """Long-form kernel samples: ``enforcer``, ``call_ns``, ``code``, ``count``."""
    parts = [pd.DataFrame({"enforcer": label, "call_ns": s.ns, "code": s.code, "count": s.count})
             for label, s in et.kernel.items()]
    frame = (pd.concat(parts, ignore_index=True) if parts
             else pd.DataFrame(columns=["enforcer", "call_ns", "code", "count"]))
    frame["enforcer"] = frame["enforcer"].astype("string")
    return frame


def kernel_budget_table(et: EmbeddedTiming) -> pd.DataFrame:
    """The kernel layer as a :func:`bench.timing.replay.timing_table` (what :func:`bench.timing.budgets.check_budgets`
    reads)."""
    from bench.timing.replay import timing_table

    return timing_table({label: s.ns for label, s in et.kernel.items()}, {}, reference="erg")


def python_budget_table(et: EmbeddedTiming) -> pd.DataFrame:
    """The Python-call layer as a :func:`bench.timing.replay.timing_table`."""
    from bench.timing.replay import timing_table

    return timing_table(et.python_call_ns, et.errors, reference="erg")


def run_kernel_timing(*, scenario_arg: str, sets: Sequence[str], enforcers_arg: str | None, option_args: Sequence[str],
                      out: str | None, repetitions: int, max_observations: int, block_size: int,
                      run_observations: int | None, record_with: str | None, progress: bool, command: str,
                      tier: Any = None) -> int:
    """The ``time --kernel`` command; returns its exit status (1 if the budget ``tier`` fails)."""
    from bench.loop.enforcers import parse_enforcers, reference_label
    from bench.report import markdown_table
    from bench.report.kernel import KERNEL_HEADERS, LAYERS_HEADERS, erg_target_sentence, kernel_markdown
    from bench.report.writer import write_metadata
    from bench.runs import compare
    from bench.store.atomic import atomic_directory, atomic_write_text, check_writable_dir
    from bench.store.metadata import collect_metadata
    from bench.timing import budgets as _budgets

    scenario, overrides = compare.load_scenario_with_sets(scenario_arg, sets)
    specs = parse_enforcers(enforcers_arg, option_args)
    out_dir = check_writable_dir(out) if out else None
    record_label = record_with or reference_label(specs)
    record_spec = next((s for s in specs if s.label == record_label), None) or parse_enforcers(record_label)[0]
    what = f"time --kernel {compare.scenario_name(scenario, scenario_arg)}"
    _progress.phase(f"{what}: recording the {record_spec.label} run ...")
    result = compare.harness()[2](scenario, record_spec.make(), record_observations=True)
    if not result.observations:
        raise InputError("--scenario", scenario_arg, "a scenario whose run records observations")
    _progress.phase(f"kernel timing: {len(specs)} enforcers, {repetitions} repetitions (compiled loops, Python calls, "
                    "per-run counts) ...")
    et = embedded_timing(result.observations, {s.label: s.make for s in specs}, max_observations=max_observations,
                         repetitions=repetitions, block_size=block_size, max_run_observations=run_observations,
                         progress=progress)
    for label, error in et.errors.items():
        print(f"grfbench: warning: {label} failed: {' '.join(error.split())}", file=sys.stderr)
    tables = tables_of(et)
    rows = rows_description(result.observations)
    print(f"kernel timing: {et.n_observations} observations of the {record_spec.label} run, {repetitions} repetitions, "
          f"blocks of {block_size}, interleaved; per-run counts over {et.n_run_observations} observations; {rows}")
    print(markdown_table(tables["kernel"][list(KERNEL_HEADERS)], KERNEL_HEADERS))
    print()
    print(markdown_table(tables["layers"][list(LAYERS_HEADERS)], LAYERS_HEADERS))
    print()
    ops = tables["erg_operations"]
    print(erg_target_sentence(tables["kernel"], int(ops.loc[ops["item"] == "total_multiply_adds", "value"].iloc[0])))
    if out_dir is not None:
        protocol = {"recorded_with": record_spec.label, "recorded_observations": len(result.observations),
                    "observations": et.n_observations, "repetitions": repetitions, "block_size": block_size,
                    "run_observations": et.n_run_observations, "gc_disabled_in_blocks": True, "rows": rows}
        meta = collect_metadata(
            scenario_name=compare.scenario_name(scenario, scenario_arg), scenario_text=compare.scenario_text(scenario),
            extra={"kind": "kernel_timing", "command": command, "overrides": overrides,
                   "enforcers": compare.enforcers_metadata(specs), "mu_s": compare.scenario_mu_s(scenario),
                   "timing_protocol": protocol},
        )
        with atomic_directory(out_dir) as stage:
            write_metadata(stage, meta)
            for name, file in TABLE_FILES.items():
                atomic_write_text(stage / file, tables[name].to_csv(index=False))
            kernel_samples_frame(et).to_parquet(stage / KERNEL_SAMPLES, index=False)
            samples = pd.DataFrame([(label, int(v)) for label, ns in et.python_call_ns.items() for v in ns],
                                   columns=["enforcer", "call_ns"])
            samples.to_parquet(stage / "timing_samples.parquet", index=False)
            atomic_write_text(Path(stage) / "report.md", kernel_markdown(tables, meta))
        _progress.phase(f"report written to {out_dir}")
        print(f"wrote {out_dir}/{KERNEL_CSV} and report.md")
    if tier is not None:
        table = kernel_budget_table(et) if tier.layer == "kernel" else python_budget_table(et)
        checks = _budgets.check_budgets(table, tier)
        print(_budgets.format_checks(checks, f"timing budgets, tier {tier.name} ({tier.layer} layer)"))
        return 1 if _budgets.failures(checks) else 0
    return 0


SCALING_CSV = "scaling.csv"
"""The timing table of ``grfbench scale`` (what ``grfbench reproduce`` checks)."""
SCALING_FILES = {"timing": SCALING_CSV, "fits": "fits.csv", "consistency": "consistency.csv", "mixed": "mixed.csv"}
RECORD_CONSTRAINTS = ("unilateral", "friction", "force_bound")
RECORD_FORCE_MAX_N = 1e9
"""The recorded run of ``grfbench scale`` has the force-bound rows at this ``F_max`` [N]: never binding (the motion is
the paper's), but its observations give the stance hips the mixed axis' bound needs."""


def run_scale(*, scenario_arg: str, sets: Sequence[str], enforcers_arg: str | None, mpc_enforcers_arg: str,
              option_args: Sequence[str], out: str, repetitions: int, max_observations: int, block_size: int,
              horizons: Sequence[int], progress: bool, command: str, figures: bool = True) -> int:
    """The ``scale`` command (:mod:`bench.timing.scaling`): returns 0, or 1 if a consistency check failed."""
    from bench.loop.enforcers import parse_enforcers
    from bench.report import markdown_table
    from bench.report.scaling import consistency_lines, mixed_headline
    from bench.runs import compare
    from bench.store.atomic import check_writable_dir
    from bench.store.metadata import collect_metadata
    from bench.timing import scaling
    from governors.mpc import check_horizon

    scenario, overrides = compare.load_scenario_with_sets(scenario_arg, sets)
    if scenario.pyramid_faces != 4 or scenario.pyramid != "outer":
        raise InputError("--set model.pyramid_faces / model.pyramid", f"{scenario.pyramid_faces} {scenario.pyramid}",
                         "the paper's four-face outer pyramid in the recorded run "
                         "(the scaling sets every pyramid itself)")
    specs = parse_enforcers(enforcers_arg, option_args)
    mpc_specs = parse_enforcers(mpc_enforcers_arg, [o for o in option_args if o.startswith("mpc.")],
                                field="--mpc-enforcers")
    if any(s.name != "mpc" for s in mpc_specs):
        raise InputError("--mpc-enforcers", mpc_enforcers_arg, "MPC backends only (mpc or mpc:SOLVER)")
    if any("horizon" in s.options for s in mpc_specs):
        raise InputError("--option", "mpc.horizon", "no horizon option (the horizon axis sets it: --horizons)")
    for horizon in horizons:  # before the recorded run: an MPC would refuse it only when the axis reaches it
        check_horizon(horizon, field="--horizons")
    out_dir = check_writable_dir(out)
    reference = next((s for s in specs if s.label == "erg"), specs[0])
    what = f"scale {compare.scenario_name(scenario, scenario_arg)}"
    _progress.phase(f"{what}: recording the {reference.label} run ...")
    # recorded with the force-bound rows present but never binding, so that the observations give the stance hips
    # (the mixed axis) and the motion is the paper's; the pyramid and horizon axes replay them with the bound off
    recording = scenario.with_overrides({"model.constraints": list(RECORD_CONSTRAINTS),
                                         "model.force_max_N": RECORD_FORCE_MAX_N})
    result = compare.harness()[2](recording, reference.make(), record_observations=True)
    if not result.observations:
        raise InputError("--scenario", scenario_arg, "a scenario whose run records observations")
    options = {s.name: {k: v for k, v in s.options.items() if k != "solver"} for s in specs}
    _progress.phase(f"scaling: {len(specs)} enforcers on {len(scaling.PYRAMIDS)} pyramids, {len(mpc_specs)} MPC "
                    f"backends on horizons {', '.join(str(h) for h in horizons)} ...")
    measured = scaling.scale(result.observations, [s.label for s in specs], [s.label for s in mpc_specs],
                             scenario.ground.mu_s, max_observations=max_observations, repetitions=repetitions,
                             block_size=block_size, horizons=horizons, options=options, progress=progress)
    for what, error in measured.errors.items():
        print(f"grfbench: warning: {what} failed: {' '.join(error.split())}", file=sys.stderr)
    print(markdown_table(measured.fits))
    if not measured.mixed.empty:
        print(markdown_table(measured.mixed))
        print(mixed_headline(measured))
    for line in consistency_lines(measured.consistency):
        print(line)
    protocol = {"recorded_with": reference.label, "recorded_observations": len(result.observations),
                "observations": min(len(result.observations), max_observations), "repetitions": repetitions,
                "block_size": block_size, "horizons": list(horizons),
                "pyramids": [list(p) for p in scaling.PYRAMIDS], "mixed_faces": list(scaling.MIXED_FACES),
                "mixed_force_max_N": measured.force_max_N,
                "mixed_force_max_rule": "median over the observations of the target's largest TIP axial stance force",
                "recorded_force_max_N": RECORD_FORCE_MAX_N}
    meta = collect_metadata(
        scenario_name=compare.scenario_name(scenario, scenario_arg), scenario_text=compare.scenario_text(scenario),
        extra={"kind": "scaling", "command": command, "overrides": overrides,
               "enforcers": {**compare.enforcers_metadata(specs),
                             **{f"{k} (horizon axis)": v for k, v in compare.enforcers_metadata(mpc_specs).items()}},
               "mu_s": compare.scenario_mu_s(scenario), "timing_protocol": protocol},
    )
    _write_scale(out_dir, measured, meta, scenario.name, figures)
    _progress.phase(f"report written to {out_dir}")
    print(f"wrote {out_dir}/{SCALING_CSV} and report.md")
    checked = measured.consistency["ok"].dropna()
    return 0 if bool(checked.astype(bool).all()) else 1


def _write_scale(out_dir: Any, measured: Any, meta: Any, scenario_name: str, figures: bool) -> None:
    """The result directory of ``grfbench scale``: the tables, the figures and ``report.md``."""
    from bench.report.figures import save
    from bench.report.scaling import figure_scaling, scaling_markdown
    from bench.report.writer import write_metadata
    from bench.store.atomic import atomic_directory, atomic_write_text

    _progress.phase("report and figures ..." if figures else "report ...")
    with atomic_directory(out_dir) as stage:
        write_metadata(stage, meta)
        for name, file in SCALING_FILES.items():
            atomic_write_text(stage / file, getattr(measured, name).to_csv(index=False))
        drawn = {}
        if figures:
            (stage / "figures").mkdir()
            for axis, file, title in (("pyramid", "scale_rows.png", "time against constraint rows"),
                                      ("horizon", "scale_horizon.png", "MPC time against horizon"),
                                      ("mixed", "scale_mixed.png", "time against mixed rows")):
                if (measured.timing["axis"] == axis).any():
                    save(figure_scaling(measured.timing, measured.fits, axis, f"{scenario_name}: {title}"),
                         stage / "figures" / file)
                    drawn[axis] = f"figures/{file}"
        atomic_write_text(Path(stage) / "report.md", scaling_markdown(measured, meta, drawn))
