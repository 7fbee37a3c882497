"""Writing a report: ``report.md``, ``summary.tex``, ``timing.csv`` and ``figures/`` of a result directory.

:func:`write_report` writes, into a result directory,

* ``report.md`` (:mod:`bench.report.text`): header table (version, date, CPU, git revision, packages),
  the summary table, the fair-timing table with ratios to the reference enforcer, the figures, the
  failures, a "Known limitations" section and the scenario file;
* ``timing.csv`` (the replay table) and ``summary.tex`` (both tables as LaTeX ``tabular``,
  :mod:`bench.report.tables`); ``summary.csv`` is written by the caller (:class:`bench.store.summary.ResultsTable`);
* ``figures/*.png`` (:mod:`bench.report.figures`): the paper's Figs. 4-7 for the reference enforcer, the
  GRF/constraint view of every enforcer side by side, every stance GRF in its friction pyramid's
  cross-section per enforcer (:mod:`bench.report.pyramid`), compute-time distributions on a log axis and,
  for a sweep, its metrics against the swept parameter;
* in ``report.md``, a link to each animation ``grfbench animate`` recorded in the metadata
  (:func:`bench.report.animate.report_block`).

Every file is written atomically and the figures directory is staged and swapped in whole.
:func:`regenerate` rebuilds the report of an existing directory from its stored files
(``grfbench report DIR``).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Mapping

import pandas as pd

from bench.loop.enforcers import REFERENCE_ENFORCER
from bench.report import animate as _animate
from bench.report import figures as _figures
from bench.report import pyramid as _pyramid
from bench.report.scene import scene_from_metadata
from bench.report.tables import LATEX_SUMMARY_HEADERS, LATEX_TIMING_HEADERS, latex_table
from bench.report.text import build_markdown
from bench.store.atomic import atomic_write_json, atomic_write_text, replace_subdirectory
from bench.store.columns import ResultsSchemaError
from bench.store.files import METADATA_FILE, SUMMARY_CSV, SWEEP_CSV, TIMING_CSV, TIMING_SAMPLES
from bench.store.logs import check_sweep_complete, read_log, read_parquet_checked, read_timing_csv
from bench.store.metadata import read_result_metadata
from bench.store.summary import ResultsTable
from plant.exceptions import InputError


def _write_figures(figures_dir: Path, specs: list[tuple[str, str, str, Any]]) -> list[tuple[str, str, str]]:
    written = []
    for section, name, caption, make in specs:
        fig = make()
        _figures.save(fig, figures_dir / name, crop=name == _pyramid.FIGURE_NAME)
        written.append((section, name, caption))
    return written


def write_report(
    out_dir: str | os.PathLike,
    *,
    summary: pd.DataFrame,
    logs: Mapping[str, pd.DataFrame],
    metadata: Mapping[str, Any],
    timing: pd.DataFrame | None = None,
    timing_samples: pd.DataFrame | None = None,
    timing_protocol: Mapping[str, Any] | None = None,
    sweep: pd.DataFrame | None = None,
    sweep_parameter: str | None = None,
    figures: bool = True,
) -> Path:
    """Write ``report.md``, ``summary.tex``, ``timing.csv`` and ``figures/`` into ``out_dir`` (which must exist).

    Parameters
    ----------
    summary : DataFrame
        The summary table (:meth:`bench.store.summary.ResultsTable.to_frame`); written by the caller.
    logs : mapping label -> DataFrame
        Per-enforcer logs (schema of :mod:`bench.analysis.schema`); may be empty (a sweep).
    metadata : mapping
        :func:`bench.store.metadata.collect_metadata` plus ``mu_s`` [-] (the friction bound drawn in the figures).
    timing, timing_samples, timing_protocol
        The replay's table, long-form samples and protocol (observations, repetitions, block_size,
        recorded_with), or None when no replay was run.
    sweep, sweep_parameter
        A sweep's table (one row per case, the parameter as a column) and the parameter's name.
    figures : bool
        Draw the figures (False: the report says they were skipped; ``figures/`` is left as it is).

    Returns
    -------
    Path
        The path of ``report.md``.
    """
    out = Path(out_dir)
    if not out.is_dir():
        raise InputError("out_dir", str(out_dir), "an existing directory")
    mu_s = metadata.get("mu_s")
    mu_s = float(mu_s) if mu_s is not None else None
    bound = mu_s if mu_s is not None else float("nan")
    ok_logs = {k: v for k, v in logs.items() if v is not None and len(v)}
    specs = _reference_figures(ok_logs, bound) + _comparison_figures(ok_logs, bound, metadata, figures, timing_samples)
    if sweep is not None and sweep_parameter is not None and len(sweep):
        specs.append(_sweep_figure(sweep, sweep_parameter))
    written = _draw_figures(out, specs) if figures else None
    if timing is not None:
        atomic_write_text(out / TIMING_CSV, timing.to_csv(index=False))
    _write_tex(out, summary, timing, metadata)
    text = build_markdown(
        metadata=metadata,
        summary=summary,
        timing=timing,
        figures=written,
        mu_s=mu_s,
        sweep=sweep,
        sweep_parameter=sweep_parameter,
        timing_protocol=timing_protocol,
        animation=_animate.report_block(metadata, out),
    )
    atomic_write_text(out / "report.md", text)
    return out / "report.md"


_FigureSpec = tuple[str, str, str, Any]
"""A figure of the report: ``(section title, file name, caption, function drawing it)``."""


def _reference_figures(ok_logs: Mapping[str, pd.DataFrame], bound: float) -> list[_FigureSpec]:
    """The paper's Figs. 4-7 for the reference enforcer (or the first logged one; none without logs)."""
    ref = REFERENCE_ENFORCER if REFERENCE_ENFORCER in ok_logs else (next(iter(ok_logs)) if ok_logs else None)
    if ref is None:
        return []
    log = ok_logs[ref]
    return [
        (f"{ref}: body states (paper Fig. 4)", f"states_{ref}.png",
         f"Body position, velocity (target dashed) and attitude, `{ref}`.",
         lambda: _figures.figure_states(log, f"{ref}: body states")),
        (
            f"{ref}: stance GRF and friction pyramid (paper Fig. 5)",
            f"grf_{ref}.png",
            "Tangential plant GRF of each foot in contact, with the friction-pyramid bounds +-mu_s u_z dashed, "
            f"`{ref}`.",
            lambda: _figures.figure_grf(log, bound, f"{ref}: stance GRF (mu_s = {bound:g})"),
        ),
        (
            f"{ref}: model constraint at target and command (paper Fig. 6)",
            f"constraints_{ref}.png",
            "TIP model constraint values: min over rows at the target (h_r) and at the applied command (h_w), and "
            f"h_w per row, `{ref}`.",
            lambda: _figures.figure_constraints(log, f"{ref}: h_r vs h_w"),
        ),
        (
            f"{ref}: target vs applied reference (paper Fig. 7)",
            f"reference_{ref}.png",
            f"Target reference x_r (dashed) and the applied reference x_w, `{ref}`.",
            lambda: _figures.figure_reference(log, f"{ref}: target vs applied reference"),
        ),
    ]


