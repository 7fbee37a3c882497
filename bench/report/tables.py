"""The report's tables: Markdown and LaTeX from a DataFrame, number formatting, which columns each table shows.

Everything is in ``summary.csv`` / ``timing.csv`` / ``sweep.csv``; the header mappings here choose the
columns a report shows and their headers (each name is a declared column: :mod:`bench.store.summary`,
:mod:`bench.analysis.metrics`; tested).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
import pandas as pd


def format_value(value: Any, digits: int = 3) -> str:
    """A table cell: ``digits`` significant digits, ``yes``/``no``, ``–`` for missing; ``|`` escaped."""
    if value is None or value is pd.NA:
        return "–"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        if math.isnan(value):
            return "–"
        if value == 0:
            return "0"
        if abs(value) >= 10 ** digits or abs(value) < 10 ** -(digits - 1):
            return f"{value:.{digits - 1}e}" if abs(value) < 1e-2 else f"{value:.0f}"
        return f"{value:.{digits}g}"
    return str(value).replace("|", "\\|")


def markdown_table(frame: pd.DataFrame, headers: Mapping[str, str] | None = None) -> str:
    """A GitHub Markdown table of ``frame`` (columns renamed by ``headers``), numbers to 3 significant digits."""
    headers = dict(headers or {})
    names = [headers.get(c, c) for c in frame.columns]
    lines = ["| " + " | ".join(names) + " |",
             "|" + "|".join(":--" if i == 0 else "--:" for i in range(len(names))) + "|"]
    for record in frame.itertuples(index=False):
        lines.append("| " + " | ".join(format_value(v) for v in record) + " |")
    return "\n".join(lines)


def _latex_escape(text: str) -> str:
    for a, b in (("\\", r"\textbackslash{}"), ("_", r"\_"), ("%", r"\%"), ("&", r"\&"), ("#", r"\#"), ("$", r"\$")):
        text = text.replace(a, b)
    return text


def latex_table(frame: pd.DataFrame, headers: Mapping[str, str], caption: str, label: str) -> str:
    """A booktabs ``table`` environment of ``frame`` (only the columns in ``headers``, in their order)."""
    cols = [c for c in headers if c in frame.columns]
    spec = "l" + "r" * (len(cols) - 1)
    out = [
        r"\begin{table}[t]",
        r"  \centering",
        f"  \\caption{{{_latex_escape(caption)}}}",
        f"  \\label{{{label}}}",
        f"  \\begin{{tabular}}{{{spec}}}",
        r"    \toprule",
        "    " + " & ".join(headers[c] for c in cols) + r" \\",
        r"    \midrule",
    ]
    for record in frame[cols].itertuples(index=False):
        out.append("    " + " & ".join(_latex_escape(format_value(v)) for v in record) + r" \\")
    out += [r"    \bottomrule", r"  \end{tabular}", r"\end{table}", ""]
    return "\n".join(out)


#: Summary columns shown in the report (name -> header). Everything is in summary.csv.
SUMMARY_HEADERS: dict[str, str] = {
    "enforcer": "enforcer",
    "status": "status",
    "fell": "fell",
    "distance_m": "distance [m]",
    "mean_speed_mps": "mean speed [m/s]",
    "speed_rmse_mps": "speed RMSE [m/s]",
    "model_violation_steps": "model viol. steps",
    "model_violation_max_N": "model viol. max [N]",
    "model_unknown_steps": "model unknown steps",
    "actual_violation_steps": "actual viol. steps",
    "actual_violation_max_N": "actual viol. max [N]",
    "sliding_distance_m": "sliding [m]",
    "friction_limit_steps": "friction-limit steps",
    "friction_ratio_max": "max friction ratio",
    "scuff_distance_m": "scuff [m]",
    "slip_distance_m": "foot motion [m]",
    "compute_median_us": "in-loop median [us]",
    "compute_p99_us": "in-loop p99 [us]",
    "loop": "loop",
    "fallbacks": "fallbacks",
    "realtime_factor": "real-time factor",
}

TIMING_HEADERS: dict[str, str] = {
    "enforcer": "enforcer",
    "calls": "calls",
    "median_us": "median [us]",
    "p95_us": "p95 [us]",
    "p99_us": "p99 [us]",
    "max_us": "max [us]",
    "median_ratio_to_ref": "median / ERG",
    "p99_ratio_to_ref": "p99 / ERG",
    "status": "status",
}

LATEX_SUMMARY_HEADERS: dict[str, str] = {
    "enforcer": "Enforcer",
    "fell": "Fell",
    "distance_m": "Distance [m]",
    "speed_rmse_mps": "Speed RMSE [m/s]",
    "model_violation_steps": "Model viol. [steps]",
    "actual_violation_steps": "Actual viol. [steps]",
    "actual_violation_max_N": "Max actual viol. [N]",
    "sliding_distance_m": "Sliding [m]",
    "friction_limit_steps": "Friction-limit [steps]",
}

LATEX_TIMING_HEADERS: dict[str, str] = {
    "enforcer": "Enforcer",
    "median_us": r"Median [$\mu$s]",
    "p95_us": r"p95 [$\mu$s]",
    "p99_us": r"p99 [$\mu$s]",
    "max_us": r"Max [$\mu$s]",
    "median_ratio_to_ref": "Median / ERG",
}



#: Sweep metrics tabulated and plotted against the swept parameter (column -> label).
SWEEP_METRICS: dict[str, str] = {
    "model_violation_steps": "model violation steps (min h_w < 0)",
    "model_violation_max_N": "model violation max [N]",
    "actual_violation_max_N": "actual violation max [N]",
    "actual_violation_steps": "actual violation steps",
    "sliding_distance_m": "sliding distance of loaded stance feet [m]",
    "friction_limit_steps": "steps with a loaded stance foot at its friction limit",
    "slip_distance_m": "stance-foot motion (slip) [m]",
    "fell": "fell (1 = yes)",
    "speed_rmse_mps": "speed RMSE [m/s]",
}
"""Per-case metrics of a sweep, in the order of the report's tables and the sweep figure's panels."""

