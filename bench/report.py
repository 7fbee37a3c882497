"""Comparison reports: Markdown (in the manner of qpbenchmark), figures, ``summary.csv`` / ``summary.tex``.

:func:`write_report` writes, into a result directory,

* ``report.md``: header table (version, date, CPU, git revision, packages), the summary
  table, the fair-timing table with ratios to the ERG, the figures, the failures, a
  "Known limitations" section and the scenario file;
* ``summary.csv`` (the :class:`bench.results.ResultsTable`), ``timing.csv`` (the replay
  table), ``summary.tex`` (both tables as LaTeX ``tabular``);
* ``figures/*.png``: the paper's Figs. 4-7 for the ERG (states; stance GRF with the friction
  pyramid bounds dashed; ``h_r`` vs ``h_w``; target vs applied reference), the GRF/constraint
  view of every enforcer side by side, compute-time distributions on a log axis and, for a
  sweep, violation / fall / speed error against the swept parameter.

Every file is written atomically and the figures directory is staged and swapped in whole.
:func:`regenerate` rebuilds the report of an existing directory from its stored files
(``grfbench report DIR``).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from plant.exceptions import InputError
from plant.state import LEG_NAMES

from .enforcers import REFERENCE_ENFORCER
from .results import (
    METADATA_FILE,
    ResultsTable,
    atomic_write_json,
    atomic_write_text,
    ResultsSchemaError,
    check_sweep_complete,
    read_log,
    read_metadata,
    read_parquet_checked,
    read_timing_csv,
    replace_subdirectory,
)


#: Files of a result directory.
SUMMARY_CSV = "summary.csv"
TIMING_CSV = "timing.csv"
TIMING_SAMPLES = "timing_samples.parquet"
SWEEP_CSV = "sweep.csv"

_FIG_DPI = 110


# ============================================================ tables (text)
def _fmt(value: Any, digits: int = 3) -> str:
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
    lines = ["| " + " | ".join(names) + " |", "|" + "|".join(":--" if i == 0 else "--:" for i in range(len(names))) + "|"]
    for record in frame.itertuples(index=False):
        lines.append("| " + " | ".join(_fmt(v) for v in record) + " |")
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
        out.append("    " + " & ".join(_latex_escape(_fmt(v)) for v in record) + r" \\")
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


# =================================================================== figures
def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _contact_mask(log: pd.DataFrame, leg: str) -> np.ndarray:
    return log[f"grf_{leg}_z"].to_numpy() > 1e-9


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=_FIG_DPI, bbox_inches="tight")
    _pyplot().close(fig)


def figure_states(log: pd.DataFrame, title: str):
    """Paper Fig. 4: body position, velocity (target dashed) and attitude against time."""
    plt = _pyplot()
    t = log["time_s"].to_numpy()
    fig, axes = plt.subplots(3, 3, figsize=(11, 7), sharex=True)
    for j, ax_name in enumerate("xyz"):
        ax = axes[0, j]
        ax.plot(t, log[f"p_{ax_name}"], label="plant")
        ax.plot(t, log[f"xr_p{ax_name}"], "--", label="target $x_r$")
        ax.set_ylabel(f"$p_{ax_name}$ [m]")
        ax = axes[1, j]
        ax.plot(t, log[f"v_{ax_name}"], label="plant")
        ax.plot(t, log[f"xr_v{ax_name}"], "--", label="target $x_r$")
        ax.set_ylabel(f"$v_{ax_name}$ [m/s]")
    for j, (col, name) in enumerate((("roll_rad", "roll"), ("pitch_rad", "pitch"), ("yaw_rad", "yaw"))):
        ax = axes[2, j]
        ax.plot(t, np.degrees(log[col].to_numpy()))
        ax.set_ylabel(f"{name} [deg]")
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def figure_grf(log: pd.DataFrame, mu_s: float, title: str):
    """Paper Fig. 5: tangential stance GRF of every foot with the friction-pyramid bounds ``+-mu_s u_z`` dashed."""
    plt = _pyplot()
    t = log["time_s"].to_numpy()
    fig, axes = plt.subplots(len(LEG_NAMES), 2, figsize=(11, 8), sharex=True)
    for i, leg in enumerate(LEG_NAMES):
        contact = _contact_mask(log, leg)
        bound = np.where(contact, mu_s * log[f"grf_{leg}_z"].to_numpy(), np.nan)
        for j, comp in enumerate("xy"):
            ax = axes[i, j]
            u = np.where(contact, log[f"grf_{leg}_{comp}"].to_numpy(), np.nan)
            ax.plot(t, u, lw=1.0, label=f"$u_{comp}$ (plant)")
            ax.plot(t, bound, "k--", lw=0.8, label=r"$\pm\mu_s u_z$")
            ax.plot(t, -bound, "k--", lw=0.8)
            ax.set_ylabel(f"{leg} $u_{comp}$ [N]")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def figure_constraints(log: pd.DataFrame, title: str):
    """Paper Fig. 6: TIP model constraint values at the target (``h_r``) and at the command (``h_w``)."""
    plt = _pyplot()
    t = log["time_s"].to_numpy()
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    ax = axes[0]
    ax.plot(t, log["h_r_min"], lw=1.0, label=r"$\min_k h_{r,k}$ (target)")
    ax.plot(t, log["h_w_min"], lw=1.0, label=r"$\min_k h_{w,k}$ (applied)")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel("min over rows [N]")
    ax.legend(loc="best", fontsize=8)
    ax = axes[1]
    for k in range(10):
        ax.plot(t, log[f"h_w_{k}"], lw=0.6, label=f"$h_{{w,{k}}}$")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_ylabel("$h_w$ per row [N]")
    ax.set_xlabel("time [s]")
    ax.legend(loc="upper right", fontsize=6, ncol=5)
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def figure_reference(log: pd.DataFrame, title: str):
    """Paper Fig. 7: target reference ``x_r`` against the applied reference ``x_w``."""
    plt = _pyplot()
    t = log["time_s"].to_numpy()
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True)
    labels = {"px": "$p_x$ [m]", "py": "$p_y$ [m]", "pz": "$p_z$ [m]", "vx": "$v_x$ [m/s]", "vy": "$v_y$ [m/s]", "vz": "$v_z$ [m/s]"}
    for k, comp in enumerate(("px", "py", "pz", "vx", "vy", "vz")):
        ax = axes[k // 3, k % 3]
        ax.plot(t, log[f"xr_{comp}"], "--", label="target $x_r$")
        ax.plot(t, log[f"xw_{comp}"], lw=1.0, label="applied $x_w$")
        ax.set_ylabel(labels[comp])
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def figure_compare(logs: Mapping[str, pd.DataFrame], mu_s: float, title: str):
    """The GRF/constraint view of every enforcer side by side (one column each).

    Rows: actual friction ratio of the stance feet (``mu_s`` dashed), the model constraint
    (``min h_w``, ``min h_r`` faint) and the actual violation.
    """
    plt = _pyplot()
    names = list(logs)
    fig, axes = plt.subplots(3, len(names), figsize=(3.3 * len(names) + 1, 7.5), sharex=True, sharey="row", squeeze=False)
    for j, name in enumerate(names):
        log = logs[name]
        t = log["time_s"].to_numpy()
        ratio = np.fmax(log["friction_ratio_1"].to_numpy(), log["friction_ratio_2"].to_numpy())
        ax = axes[0, j]
        ax.plot(t, ratio, lw=0.8)
        ax.axhline(mu_s, color="k", ls="--", lw=0.8, label=r"$\mu_s$")
        ax.set_ylim(0.0, max(3.0 * mu_s, 1e-3))
        ax.set_title(name)
        ax = axes[1, j]
        ax.plot(t, log["h_r_min"], lw=0.6, alpha=0.5, label=r"$\min h_r$")
        ax.plot(t, log["h_w_min"], lw=0.9, label=r"$\min h_w$")
        ax.axhline(0.0, color="k", lw=0.8)
        ax = axes[2, j]
        ax.plot(t, np.fmax(log["violation_1_N"].to_numpy(), log["violation_2_N"].to_numpy()), lw=0.8, color="C3")
        ax.set_xlabel("time [s]")
    axes[0, 0].set_ylabel("actual friction ratio [-]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[1, 0].set_ylabel("model constraint [N]")
    axes[1, 0].legend(loc="lower right", fontsize=8)
    axes[2, 0].set_ylabel("actual violation [N]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def figure_compute_times(replay_samples: pd.DataFrame | None, logs: Mapping[str, pd.DataFrame], title: str):
    """Distributions of per-call compute time on a log axis: replayed (fair) and in-loop."""
    plt = _pyplot()
    panels = []
    if replay_samples is not None and len(replay_samples):
        panels.append(("replayed observations (fair timing)", {n: g["call_ns"].to_numpy() for n, g in replay_samples.groupby("enforcer", sort=False)}))
    if logs or not panels:
        panels.append(("in the closed loop", {n: log["compute_ns"].to_numpy() for n, log in logs.items()}))
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4), squeeze=False, sharex=True)
    all_us = np.concatenate([np.asarray(v, float) / 1e3 for _, d in panels for v in d.values() if len(v)] or [np.array([1.0])])
    all_us = all_us[all_us > 0]
    lo, hi = (max(all_us.min(), 1e-2), all_us.max()) if all_us.size else (0.1, 10.0)
    bins = np.logspace(np.log10(lo) - 0.05, np.log10(max(hi, lo * 10)) + 0.05, 80)
    for ax, (name, data) in zip(axes[0], panels):
        for label, ns in data.items():
            us = np.asarray(ns, float) / 1e3
            us = us[us > 0]
            if us.size:
                ax.hist(us, bins=bins, histtype="step", weights=np.full(us.size, 1.0 / us.size), lw=1.2, label=f"{label} (median {np.median(us):.3g} us)")
        ax.set_xscale("log")
        ax.set_xlabel("time per enforcer call [us]")
        ax.set_ylabel("fraction of calls per bin")
        ax.set_title(name)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


#: Sweep metrics plotted against the swept parameter (column -> axis label).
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


def figure_sweep(sweep: pd.DataFrame, parameter: str, title: str):
    """Violation / fall / speed error against the swept ``parameter``, one line per enforcer."""
    plt = _pyplot()
    ncols = 4
    nrows = -(-len(SWEEP_METRICS) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.6 * ncols, 3.2 * nrows), squeeze=False)
    for ax in axes.ravel()[len(SWEEP_METRICS):]:
        ax.set_visible(False)
    for ax, (metric, label) in zip(axes.ravel(), SWEEP_METRICS.items()):
        for name, group in sweep.groupby("enforcer", sort=False):
            g = group.sort_values(parameter)
            y = pd.to_numeric(g[metric].astype("object").where(g[metric].notna(), np.nan), errors="coerce").astype(float)
            ax.plot(g[parameter].to_numpy(float), y.to_numpy(), "o-", ms=3, label=str(name))
        if metric == "fell":
            ax.set_ylim(-0.05, 1.05)
            ax.set_yticks([0, 1], ["no", "yes"])
        ax.set_xlabel(parameter)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


# ==================================================================== report
def _header_table(metadata: Mapping[str, Any], mu_s: float | None) -> str:
    packages = metadata.get("packages", {})
    rows = [
        ("grfbench version", metadata.get("grfbench_version", "unknown")),
        ("Date (UTC)", metadata.get("date_utc", "unknown")),
        ("CPU", f"{metadata.get('cpu', 'unknown')} ({metadata.get('cpu_count', '?')} logical cores)"),
        ("Git revision", metadata.get("git_revision", "unknown")),
        ("Python", metadata.get("python", "unknown")),
        ("Platform", metadata.get("platform", "unknown")),
        ("Scenario", f"`{metadata.get('scenario', '?')}`" + (f" (mu_s = {mu_s:g})" if mu_s is not None else "")),
    ]
    overrides = metadata.get("overrides") or {}
    if overrides:
        rows.append(("Overrides", ", ".join(f"`{k}={v}`" for k, v in overrides.items())))
    rows += [(name, version) for name, version in packages.items()]
    lines = ["| | |", "|:--|:--|"] + [f"| {k} | {str(v).replace('|', '/')} |" for k, v in rows]
    return "\n".join(lines)


KNOWN_LIMITATIONS = (
    "Timings were taken on the machine named in the header, which may be shared and loaded: "
    "absolute microseconds vary between runs; the ratios of the fair-timing table, measured "
    "interleaved in one process, are the robust figures.",
    "Per-call times include the Python call overhead and the enforcer's own wrapper code "
    "(building the constraint rows, copying arrays), not only the solver; the solver-internal "
    "time is in `solver_internal_median_us` of summary.csv where the solver reports it.",
    "In-loop times (summary table) come from different closed loops, one per enforcer; only "
    "the replayed timing feeds every enforcer the same observations. The replayed sequence "
    "is the reference enforcer's run (the ERG's when it is available), subsampled evenly "
    "when longer than the replay cap, so every enforcer is timed on states the ERG produced.",
    "The model constraint values (`h_r`, `h_w`) are those of the TIP model, computed by the "
    "harness for every enforcer alike; the actual violation is measured on the plant's "
    "contact forces, which the TIP model does not describe exactly (leg dynamics, compliant "
    "ground, four-foot phases).",
    "The plant is the paper's HROM (massless legs, compliant ground, Stribeck friction); "
    "results say nothing about a real robot.",
    "Almost all actual-violation steps are the `u_z >= u_min` row in the first milliseconds after a "
    "touchdown, while the new stance foot's normal force builds up; they occur alike for every enforcer and "
    "are not friction-pyramid violations. Compare `sliding` and `friction-limit steps` for the friction side.",
)

#: What the friction columns measure, per friction law of the plant (``[ground] model``).
CONTACT_MODEL_NOTES: dict[str, str] = {
    "stick_slip": (
        "The plant's friction is stick-slip (docs/plant.md 2b): a foot below the static limit `mu_s u_z` "
        "sticks to an anchor point through a stiff pad (`k_t`, `d_t`, not in the paper; the report's metrics "
        "change little with `k_t`, docs/plant.md 2b), so it does not creep. `sliding` is the distance the "
        "anchors of loaded stance feet (`u_z >= u_min`) were dragged over the ground: real sliding. "
        "`friction-limit steps` counts control steps where a loaded stance foot slides (the plant-level "
        "friction violation); `max friction ratio` is the largest actual `max(|u_x|, |u_y|)/u_z` of a loaded "
        "stance foot (at most `mu_s` while sticking; a sliding foot adds the viscous term). `scuff` is the "
        "anchor drag of every other foot on the ground (touchdown below `u_min`, swing feet still touching at "
        "lift-off), the same for every enforcer up to the gait. `foot motion` is the earlier `slip` metric, the "
        "stance feet's horizontal speed integrated over time: it also counts the pads' elastic motion and "
        "touchdown scuffs, so it is never zero."
    ),
    "regularised": (
        "The plant's friction sign is regularised (`tanh(v / v_eps)`, the first milestone's model, kept for "
        "reproducing earlier figures; docs/plant.md 2). Two consequences: a stance foot under any tangential "
        "load creeps at a few mm/s, so `foot motion` and `sliding` are never zero (under this law `sliding` is "
        "the loaded stance feet's horizontal path: creep included); and the plant's tangential force saturates "
        "near `mu_c u_z` (10 % below `mu_s u_z`), so an excess friction demand shows up as sliding, not as a "
        "friction ratio above `mu_s`. `friction-limit steps` counts steps with a loaded stance foot faster than "
        "`v_eps` along an axis."
    ),
}


def contact_model_of(metadata: Mapping[str, Any]) -> str:
    """The plant's friction law recorded in the metadata's scenario text (``"stick_slip"`` if absent or unreadable)."""
    import tomllib

    try:
        ground = tomllib.loads(str(metadata.get("scenario_toml", ""))).get("ground", {})
    except tomllib.TOMLDecodeError:
        return "stick_slip"
    model = ground.get("model", "stick_slip")
    return model if model in CONTACT_MODEL_NOTES else "stick_slip"


def _binding_note(summary: pd.DataFrame) -> list[str]:
    """One paragraph saying whether the model constraint bound at all (read off the ``none`` run)."""
    rows = summary[(summary["enforcer"] == "none") & (summary["status"] == "ok")]
    if rows.empty or "model_violation_steps" not in rows.columns:
        return []
    steps = int(rows["model_violation_steps"].iloc[0])
    if steps == 0:
        return [
            "**The constraint never binds here.** Without enforcement (`none`) the target reference never "
            "violates the TIP model constraint, so no enforcer has anything to enforce: their runs coincide up "
            "to solver tolerance, and only their cost differs. A lower friction coefficient (the `slippery` "
            "scenario, or `grfbench sweep --grid mu_s=...`) or the paper's fixed foot placement (the "
            "`paper_placement` scenario) makes it bind.",
            "",
        ]
    return [
        f"Without enforcement (`none`) the target violates the TIP model constraint on {steps} control steps "
        f"(largest violation {_fmt(float(rows['model_violation_max_N'].iloc[0]))} N): the enforcers have work to do.",
        "",
    ]


def build_markdown(
    *,
    metadata: Mapping[str, Any],
    summary: pd.DataFrame,
    timing: pd.DataFrame | None,
    figures: Sequence[tuple[str, str, str]] | None,
    mu_s: float | None,
    sweep: pd.DataFrame | None = None,
    sweep_parameter: str | None = None,
    timing_protocol: Mapping[str, Any] | None = None,
) -> str:
    """The text of ``report.md``. ``figures`` lists ``(section title, file name, caption)``; None: skipped."""
    scenario = metadata.get("scenario", "?")
    kind = "sweep" if sweep is not None else "comparison"
    out = [f"# grfbench {kind}: scenario `{scenario}`", ""]
    command = metadata.get("command")
    if command:
        out += [f"Generated by `{command}`; do not edit by hand.", ""]
    out += [_header_table(metadata, mu_s), ""]
    out += ["## Contents", ""]
    sections = ["Summary"] + (["Sweep"] if sweep is not None else []) + (["Fair timing (replayed observations)"] if timing is not None else [])
    sections += ["Figures", "Known limitations", "Scenario file"]
    out += [f"* [{s}](#{s.lower().replace(' ', '-').replace('(', '').replace(')', '')})" for s in sections] + [""]

    out += ["## Summary", ""]
    if sweep is None:
        out += [
            "One closed-loop run per enforcer on the same scenario. Model violation: control steps where the "
            "TIP model constraint at the applied command is negative (`min h_w < 0`); actual violation: steps "
            "where a stance foot's plant GRF leaves the friction pyramid or carries less than `u_min`; sliding: "
            "distance loaded stance feet slid over the ground; friction-limit steps: steps where a loaded stance "
            "foot slides (what each friction column measures: Known limitations). In-loop times are per enforcer call "
            "inside each enforcer's own closed loop (see the fair timing below for the like-for-like figures). "
            "All columns are in `summary.csv`.",
            "",
        ]
        shown = summary[[c for c in SUMMARY_HEADERS if c in summary.columns]]
        out += [markdown_table(shown, SUMMARY_HEADERS), ""]
        out += _binding_note(summary)
        failed = summary[summary["status"] != "ok"]
        if len(failed):
            out += ["Failed runs (recorded, the others went on):", ""]
            out += [f"* `{r.enforcer}`: {r.error}" for r in failed.itertuples()] + [""]
    else:
        out += [f"{len(sweep)} cases: every enforcer at every value of `{sweep_parameter}`. All columns are in `{SWEEP_CSV}`.", ""]
        out += ["## Sweep", ""]
        for metric, label in SWEEP_METRICS.items():
            label = label[0].upper() + label[1:]
            pivot = sweep.pivot_table(index=sweep_parameter, columns="enforcer", values=metric, aggfunc="first", dropna=False)
            pivot = pivot[[e for e in dict.fromkeys(sweep["enforcer"]) if e in pivot.columns]].reset_index()
            out += [f"### {label}", "", markdown_table(pivot), ""]
        failed = sweep[sweep["status"] != "ok"]
        if len(failed):
            out += ["Failed cases:", ""]
            out += [f"* `{r.enforcer}` at {sweep_parameter} = {_fmt(getattr(r, sweep_parameter))}: {r.error}" for r in failed.itertuples()] + [""]

    if timing is not None:
        out += ["## Fair timing (replayed observations)", ""]
        p = dict(timing_protocol or {})
        out += [
            "The headline performance result. The observation sequence of one run "
            + (f"(the `{p.get('recorded_with')}` run, " if p.get("recorded_with") else "(")
            + f"{p.get('observations', '?')} observations) was fed to every enforcer in this one process, "
            f"interleaved in blocks of {p.get('block_size', '?')} observations, {p.get('repetitions', '?')} repetitions, "
            "each call timed alone (`perf_counter_ns`), garbage collector off inside blocks, after one untimed "
            f"warm-up block per enforcer. Ratios are to the `{p.get('recorded_with', REFERENCE_ENFORCER)}` median / p99.",
            "",
        ]
        out += [markdown_table(timing[[c for c in TIMING_HEADERS if c in timing.columns]], TIMING_HEADERS), ""]
        bad = timing[timing["status"] != "ok"]
        if len(bad):
            out += [f"* `{r.enforcer}` failed during the replay: {r.error}" for r in bad.itertuples()] + [""]

    out += ["## Figures", ""]
    if figures is None:
        out += ["(figures skipped: run `grfbench report DIR` to draw them)", ""]
    for section, name, caption in figures or ():
        out += [f"### {section}", "", f"![{caption}](figures/{name})", "", caption, ""]

    out += ["## Known limitations", ""]
    out += [f"* {text}" for text in KNOWN_LIMITATIONS + (CONTACT_MODEL_NOTES[contact_model_of(metadata)],)] + [""]

    toml_text = metadata.get("scenario_toml", "")
    out += ["## Scenario file", ""]
    if toml_text:
        out += ["<details><summary>scenario TOML</summary>", "", "```toml", toml_text.rstrip(), "```", "", "</details>", ""]
    else:
        out += ["(not recorded)", ""]
    return "\n".join(out)


def _write_figures(figures_dir: Path, specs: list[tuple[str, str, str, Any]]) -> list[tuple[str, str, str]]:
    written = []
    for section, name, caption, make in specs:
        fig = make()
        _save(fig, figures_dir / name)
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
        The summary table (:meth:`bench.results.ResultsTable.to_frame`); written by the caller.
    logs : mapping label -> DataFrame
        Per-enforcer logs (schema of :mod:`bench.schema`); may be empty (a sweep).
    metadata : mapping
        :func:`bench.results.collect_metadata` plus ``mu_s`` [-] (the friction bound drawn in the figures).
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

    specs: list[tuple[str, str, str, Any]] = []
    ref = REFERENCE_ENFORCER if REFERENCE_ENFORCER in ok_logs else (next(iter(ok_logs)) if ok_logs else None)
    if ref is not None:
        log = ok_logs[ref]
        specs += [
            (f"{ref}: body states (paper Fig. 4)", f"states_{ref}.png", f"Body position, velocity (target dashed) and attitude, `{ref}`.", lambda: figure_states(log, f"{ref}: body states")),
            (
                f"{ref}: stance GRF and friction pyramid (paper Fig. 5)",
                f"grf_{ref}.png",
                f"Tangential plant GRF of each foot in contact, with the friction-pyramid bounds +-mu_s u_z dashed, `{ref}`.",
                lambda: figure_grf(log, bound, f"{ref}: stance GRF (mu_s = {bound:g})"),
            ),
            (
                f"{ref}: model constraint at target and command (paper Fig. 6)",
                f"constraints_{ref}.png",
                f"TIP model constraint values: min over rows at the target (h_r) and at the applied command (h_w), and h_w per row, `{ref}`.",
                lambda: figure_constraints(log, f"{ref}: h_r vs h_w"),
            ),
            (
                f"{ref}: target vs applied reference (paper Fig. 7)",
                f"reference_{ref}.png",
                f"Target reference x_r (dashed) and the applied reference x_w, `{ref}`.",
                lambda: figure_reference(log, f"{ref}: target vs applied reference"),
            ),
        ]
    if ok_logs:
        specs.append(
            (
                "Every enforcer: friction ratio, model constraint, actual violation",
                "compare_grf.png",
                "Per enforcer (columns): the actual friction ratio max(|u_x|,|u_y|)/u_z of the stance feet (mu_s dashed), "
                "the model constraint min h_w (min h_r faint) and the actual violation.",
                lambda: figure_compare(ok_logs, bound, "GRF and constraints, every enforcer"),
            )
        )
    if ok_logs or (timing_samples is not None and len(timing_samples)):
        specs.append(
            (
                "Compute time per enforcer call",
                "compute_times.png",
                "Distribution of the time per enforcer call (log axis): on the replayed observations and in each closed loop.",
                lambda: figure_compute_times(timing_samples, ok_logs, "Compute time per call"),
            )
        )
    if sweep is not None and sweep_parameter is not None and len(sweep):
        specs.append(
            (
                f"Sweep over {sweep_parameter}",
                "sweep.png",
                f"Model violation steps, actual violation, fall and speed error against {sweep_parameter}, one line per enforcer.",
                lambda: figure_sweep(sweep, sweep_parameter, f"Sweep over {sweep_parameter}"),
            )
        )

    written: list[tuple[str, str, str]] | None = None
    if figures:
        staging = Path(tempfile.mkdtemp(prefix=".figures.staging-", dir=out))
        try:
            written = _write_figures(staging, specs)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        replace_subdirectory(staging, out / "figures")

    if timing is not None:
        atomic_write_text(out / TIMING_CSV, timing.to_csv(index=False))
    tex = [f"% grfbench {metadata.get('grfbench_version', '')}, {metadata.get('date_utc', '')}, scenario {metadata.get('scenario', '')}", ""]
    tex.append(latex_table(summary, LATEX_SUMMARY_HEADERS, f"Closed-loop results, scenario {metadata.get('scenario', '')}.", "tab:grfbench-summary"))
    if timing is not None:
        tex.append(latex_table(timing, LATEX_TIMING_HEADERS, "Time per enforcer call on replayed observations.", "tab:grfbench-timing"))
    atomic_write_text(out / "summary.tex", "\n".join(tex))
    text = build_markdown(
        metadata=metadata,
        summary=summary,
        timing=timing,
        figures=written,
        mu_s=mu_s,
        sweep=sweep,
        sweep_parameter=sweep_parameter,
        timing_protocol=timing_protocol,
    )
    atomic_write_text(out / "report.md", text)
    return out / "report.md"


def regenerate(directory: str | os.PathLike) -> Path:
    """Rebuild the report of a result directory from its stored files (``grfbench report DIR``).

    Reads ``metadata.json``, ``summary.csv`` (or ``sweep.csv``), ``logs/*.parquet`` (checked against the
    schema), ``timing.csv`` and ``timing_samples.parquet`` when present.
    """
    where = Path(directory)
    if not where.is_dir():
        raise InputError("DIR", str(directory), "an existing result directory")
    metadata = read_metadata(where)
    if not metadata:
        raise InputError("DIR", str(directory), f"a grfbench result directory (holding {METADATA_FILE})")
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
