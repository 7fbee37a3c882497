"""Comparison reports: Markdown (in the manner of qpbenchmark), figures, ``summary.tex``.

One module per job (qpbenchmark keeps its report apart from its plots):

* :mod:`bench.report.tables`: Markdown and LaTeX tables, number formatting, the columns each table shows;
* :mod:`bench.report.figures`: the figures (the paper's Figs. 4-7, every enforcer, compute times, sweeps);
* :mod:`bench.report.pyramid`: the friction-pyramid figure (every stance GRF in its pyramid's cross-section,
  per enforcer) and the counts of its caption;
* :mod:`bench.report.text`: the text of ``report.md``; what it says about a scenario comes from the
  scenario (its ``[report]`` table and values) or the results, never from code naming a scenario;
* :mod:`bench.report.writer`: :func:`write_report` (every file, atomically) and :func:`regenerate`
  (``grfbench report DIR``).

The names below are the package's interface (``from bench import report; report.write_report(...)``).
"""

from bench.loop.enforcers import REFERENCE_ENFORCER
from bench.report.figures import (
    figure_compare,
    figure_compute_times,
    figure_constraints,
    figure_grf,
    figure_reference,
    figure_states,
    figure_sweep,
)
from bench.report.tables import (
    LATEX_SUMMARY_HEADERS,
    LATEX_TIMING_HEADERS,
    SUMMARY_HEADERS,
    SWEEP_METRICS,
    TIMING_HEADERS,
    format_value,
    latex_table,
    markdown_table,
)
from bench.report.text import KNOWN_LIMITATIONS, binding_note, build_markdown, contact_model_note, scenario_of
from bench.report.writer import regenerate, write_metadata, write_report
from bench.store.files import SUMMARY_CSV, SWEEP_CSV, TIMING_CSV, TIMING_SAMPLES

__all__ = [
    "REFERENCE_ENFORCER", "SUMMARY_CSV", "SWEEP_CSV", "TIMING_CSV", "TIMING_SAMPLES",
    "figure_compare", "figure_compute_times", "figure_constraints", "figure_grf", "figure_reference",
    "figure_states", "figure_sweep",
    "LATEX_SUMMARY_HEADERS", "LATEX_TIMING_HEADERS", "SUMMARY_HEADERS", "SWEEP_METRICS", "TIMING_HEADERS",
    "format_value", "latex_table", "markdown_table",
    "KNOWN_LIMITATIONS", "binding_note", "build_markdown", "contact_model_note", "scenario_of",
    "regenerate", "write_metadata", "write_report",
]
