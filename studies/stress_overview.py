"""The stress suite's overview page: ``python -m studies.stress_overview [DIR]`` (default ``reports/stress``).

Reads every comparison result under ``DIR`` (each subdirectory holding a ``summary.csv``, as ``grfbench compare
--out DIR/NAME`` writes it) and writes, into ``DIR``:

* ``overview.md``: one table, rows = scenarios (with their descriptions from the results' metadata), columns =
  enforcers, each cell ``fell / sliding_distance_m / friction_limit_steps / model_violation_steps /
  speed_rmse_mps``; then one table per metric;
* ``overview.csv``: the same numbers, one row per (scenario, enforcer);
* ``figures/overview_heatmap.png``: a heatmap per metric (rows scenarios, columns enforcers, each cell's value
  written in it; a fall marked ``fell``).

It reruns nothing: regenerate the comparisons first (``grfbench reproduce``), then this page. The page names no
scenario in code: rows come from the directories found.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from plant.exceptions import GrfbenchError, InputError

DEFAULT_DIR = Path("reports") / "stress"

METRICS: dict[str, str] = {
    "sliding_distance_m": "sliding [mm]",
    "friction_limit_steps": "friction-limit steps",
    "model_violation_steps": "model-violation steps",
    "speed_rmse_mps": "speed RMSE [m/s]",
}
"""The overview's metrics (summary columns, bench/analysis/metrics.py) and their headings; ``fell`` comes first in a
cell."""

_SCALE = {"sliding_distance_m": 1e3}  # shown in mm


@dataclass(frozen=True)
class Overview:
    """The stress results found: the long table and the scenarios' descriptions, in row order."""

    table: pd.DataFrame
    descriptions: dict[str, str]

    @property
    def scenarios(self) -> list[str]:
        return list(self.descriptions)

    @property
    def enforcers(self) -> list[str]:
        return list(dict.fromkeys(self.table["enforcer"]))

    def value(self, scenario: str, enforcer: str, metric: str) -> float:
        row = self.table[(self.table["scenario"] == scenario) & (self.table["enforcer"] == enforcer)]
        return float(row[metric].iloc[0]) if len(row) else math.nan

    def fell(self, scenario: str, enforcer: str) -> bool | None:
        row = self.table[(self.table["scenario"] == scenario) & (self.table["enforcer"] == enforcer)]
        return bool(row["fell"].iloc[0]) if len(row) else None


def collect(directory: str | Path) -> Overview:
    """Read ``DIR/*/summary.csv`` (and each result's ``metadata.json`` for the scenario's description).

    Raises
    ------
    InputError
        If ``directory`` holds no result.
    """
    base = Path(directory)
    frames, descriptions = [], {}
    for sub in sorted(p for p in base.iterdir() if p.is_dir()) if base.is_dir() else []:
        summary = sub / "summary.csv"
        if not summary.is_file():
            continue
        frame = pd.read_csv(summary)
        missing = [c for c in ("enforcer", "fell", *METRICS) if c not in frame]
        if missing:
            raise InputError(str(summary), f"<columns {list(frame.columns)}>", f"a summary with the columns {missing}")
        if "status" in frame:
            frame = frame[frame["status"].astype(str) == "ok"]
        name, description = sub.name, ""
        meta = sub / "metadata.json"
        if meta.is_file():
            try:
                data = json.loads(meta.read_text(encoding="utf-8"))
                name = str(data.get("scenario") or name)
                description = _description(data)
            except (OSError, ValueError):
                pass
        frame = frame.assign(scenario=name)
        frames.append(frame[["scenario", "enforcer", "fell", *METRICS]])
        descriptions[name] = description
    if not frames:
        raise InputError("stress results directory", str(base),
                         "a directory whose subdirectories hold summary.csv files (grfbench compare --out DIR/NAME)")
    table = pd.concat(frames, ignore_index=True)
    table["fell"] = table["fell"].astype(str).str.lower().isin(("true", "1"))
    return Overview(table=table, descriptions=descriptions)


def _description(metadata: dict) -> str:
    """The scenario's description from a result's metadata (its resolved TOML text)."""
    import tomllib

    text = metadata.get("scenario_toml")
    if not isinstance(text, str):
        return ""
    try:
        return str(tomllib.loads(text).get("scenario", {}).get("description", ""))
    except tomllib.TOMLDecodeError:
        return ""


def _number(metric: str, value: float) -> str:
    if not math.isfinite(value):
        return "-"
    value = value * _SCALE.get(metric, 1.0)
    if metric.endswith("_steps"):
        return f"{int(round(value))}"
    return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"