def _comparison_figures(ok_logs: Mapping[str, pd.DataFrame], bound: float, metadata: Mapping[str, Any], figures: bool,
                        timing_samples: pd.DataFrame | None) -> list[_FigureSpec]:
    """Every enforcer side by side: GRF and constraints, the path from above (a reference that leaves the line), the
    stance GRF in the friction pyramid (only when the figures are drawn: its caption counts the points), the
    compute-time distributions."""
    specs: list[_FigureSpec] = []
    if ok_logs:
        specs.append((
            "Every enforcer: friction ratio, model constraint, actual violation",
            "compare_grf.png",
            "Per enforcer (columns): the actual friction ratio max(|u_x|,|u_y|)/u_z of the stance feet (mu_s dashed), "
            "the model constraint min h_w (min h_r faint) and the actual violation.",
            lambda: _figures.figure_compare(ok_logs, bound, "GRF and constraints, every enforcer"),
        ))
    if ok_logs and any(_figures.leaves_the_line(log) for log in ok_logs.values()):
        specs.append((
            "Every enforcer: the path from above",
            "top_view.png",
            "Top view per enforcer: the reference along the path (dashed), the body's CoM and the stance feet at the "
            "start of every step; a cross marks the last row (where a fall stopped the run).",
            lambda: _figures.figure_top_view(ok_logs, "The path from above, every enforcer"),
        ))
    if ok_logs and figures:
        scene = scene_from_metadata(metadata)
        pyramid = {name: _pyramid.run_points(log, scene) for name, log in ok_logs.items()}
        title = f"Stance GRF in the friction pyramid (mu_s = {scene.mu_s:g})"
        specs.append((
            "Every enforcer: stance GRF in the friction pyramid",
            _pyramid.FIGURE_NAME,
            _pyramid.caption(pyramid),
            lambda: _pyramid.figure_pyramid(ok_logs, scene, title, pyramid),
        ))
    if ok_logs or (timing_samples is not None and len(timing_samples)):
        specs.append((
            "Compute time per enforcer call",
            "compute_times.png",
            "Distribution of the time per enforcer call (log axis): on the replayed observations and in each closed "
            "loop.",
            lambda: _figures.figure_compute_times(timing_samples, ok_logs, "Compute time per call"),
        ))
    return specs


