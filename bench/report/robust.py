"""The report of a robustness map: ``report.md`` and ``figures/*.png`` from ``cells.csv`` and ``trials.parquet``.

Figures: ``success.png`` (success rate against the first varied key with its 95 % Wilson band, one line
per enforcer; with two keys, one panel per value of the second), ``success_map.png`` (two keys: a heatmap
of the success rate per enforcer with the 50 % boundary of every enforcer overlaid), ``sliding.png``
(distribution of ``sliding_distance_m`` per enforcer: box plots against the first key, and the empirical
CDF over every trial). The report states the method (what a trial draws, common random numbers, the
success rule, the Wilson interval, the exact McNemar test) and the execution (executor, batch, timing).
Everything is rebuilt from the stored files by :func:`regenerate` (``grfbench report DIR``).
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from bench.analysis import stats
from bench.analysis.maps import BASELINE, CELL_METRICS
from bench.report.text import provenance_rows
from bench.store.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text
from bench.store.columns import ResultsSchemaError
from bench.store.files import METADATA_FILE
from bench.store.logs import read_csv_checked, read_parquet_checked
from bench.store.metadata import read_result_metadata

FIGURES_DIR = "figures"
_DPI = 110
_MAX_FAILURES_LISTED = 20


def write_metadata(directory: str | Path, metadata: Mapping[str, Any]) -> None:
    """Write ``metadata.json`` atomically."""
    atomic_write_json(Path(directory) / METADATA_FILE, dict(metadata))


# ------------------------------------------------------------------ what the metadata says
def _axes(metadata: Mapping[str, Any]) -> list[tuple[str, list[Any]]]:
    return [(str(a["key"]), list(a["values"])) for a in (metadata.get("robust") or {}).get("vary", [])]


def _labels(metadata: Mapping[str, Any], cells: pd.DataFrame) -> list[str]:
    labels = list((metadata.get("enforcers") or {}).keys())
    return labels or list(dict.fromkeys(cells["enforcer"].astype(str)))


# ------------------------------------------------------------------ figures
def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=_DPI, bbox_inches="tight", format="png")
    _pyplot().close(fig)
    atomic_write_bytes(path, buffer.getvalue())


def _colours(labels: Sequence[str]) -> dict[str, Any]:
    plt = _pyplot()
    cmap = plt.get_cmap("tab10")
    return {label: cmap(i % 10) for i, label in enumerate(labels)}


def figure_success(cells: pd.DataFrame, axes: Sequence[tuple[str, list[Any]]], labels: Sequence[str], title: str):
    """Success rate against the first key, 95 % Wilson band, a line per enforcer (a panel per second-key value)."""
    plt = _pyplot()
    key = axes[0][0]
    panels = [(None, cells)] if len(axes) == 1 else [(v, cells[cells[axes[1][0]] == v]) for v in axes[1][1]]
    ncols = min(3, len(panels))
    nrows = math.ceil(len(panels) / ncols)
    fig, grid = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 3.6 * nrows + 0.6), squeeze=False, sharey=True,
                             layout="constrained")
    colours = _colours(labels)
    for ax, (value, part) in zip(grid.ravel(), panels):
        for label in labels:
            rows = part[part["enforcer"] == label].sort_values(key)
            if rows.empty:
                continue
            x = rows[key].to_numpy(dtype=float)
            ax.fill_between(x, rows["success_lo95"].to_numpy(dtype=float), rows["success_hi95"].to_numpy(dtype=float),
                            color=colours[label], alpha=0.12, linewidth=0)
            ax.plot(x, rows["success_rate"].to_numpy(dtype=float), "o-", color=colours[label], label=label,
                    ms=3.5, lw=1.4)
        ax.axhline(0.5, color="0.5", lw=0.8, ls=":")
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel(key)
        ax.set_title(f"{axes[1][0]} = {value:g}" if value is not None else title, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in grid.ravel()[len(panels):]:
        ax.set_visible(False)
    for ax in grid[:, 0]:
        ax.set_ylabel("success rate (95 % Wilson band)")
    handles, names = grid.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=min(len(names), 5), fontsize=8)
    if len(axes) > 1:
        fig.suptitle(title, fontsize=10)
    return fig


def _grid(cells: pd.DataFrame, label: str, axes: Sequence[tuple[str, list[Any]]]) -> np.ndarray:
    """Success rate of ``label`` on the (second key, first key) grid."""
    (k1, v1), (k2, v2) = axes[0], axes[1]
    rows = cells[cells["enforcer"] == label].set_index([k2, k1])["success_rate"]
    out = np.full((len(v2), len(v1)), np.nan)
    for i, b in enumerate(v2):
        for j, a in enumerate(v1):
            if (b, a) in rows.index:
                out[i, j] = float(rows.loc[(b, a)])
    return out


def figure_map(cells: pd.DataFrame, axes: Sequence[tuple[str, list[Any]]], labels: Sequence[str], title: str):
    """A success-rate heatmap per enforcer, every enforcer's 50 % contour overlaid on each."""
    plt = _pyplot()
    from matplotlib.lines import Line2D

    (k1, v1), (k2, v2) = axes[0], axes[1]
    x, y = np.asarray(v1, dtype=float), np.asarray(v2, dtype=float)
    grids = {label: _grid(cells, label, axes) for label in labels}
    ncols = min(3, len(labels))
    nrows = math.ceil(len(labels) / ncols)
    fig, panels = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.7 * nrows + 0.8), squeeze=False,
                               layout="constrained")
    colours = _colours(labels)
    image = None
    can_contour = len(x) >= 2 and len(y) >= 2
    for ax, label in zip(panels.ravel(), labels):
        image = ax.pcolormesh(x, y, grids[label], cmap="RdYlGn", vmin=0.0, vmax=1.0, shading="nearest")
        if can_contour:
            for other in labels:
                z = grids[other]
                if np.isfinite(z).sum() >= 4 and np.nanmin(z) < 0.5 < np.nanmax(z):
                    ax.contour(x, y, z, levels=[0.5], colors=[colours[other]],
                               linewidths=2.6 if other == label else 1.1,
                               linestyles="solid" if other == label else "dashed")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel(k1)
        ax.set_ylabel(k2)
    for ax in panels.ravel()[len(labels):]:
        ax.set_visible(False)
    if image is not None:
        fig.colorbar(image, ax=panels.ravel().tolist(), shrink=0.8, label="success rate")
    proxies = [Line2D([0], [0], color=colours[label], lw=1.6) for label in labels]
    fig.legend(proxies, [f"{label} 50 %" for label in labels], loc="outside lower center", ncol=min(len(labels), 5),
               fontsize=8)
    fig.suptitle(title + " (thick: this enforcer's 50 % boundary; dashed: the others')", fontsize=10)
    return fig


