"""``grfbench time --kernel``: record a run, measure every layer (:mod:`bench.kernel_timing`), print and
write the tables, the samples and ``report.md``; optionally check a kernel budget tier.

Output directory (``--out``, replaced atomically like every result directory):

* ``kernel.csv``, ``layers.csv``, ``split.csv``, ``worst_case.csv``, ``deadlines.csv``, ``erg_operations.csv``:
  the tables of :mod:`bench.embedded_tables`;
* ``kernel_samples.parquet``: every timed kernel step (``enforcer``, ``call_ns``, ``code``, ``count``);
  ``timing_samples.parquet``: every timed Python call (the replay's samples);
* ``metadata.json`` (kind ``kernel_timing``, the protocol, the fingerprint) and ``report.md``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Sequence

import pandas as pd

from plant.exceptions import InputError

from . import embedded_tables as _tables
from .kernel_timing import EmbeddedTiming, embedded_timing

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
    frame = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["enforcer", "call_ns", "code", "count"])
    frame["enforcer"] = frame["enforcer"].astype("string")
    return frame


def kernel_budget_table(et: EmbeddedTiming) -> pd.DataFrame:
    """The kernel layer as a :func:`bench.replay.timing_table` (what :func:`bench.budgets.check_budgets` reads)."""
    from .replay import timing_table

    return timing_table({label: s.ns for label, s in et.kernel.items()}, {}, reference="erg")


def python_budget_table(et: EmbeddedTiming) -> pd.DataFrame:
    """The Python-call layer as a :func:`bench.replay.timing_table`."""
    from .replay import timing_table

    return timing_table(et.python_call_ns, et.errors, reference="erg")


def run_kernel_timing(*, scenario_arg: str, sets: Sequence[str], enforcers_arg: str | None, option_args: Sequence[str],
                      out: str | None, repetitions: int, max_observations: int, block_size: int,
                      run_observations: int | None, record_with: str | None, progress: bool, command: str,
                      tier: Any = None) -> int:
    """The ``time --kernel`` command; returns its exit status (1 if the budget ``tier`` fails)."""
    from . import budgets as _budgets
    from .compare import enforcers_metadata, harness, load_scenario_with_sets, scenario_mu_s, scenario_name, scenario_text
    from .enforcers import parse_enforcers, reference_label
    from .report import markdown_table
    from .report.embedded import LAYERS_HEADERS, KERNEL_HEADERS, erg_target_sentence, kernel_markdown
    from .report.writer import write_metadata
    from .results import atomic_directory, atomic_write_text, check_writable_dir, collect_metadata

    scenario, overrides = load_scenario_with_sets(scenario_arg, sets)
    specs = parse_enforcers(enforcers_arg, option_args)
    out_dir = check_writable_dir(out) if out else None
    record_label = record_with or reference_label(specs)
    record_spec = next((s for s in specs if s.label == record_label), None) or parse_enforcers(record_label)[0]
    result = harness()[2](scenario, record_spec.make(), record_observations=True)
    if not result.observations:
        raise InputError("--scenario", scenario_arg, "a scenario whose run records observations")
    et = embedded_timing(result.observations, {s.label: s.make for s in specs}, max_observations=max_observations,
                         repetitions=repetitions, block_size=block_size, max_run_observations=run_observations,
                         progress=progress)
    for label, error in et.errors.items():
        print(f"grfbench: warning: {label} failed: {' '.join(error.split())}", file=sys.stderr)
    tables = tables_of(et)
    print(f"kernel timing: {et.n_observations} observations of the {record_spec.label} run, {repetitions} repetitions, "
          f"blocks of {block_size}, interleaved; per-run counts over {et.n_run_observations} observations")
    print(markdown_table(tables["kernel"][list(KERNEL_HEADERS)], KERNEL_HEADERS))
    print()
    print(markdown_table(tables["layers"][list(LAYERS_HEADERS)], LAYERS_HEADERS))
    print()
    print(erg_target_sentence(tables["kernel"]))
    if out_dir is not None:
        protocol = {"recorded_with": record_spec.label, "recorded_observations": len(result.observations),
                    "observations": et.n_observations, "repetitions": repetitions, "block_size": block_size,
                    "run_observations": et.n_run_observations, "gc_disabled_in_blocks": True}
        meta = collect_metadata(
            scenario_name=scenario_name(scenario, scenario_arg), scenario_text=scenario_text(scenario),
            extra={"kind": "kernel_timing", "command": command, "overrides": overrides,
                   "enforcers": enforcers_metadata(specs), "mu_s": scenario_mu_s(scenario), "timing_protocol": protocol},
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
        print(f"wrote {out_dir}/{KERNEL_CSV} and report.md")
    if tier is not None:
        table = kernel_budget_table(et) if tier.layer == "kernel" else python_budget_table(et)
        checks = _budgets.check_budgets(table, tier)
        print(_budgets.format_checks(checks, f"timing budgets, tier {tier.name} ({tier.layer} layer)"))
        return 1 if _budgets.failures(checks) else 0
    return 0