def cell(overview: Overview, scenario: str, enforcer: str) -> str:
    """``fell / sliding mm / friction-limit steps / model-violation steps / speed RMSE`` of one run."""
    fell = overview.fell(scenario, enforcer)
    if fell is None:
        return "(not run)"
    parts = ["**fell**" if fell else "no"]
    parts += [_number(m, overview.value(scenario, enforcer, m)) for m in METRICS]
    return " / ".join(parts)


def markdown(overview: Overview) -> str:
    """The overview page (markdown)."""
    enforcers = overview.enforcers
    lines = [
        "# Stress suite: overview",
        "",
        "Generated by `python -m studies.stress_overview` from the comparisons in this directory (one per scenario, "
        "each with its own report). Each cell: fell / sliding [mm] / friction-limit steps / model-violation steps / "
        "speed RMSE [m/s] (bench/analysis/metrics.py; docs/harness.md).",
        "",
        "| scenario | " + " | ".join(f"`{e}`" for e in enforcers) + " |",
        "|:--|" + "--:|" * len(enforcers),
    ]
    for scenario in overview.scenarios:
        lines.append(f"| [{scenario}]({scenario}/report.md) | "
                     + " | ".join(cell(overview, scenario, e) for e in enforcers) + " |")
    lines += ["", "Scenarios:", ""]
    lines += [f"* `{s}`: {overview.descriptions[s] or '(no description)'}" for s in overview.scenarios]
    for metric, heading in METRICS.items():
        lines += ["", f"## {heading}", "", "| scenario | " + " | ".join(f"`{e}`" for e in enforcers) + " |",
                  "|:--|" + "--:|" * len(enforcers)]
        for scenario in overview.scenarios:
            values = []
            for e in enforcers:
                text = _number(metric, overview.value(scenario, e, metric))
                values.append(f"{text} (fell)" if overview.fell(scenario, e) else text)
            lines.append(f"| {scenario} | " + " | ".join(values) + " |")
    lines += ["", "![heatmap](figures/overview_heatmap.png)", ""]
    return "\n".join(lines)


def figure(overview: Overview):
    """One heatmap per metric: rows scenarios, columns enforcers; the colour is the value relative to the
    row's largest (so every scenario uses the whole scale), the value is written in the cell."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    scenarios, enforcers = overview.scenarios, overview.enforcers
    ncols = 2
    nrows = -(-len(METRICS) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(ncols * (1.6 + 0.85 * len(enforcers)),
                                                    nrows * (1.4 + 0.42 * len(scenarios))), squeeze=False)
    for ax in axes.ravel()[len(METRICS):]:
        ax.set_visible(False)
    for ax, (metric, heading) in zip(axes.ravel(), METRICS.items()):
        values = np.array([[overview.value(s, e, metric) for e in enforcers] for s in scenarios])
        scale = np.nanmax(np.where(np.isfinite(values), values, np.nan), axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            relative = np.where(scale > 0, values / scale, 0.0)
        ax.imshow(relative, cmap="Reds", vmin=0.0, vmax=1.0, aspect="auto")
        for i, s in enumerate(scenarios):
            for j, e in enumerate(enforcers):
                text = _number(metric, values[i, j])
                if overview.fell(s, e):
                    text += "\nfell"
                ax.text(j, i, text, ha="center", va="center", fontsize=7,
                        color="white" if relative[i, j] > 0.6 else "black")
        ax.set_xticks(range(len(enforcers)), enforcers, rotation=45, ha="right", fontsize=8)
        ax.set_yticks(range(len(scenarios)), scenarios, fontsize=8)
        ax.set_title(heading, fontsize=9)
    fig.suptitle("Stress suite (colour: relative to the worst enforcer of each scenario)")
    fig.tight_layout()
    return fig


def write(directory: str | Path) -> Path:
    """Write ``overview.md``, ``overview.csv`` and ``figures/overview_heatmap.png`` into ``directory``; returns the
    page."""
    base = Path(directory)
    overview = collect(base)
    overview.table.to_csv(base / "overview.csv", index=False)
    (base / "figures").mkdir(exist_ok=True)
    fig = figure(overview)
    fig.savefig(base / "figures" / "overview_heatmap.png", dpi=110, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    page = base / "overview.md"
    page.write_text(markdown(overview), encoding="utf-8")
    return page


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.stress_overview", description=__doc__.splitlines()[0])
    parser.add_argument("directory", nargs="?", default=str(DEFAULT_DIR),
                        help=f"directory of the stress comparisons (default {DEFAULT_DIR})")
    args = parser.parse_args(argv)
    try:
        page = write(args.directory)
    except GrfbenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {page}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