def figure_sliding(trials: pd.DataFrame, axes: Sequence[tuple[str, list[Any]]], labels: Sequence[str], title: str):
    """``sliding_distance_m``: box plots against the first key per enforcer, and the empirical CDF over all trials."""
    plt = _pyplot()
    key, values = axes[0]
    ok = trials[trials["status"] == "ok"]
    n = len(labels) + 1
    ncols = min(4, n)
    nrows = math.ceil(n / ncols)
    fig, panels = plt.subplots(nrows, ncols, figsize=(4.2 * ncols, 3.2 * nrows), squeeze=False)
    colours = _colours(labels)
    floor = 1e-6
    flat = panels.ravel()
    every = np.maximum(ok["sliding_distance_m"].to_numpy(dtype=float, na_value=np.nan), floor)
    every = every[np.isfinite(every)]
    limits = (every.min() / 1.5, every.max() * 1.5) if every.size else (floor, 1.0)
    for ax, label in zip(flat, labels):
        rows = ok[ok["enforcer"] == label]
        data = [np.maximum(rows[rows[key] == v]["sliding_distance_m"].to_numpy(dtype=float, na_value=np.nan), floor)
                for v in values]
        data = [d[np.isfinite(d)] for d in data]
        positions = np.arange(len(values))
        ax.boxplot([d if d.size else [np.nan] for d in data], positions=positions, widths=0.6, showfliers=True,
                   flierprops={"markersize": 2}, medianprops={"color": colours[label]})
        ax.set_yscale("log")
        ax.set_ylim(*limits)
        step = max(1, len(values) // 6)
        ax.set_xticks(positions[::step], [f"{v:g}" for v in values][::step], fontsize=7)
        ax.set_xlabel(key, fontsize=8)
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    flat[0].set_ylabel(f"sliding distance [m] (floor {floor:g})")
    ax = flat[len(labels)]
    for label in labels:
        d = np.sort(ok[ok["enforcer"] == label]["sliding_distance_m"].to_numpy(dtype=float, na_value=np.nan))
        d = np.maximum(d[np.isfinite(d)], floor)
        if d.size:
            ax.step(d, np.arange(1, d.size + 1) / d.size, where="post", color=colours[label], label=label, lw=1.2)
    ax.set_xscale("log")
    ax.set_xlabel("sliding distance [m]", fontsize=8)
    ax.set_ylabel("fraction of trials", fontsize=8)
    ax.set_title("every trial (all cells)", fontsize=9)
    ax.legend(fontsize=6)
    ax.grid(alpha=0.3)
    for extra in flat[n:]:
        extra.set_visible(False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def write_figures(
        out: Path, cells: pd.DataFrame, trials: pd.DataFrame, metadata: Mapping[str, Any]) -> list[tuple[str, str]]:
    """Draw every figure into ``out/figures``; returns (file name, caption) pairs."""
    axes = _axes(metadata)
    labels = _labels(metadata, cells)
    scenario = metadata.get("scenario", "?")
    where = out / FIGURES_DIR
    where.mkdir(exist_ok=True)
    drawn = []
    _save(figure_success(cells, axes, labels, f"{scenario}: success rate"), where / "success.png")
    drawn.append(("success.png", "Success rate against " + axes[0][0]
                  + " with its 95 % Wilson band, one line per enforcer"
                  + (f" (a panel per value of {axes[1][0]})" if len(axes) > 1 else "")))
    if len(axes) == 2:
        _save(figure_map(cells, axes, labels, f"{scenario}: success rate"), where / "success_map.png")
        drawn.append(("success_map.png",
                      "Success rate per enforcer over both varied keys; every enforcer's 50 % boundary overlaid"))
    _save(figure_sliding(trials, axes, labels, f"{scenario}: sliding distance of loaded stance feet"),
          where / "sliding.png")
    drawn.append(("sliding.png", "Distribution of sliding_distance_m: box plots against " + axes[0][0] + " per enforcer"
                  + (f" (pooled over {axes[1][0]})" if len(axes) > 1 else "")
                  + ", and the empirical CDF over every trial"))
    return drawn


# ------------------------------------------------------------------ Markdown
def _fmt(value: Any, digits: int = 3) -> str:
    if value is None or value is pd.NA:
        return "–"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    if math.isnan(v):
        return "–"
    if v == 0:
        return "0"
    if abs(v) >= 1000:
        return f"{v:.0f}"
    if abs(v) < 1e-3:
        return f"{v:.2e}"
    return f"{v:.{digits}g}"


def _rate(value: Any) -> str:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return "–"
    return "–" if math.isnan(v) else f"{v:.2f}"


def _coord(cells: pd.DataFrame, keys: Sequence[str]) -> list[tuple]:
    return list(dict.fromkeys(tuple(r) for r in cells[list(keys)].itertuples(index=False)))


def _pivot_table(cells: pd.DataFrame, keys: Sequence[str], labels: Sequence[str], cell_text) -> str:
    head = "| " + " | ".join(list(keys) + list(labels)) + " |"
    rule = "|" + "|".join([":--"] * len(keys) + ["--:"] * len(labels)) + "|"
    lines = [head, rule]
    indexed = cells.set_index(list(keys) + ["enforcer"])
    for coords in _coord(cells, keys):
        texts = []
        for label in labels:
            index = tuple(coords) + (label,)
            texts.append(cell_text(indexed.loc[index]) if index in indexed.index else "–")
        lines.append("| " + " | ".join([f"{c:g}" if isinstance(c, (int, float, np.number)) else str(c)
                                        for c in coords] + texts) + " |")
    return "\n".join(lines)


def _success_text(row) -> str:
    return f"{_rate(row['success_rate'])} [{_rate(row['success_lo95'])}, {_rate(row['success_hi95'])}]"


def _paired_text(row) -> str:
    if pd.isna(row["vs_none_pairs"]):
        return "–"
    diff = float(row["vs_none_difference"])
    return (f"{diff:+.2f} ({int(row['vs_none_only_this'])}/{int(row['vs_none_only_none'])}, "
            f"p = {_fmt(row['vs_none_mcnemar_p'], 2)})")


def _quartile_text(metric: str):
    def text(row) -> str:
        return f"{_fmt(row[f'{metric}_median'])} [{_fmt(row[f'{metric}_q25'])}, {_fmt(row[f'{metric}_q75'])}]"
    return text


def _boundary_section(cells: pd.DataFrame, trials: pd.DataFrame, axes: Sequence[tuple[str, list[Any]]],
                      labels: Sequence[str]) -> list[str]:
    key, values = axes[0]
    lines = [f"Where the success rate crosses 50 % along `{key}` (linear interpolation between cells; "
             "– where it stays on one side), its 95 % bootstrap interval (the trials resampled within each cell, "
             f"{stats.BOOTSTRAP_RESAMPLES} resamples, percentiles of the resamples that cross; in parentheses the "
             "share that do not), and the cells whose 95 % interval contains 50 % "
             "(the boundary cannot be placed more finely than them at this number of trials):", ""]
    groups = [(None, cells)] if len(axes) == 1 else [(v, cells[cells[axes[1][0]] == v]) for v in axes[1][1]]
    head = (([axes[1][0]] if len(axes) > 1 else [])
            + ["enforcer", f"50 % crossing ({key})", "95 % bootstrap interval", "cells with 0.5 inside the interval"])
    lines += ["| " + " | ".join(head) + " |", "|" + "|".join(":--" for _ in head) + "|"]
    for value, part in groups:
        for label in labels:
            rows = part[part["enforcer"] == label].sort_values(key)
            if rows.empty:
                continue
            cross = stats.crossing(rows[key].to_numpy(dtype=float), rows["success_rate"].to_numpy(dtype=float))
            unsure = rows[(rows["success_lo95"] <= 0.5) & (rows["success_hi95"] >= 0.5)][key]
            unsure_text = ", ".join(f"{v:g}" for v in unsure) or "none"
            cols = ([f"{value:g}"] if value is not None else []) + [label, _fmt(cross),
                                                                    _bootstrap_text(trials, rows, key, label, axes,
                                                                                    value), unsure_text]
            lines.append("| " + " | ".join(cols) + " |")
    return lines


def _bootstrap_text(trials: pd.DataFrame, rows: pd.DataFrame, key: str, label: str,
                    axes: Sequence[tuple[str, list[Any]]], value: Any) -> str:
    """The crossing's bootstrap interval of one enforcer along ``key`` (at the second axis' ``value``), as text."""
    if trials is None or trials.empty or "success" not in trials or key not in trials:
        return "–"
    mine = trials[trials["enforcer"] == label]
    if value is not None:
        mine = mine[mine[axes[1][0]] == value]
    xs = rows[key].to_numpy(dtype=float)
    outcomes = [mine.loc[mine[key] == x, "success"].dropna().to_numpy(dtype=bool) for x in xs]
    lo, hi, none = stats.bootstrap_crossing(xs, outcomes)
    share = f" ({none:.0%} none)" if none > 0 else ""
    return ("–" if not math.isfinite(lo) else f"[{_fmt(lo)}, {_fmt(hi)}]") + share


def build_markdown(cells: pd.DataFrame, trials: pd.DataFrame, metadata: Mapping[str, Any],
                   figures: Sequence[tuple[str, str]]) -> str:
    """The text of ``report.md``."""
    axes = _axes(metadata)
    keys = [k for k, _ in axes]
    labels = _labels(metadata, cells)
    lines = [f"# Robustness map: `{metadata.get('scenario', '?')}`, {' x '.join(f'`{k}`' for k in keys)}", ""]
    lines += [f"Command: `{metadata.get('command', '')}`", ""]
    lines += [_header(metadata), ""]
    lines += _method_section(cells, trials, metadata, axes, labels)
    lines += ["## Success rate [95 % Wilson interval]", "", _pivot_table(cells, keys, labels, _success_text), ""]
    lines += ["## Failure boundary", ""] + _boundary_section(cells, trials, axes, labels) + [""]
    lines += _paired_section(cells, keys, labels)
    for metric in CELL_METRICS:
        lines += [f"## {_METRIC_TITLES[metric]}: median [q25, q75]", "",
                  _pivot_table(cells, keys, labels, _quartile_text(metric)), ""]
    if figures:
        lines += ["## Figures", ""]
        for name, caption in figures:
            lines += [f"![{caption}]({FIGURES_DIR}/{name})", "", f"*{caption}.*", ""]
    lines += _failures_section(trials)
    lines += _execution_section(metadata.get("robust_timing") or {})
    lines += ["## Scenario", "", "```toml", str(metadata.get("scenario_toml", "")).rstrip(), "```", ""]
    return "\n".join(lines)


_METRIC_TITLES = {"sliding_distance_m": "Sliding distance of loaded stance feet [m]",
                  "friction_limit_steps": "Control steps at the friction limit",
                  "model_violation_steps": "Control steps violating the TIP model constraint",
                  "speed_rmse_mps": "Speed RMSE [m/s]"}
"""The section title of each metric of :data:`CELL_METRICS`."""


def _method_section(cells: pd.DataFrame, trials: pd.DataFrame, metadata: Mapping[str, Any],
                    axes: list[tuple[str, list[float]]], labels: list[str]) -> list[str]:
    """``## Method``: the grid, the trials, what a trial draws, the common random numbers, the success rule and
    the statistics."""
    robust = metadata.get("robust") or {}
    success = str(robust.get("success") or "")
    randomized = list(metadata.get("randomize") or [])
    grid = "; ".join(f"`{k}` = {', '.join(f'{v:g}' for v in values)}" for k, values in axes)
    return [
        "## Method", "",
        f"* **Grid**: {grid} ({len(_coord(cells, [k for k, _ in axes]))} cells). **Trials**: "
        f"{int(robust.get('trials', 0))} per cell and enforcer "
        f"({len(trials)} closed-loop runs), enforcers {', '.join(f'`{label}`' for label in labels)}.",
        "* **What a trial draws** (the scenario's `[randomize]` table): "
        + ("; ".join(randomized) if randomized else "nothing (one trial per cell)") + ".",
        f"* **Common random numbers**: the draws of trial k of a cell come from seed {robust.get('seed', 0)}, the "
        "cell's coordinates and k only (NumPy PCG64 seeded by `SeedSequence([seed, hash(cell), k])`, one stream per "
        "randomised quantity), never from the enforcer: every enforcer meets the same disturbances in the same "
        "trial, and `trials.parquet` holds each trial's draws (`draws`, as `--set` overrides that rerun it alone).",
        "* **Success**: the robot " + ("did not fall" + (f" and `{success}`" if success else "")) + " (fall: body "
        "height or tilt out of the scenario's bounds, or a non-finite state). A trial that failed to run is left out "
        "of the rates and counted in `failed`.",
        "* **Interval**: 95 % Wilson score interval of the success rate per cell and enforcer (it stays inside "
        "[0, 1] and is not degenerate at 0 or n successes, unlike the normal approximation).",
        f"* **Paired comparison with `{BASELINE}`**: on the same draws, the difference in success rate and the "
        "*exact* two-sided McNemar test (binomial on the discordant pairs: only this enforcer succeeded / only "
        f"`{BASELINE}` did). p-values are per cell and not corrected for the number of cells and enforcers compared.",
        "* **Distributions**: median and interquartile range (25th-75th percentile) over every trial that ran, "
        "fallen ones included (a fallen run stops early, so its totals cover a shorter time).",
        "",
    ]


def _paired_section(cells: pd.DataFrame, keys: list[str], labels: list[str]) -> list[str]:
    """``## Paired comparison with`` the baseline, or why there is none."""
    if BASELINE not in labels or len(labels) == 1:
        return [f"## Paired comparison with `{BASELINE}`", "", f"`{BASELINE}` was not run: no paired comparison.", ""]
    return [f"## Paired comparison with `{BASELINE}` (same draws)", "",
            f"Success rate minus that of `{BASELINE}` (trials only this enforcer / only `{BASELINE}` succeeded, "
            "exact McNemar p):", "", _pivot_table(cells, keys, [x for x in labels if x != BASELINE], _paired_text), ""]


def _failures_section(trials: pd.DataFrame) -> list[str]:
    """``## Trials that failed to run`` (the first :data:`_MAX_FAILURES_LISTED`), or nothing."""
    failed = trials[trials["status"] != "ok"]
    if not len(failed):
        return []
    lines = ["## Trials that failed to run", "",
             f"{len(failed)} of {len(trials)} trials failed to run (left out of the rates, counted in `failed`); "
             "the same command run again runs them again and reuses the others.", ""]
    for row in failed.head(_MAX_FAILURES_LISTED).itertuples(index=False):
        lines.append(f"* `{row.trial_id}`: {row.error}")
    if len(failed) > _MAX_FAILURES_LISTED:
        lines.append(f"* ... and {len(failed) - _MAX_FAILURES_LISTED} more (see `trials.parquet`)")
    lines.append("")
    return lines


def _execution_section(timing: Mapping[str, Any]) -> list[str]:
    """``## Execution``: where and how fast the trials ran (the metadata's ``robust_timing``), or nothing."""
    if not timing:
        return []
    per_trial = timing.get("worker_seconds_per_trial", math.nan)
    loop = timing.get("trial_loop_s_mean", math.nan)
    wall = timing.get("trial_wall_s_mean", math.nan)
    overhead = (f": the executor's overhead is {_fmt(100 * (per_trial - wall) / loop, 2)} % of the loop time"
                if all(math.isfinite(float(v)) for v in (per_trial, loop, wall)) and loop > 0 else "")
    share = (f"; a trial's worker got {100 * float(timing['trial_cpu_share']):.0f} % of a core (CPU time over wall "
             "time)" if math.isfinite(float(timing.get("trial_cpu_share", math.nan))) else "")
    return ["## Execution", "",
            f"{timing.get('trials_run', 0)} trials run on {timing.get('executor', '?')} in batches of "
            f"{timing.get('batch', 1)} ({timing.get('trials_reused', 0)} taken from an earlier run), "
            f"{_fmt(timing.get('elapsed_s'))} s. Per trial: {_fmt(per_trial)} worker-seconds (elapsed x workers / "
            f"trials), of which the closed loop took {_fmt(loop)} s and the whole run (scenario, enforcer, loop, log, "
            f"summary) {_fmt(wall)} s" + overhead + share
            + ". Timings depend on the machine's load; the numbers of every other section do not depend on the "
            "executor.",
            ""]


def _header(metadata: Mapping[str, Any]) -> str:
    rows = provenance_rows(metadata) + [
        ("Scenario", f"`{metadata.get('scenario', '?')}`"
         + (f" (mu_s = {metadata['mu_s']:g})" if metadata.get("mu_s") is not None else "")),
    ]
    overrides = metadata.get("overrides") or {}
    if overrides:
        rows.append(("Overrides", ", ".join(f"`{k}={v}`" for k, v in overrides.items())))
    return "\n".join(["| | |", "|:--|:--|"] + [f"| {k} | {str(v).replace('|', '/')} |" for k, v in rows])


def write_report(out: str | Path, *, cells: pd.DataFrame, trials: pd.DataFrame, metadata: Mapping[str, Any],
                 figures: bool = True) -> Path:
    """Write ``report.md`` (and the figures) into ``out``; returns the report's path."""
    where = Path(out)
    drawn = write_figures(where, cells, trials, metadata) if figures else []
    text = build_markdown(cells, trials, metadata, drawn)
    atomic_write_text(where / "report.md", text)
    return where / "report.md"


def regenerate(directory: str | Path) -> Path:
    """Rebuild ``report.md`` and the figures of a robustness map from ``cells.csv``, ``trials.parquet`` and the
    metadata."""
    where = Path(directory)
    metadata = read_result_metadata(where)
    cells = read_csv_checked(where / "cells.csv", what="cells.csv", required=["enforcer", "success_rate"])
    trials = read_parquet_checked(where / "trials.parquet")
    missing = [k for k, _ in _axes(metadata) if k not in cells.columns or k not in trials.columns]
    if missing or "status" not in trials.columns:
        raise ResultsSchemaError(f"{where}: cells.csv / trials.parquet miss the columns {missing or ['status']} "
                                 "its metadata describes")
    return write_report(where, cells=cells, trials=trials, metadata=metadata, figures=True)