def _sweep_figure(sweep: pd.DataFrame, sweep_parameter: str) -> _FigureSpec:
    """A sweep's metrics against the swept parameter."""
    return (
        f"Sweep over {sweep_parameter}",
        "sweep.png",
        f"Model violation steps, actual violation, fall and speed error against {sweep_parameter}, one line per "
        "enforcer.",
        lambda: _figures.figure_sweep(sweep, sweep_parameter, f"Sweep over {sweep_parameter}"),
    )


def _draw_figures(out: Path, specs: list[_FigureSpec]) -> list[tuple[str, str, str]]:
    """Draw ``specs`` into a staging directory swapped in for ``out/figures`` whole; the ``(section, file name,
    caption)`` of each."""
    staging = Path(tempfile.mkdtemp(prefix=".figures.staging-", dir=out))
    try:
        written = _write_figures(staging, specs)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    replace_subdirectory(staging, out / "figures")
    return written


def _write_tex(out: Path, summary: pd.DataFrame, timing: pd.DataFrame | None, metadata: Mapping[str, Any]) -> None:
    """``summary.tex``: the summary table and, with a replay, the timing table, as LaTeX ``tabular``."""
    scenario = metadata.get("scenario", "")
    version, date = metadata.get("grfbench_version", ""), metadata.get("date_utc", "")
    tex = [f"% grfbench {version}, {date}, scenario {scenario}", ""]
    tex.append(latex_table(summary, LATEX_SUMMARY_HEADERS, f"Closed-loop results, scenario {scenario}.",
                           "tab:grfbench-summary"))
    if timing is not None:
        tex.append(latex_table(timing, LATEX_TIMING_HEADERS, "Time per enforcer call on replayed observations.",
                               "tab:grfbench-timing"))
    atomic_write_text(out / "summary.tex", "\n".join(tex))


def regenerate(directory: str | os.PathLike) -> Path:
    """Rebuild the report of a result directory from its stored files (``grfbench report DIR``).

    Reads ``metadata.json``, ``summary.csv`` (or ``sweep.csv``), ``logs/*.parquet`` (checked against the
    schema), ``timing.csv`` and ``timing_samples.parquet`` when present.
    """
    where = Path(directory)
    metadata = read_result_metadata(directory)
    if metadata.get("kind") == "sweep":
        sweep = ResultsTable.load(where / SWEEP_CSV).to_frame()
        check_sweep_complete(sweep, metadata, where / SWEEP_CSV)
        summary = sweep
        param = metadata.get("sweep_parameter")
        return write_report(where, summary=summary, logs={}, metadata=metadata, sweep=sweep, sweep_parameter=param)
    summary = ResultsTable.load(where / SUMMARY_CSV).to_frame()
    logs = {}
    for label in summary["enforcer"]:
        path = where / "logs" / f"{label}.parquet"
        if path.is_file():
            logs[str(label)] = read_log(path)
    timing = None
    if (where / TIMING_CSV).is_file():
        timing = read_timing_csv(where / TIMING_CSV)
    samples = None
    if (where / TIMING_SAMPLES).is_file():
        samples = read_parquet_checked(where / TIMING_SAMPLES)
        if not {"enforcer", "call_ns"} <= set(samples.columns):
            raise ResultsSchemaError(f"{where / TIMING_SAMPLES}: expected the columns enforcer, call_ns")
    return write_report(
        where,
        summary=summary,
        logs=logs,
        metadata=metadata,
        timing=timing,
        timing_samples=samples,
        timing_protocol=metadata.get("timing_protocol"),
    )


def write_metadata(directory: str | os.PathLike, metadata: Mapping[str, Any]) -> None:
    """Write ``metadata.json`` atomically."""
    atomic_write_json(Path(directory) / METADATA_FILE, dict(metadata))

