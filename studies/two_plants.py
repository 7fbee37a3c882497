"""The "two plants" page: every enforcer's headline metrics on the HROM and on MuJoCo, and whether the
enforcers rank the same on both (docs/mujoco.md)::

    python -m studies.two_plants                      # reports/<s> and reports/mujoco/<s> -> reports/two_plants.md
    python -m studies.two_plants --scenarios slippery --out /tmp/two.md
    grfbench compare --scenario force_limited --set plant.backend=mujoco --out /tmp/mj/force_limited
    python -m studies.two_plants --scenarios force_limited --hrom-dir reports/limits --mujoco-dir /tmp/mj \
        --out /tmp/two_limits.md                   # with [actuators]: the saturation columns too

It reads the result directories of ``grfbench compare --scenario S`` (the HROM) and ``grfbench compare
--scenario S --set plant.backend=mujoco`` (MuJoCo) and runs nothing. Bad input (a missing directory, a
result of the wrong plant) is one line on stderr and exit status 2.

Ranking: per ranking metric (lower is better), the enforcers are ordered on each plant; values within
:data:`TIE_RELATIVE` of each other (or both below the metric's floor) tie. The rankings are the same
when no pair of enforcers is ordered one way on one plant and the other way on the other (a tie on one
plant against an order on the other is listed, but is not a reversal). Kendall's tau-b measures the
agreement.

A scenario with an ``[actuators]`` table on either plant also gets the actuator columns (:data:`LIMIT_METRICS`:
the saturated share of the walk, joint-stop steps, the leg force peak; docs/mujoco.md section 8), not ranked.
A scenario whose ``[target]`` steers (a circle, a figure eight, waypoints, a yaw rate: docs/gait.md "Paths and
heading") also gets the path columns (:data:`PATH_METRICS`: cross-track RMS and max, heading error, progress along
the path), not ranked::

    python -m studies.two_plants --scenarios turn,turn_slippery --hrom-dir reports/turning \
        --out reports/two_plants_turning.md
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from bench.store.metadata import read_metadata
from bench.store.summary import ResultsTable
from plant.exceptions import GrfbenchError, InputError

DEFAULT_SCENARIOS = ("paper", "grippy", "slippery")
TIE_RELATIVE = 0.02
"""Two values of a ranking metric closer than this fraction of the larger tie [-]."""


@dataclass(frozen=True)
class Metric:
    """A column of summary.csv shown on the page."""

    column: str
    label: str
    scale: float = 1.0
    rank: bool = False
    floor: float = 0.0
    """Values at or below this (after scaling) count as zero when ranking."""


METRICS: tuple[Metric, ...] = (
    Metric("fell", "fell"),
    Metric("mean_speed_mps", "speed [m/s]"),
    Metric("model_violation_steps", "model violation steps", rank=True),
    Metric("actual_violation_steps", "actual violation steps"),
    Metric("sliding_distance_m", "sliding [mm]", 1e3, rank=True, floor=0.01),
    Metric("friction_limit_steps", "friction-limit steps", rank=True),
    Metric("friction_ratio_max", "max friction ratio"),
)

LIMIT_METRICS: tuple[Metric, ...] = (
    Metric("actuator_saturated_fraction", "saturated share"),
    Metric("joint_stop_steps", "joint-stop steps"),
    Metric("leg_force_peak_N", "leg force peak [N]"),
)
"""The actuator columns, shown for a scenario with ``[actuators]`` (on either plant's result)."""

PATH_METRICS: tuple[Metric, ...] = (
    Metric("cross_track_rms_m", "cross-track RMS [cm]", 1e2),
    Metric("cross_track_max_m", "cross-track max [cm]", 1e2),
    Metric("heading_error_rms_deg", "heading error RMS [deg]"),
    Metric("path_progress_m", "progress [m]"),
)
"""The path-tracking columns (``bench.analysis.path_metrics``; issue 21), shown for a scenario whose ``[target]``
steers (on either plant's result), not ranked: a run that falls stops early, so its errors cover a shorter walk
(``fell`` and ``progress`` beside them say so)."""


PATH_SPEED = Metric("path_speed_mps", "speed along the path [m/s]")
"""On a path that steers, the speed column: along the path (``mean_speed_mps`` is along x, about 0 over half a lap of
a circle)."""


def _scenario_table(meta: dict) -> dict:
    """The result's scenario file as a table (empty if it is missing or not TOML)."""
    try:
        return tomllib.loads(str(meta.get("scenario_toml", "")))
    except tomllib.TOMLDecodeError:
        return {}


def _has_actuators(meta: dict) -> bool:
    """Whether the result's scenario file has an ``[actuators]`` table."""
    return "actuators" in _scenario_table(meta)


def _steers(meta: dict) -> bool:
    """Whether the result's scenario walks a path that steers: ``[target] path`` other than ``"line"``, a yaw rate or
    a lateral speed (``plant.path.PathParams.steering``)."""
    target = _scenario_table(meta).get("target", {})
    return (target.get("path", "line") != "line" or target.get("yaw_rate_dps", 0.0) != 0.0
            or target.get("lateral_speed_mps", 0.0) != 0.0)


@dataclass(frozen=True)
class Ranking:
    """One metric's ranking on both plants."""

    metric: Metric
    hrom_order: str
    mujoco_order: str
    reversals: tuple[tuple[str, str], ...]
    ties_broken: tuple[tuple[str, str], ...]
    tau: float

    @property
    def same(self) -> bool:
        return not self.reversals


def _load(directory: Path, backend: str) -> tuple[pd.DataFrame, dict]:
    table = directory / "summary.csv"
    if not table.is_file():
        raise InputError("result directory", str(directory),
                         f"a `grfbench compare` result with summary.csv ({backend})")
    frame = ResultsTable.load(table).to_frame()
    meta = read_metadata(directory)
    try:
        plant = tomllib.loads(str(meta.get("scenario_toml", ""))).get("plant", {}).get("backend", "hrom")
    except tomllib.TOMLDecodeError:
        plant = "unknown"
    if plant != backend:
        raise InputError("result directory", str(directory),
                         f"a result of the {backend} plant (it was made on {plant})")
    return frame[frame["status"] == "ok"].set_index("enforcer"), meta


def _value(frame: pd.DataFrame, label: str, metric: Metric) -> float:
    v = frame.loc[label, metric.column]
    return float(v) * metric.scale if metric.column != "fell" else float(bool(v))


def _compare(a: float, b: float, floor: float) -> int:
    """-1 if a < b, 1 if a > b, 0 if they tie (within TIE_RELATIVE, or both at or below the floor)."""
    if a <= floor and b <= floor:
        return 0
    if abs(a - b) <= TIE_RELATIVE * max(abs(a), abs(b)):
        return 0
    return -1 if a < b else 1


def _order_text(values: dict[str, float], floor: float) -> str:
    labels = sorted(values, key=lambda k: values[k])
    groups: list[list[str]] = []
    for label in labels:
        if groups and _compare(values[groups[-1][0]], values[label], floor) == 0:
            groups[-1].append(label)
        else:
            groups.append([label])
    return " < ".join(" = ".join(g) for g in groups)


def _tau_b(pairs: list[tuple[int, int]]) -> float:
    concordant = sum(1 for a, b in pairs if a * b > 0)
    discordant = sum(1 for a, b in pairs if a * b < 0)
    n_a = sum(1 for a, _ in pairs if a != 0)
    n_b = sum(1 for _, b in pairs if b != 0)
    if n_a == 0 or n_b == 0:
        return float("nan")
    return (concordant - discordant) / float(np.sqrt(n_a * n_b))


def rank(metric: Metric, hrom: pd.DataFrame, mujoco: pd.DataFrame, labels: list[str]) -> Ranking:
    """The two plants' rankings of ``labels`` by ``metric`` and where they disagree."""
    hv = {k: _value(hrom, k, metric) for k in labels}
    mv = {k: _value(mujoco, k, metric) for k in labels}
    reversals, ties, pairs = [], [], []
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            ch = _compare(hv[a], hv[b], metric.floor)
            cm = _compare(mv[a], mv[b], metric.floor)
            pairs.append((ch, cm))
            if ch * cm < 0:
                reversals.append((a, b))
            elif (ch == 0) != (cm == 0):
                ties.append((a, b))
    return Ranking(metric, _order_text(hv, metric.floor), _order_text(mv, metric.floor), tuple(reversals), tuple(ties),
                   _tau_b(pairs))


def _fmt(value: float) -> str:
    if not np.isfinite(value):
        return "-"
    if float(value).is_integer() and abs(value) < 1e9:
        return str(int(value))
    return f"{value:.3g}"


def scenario_section(name: str, hrom_dir: Path, mujoco_dir: Path,
                     solvers: bool = False) -> tuple[list[str], list[Ranking]]:
    """Markdown lines of one scenario's comparison and its rankings (``solvers``: also the rows of the
    enforcers' other solvers, ``qp:daqp_direct`` etc.; by default one row per enforcer)."""
    hrom, hmeta = _load(hrom_dir, "hrom")
    mujoco, mmeta = _load(mujoco_dir, "mujoco")
    labels = [k for k in hrom.index if k in mujoco.index and (solvers or ":" not in k)]
    if not labels:
        raise InputError("result directories", f"{hrom_dir}, {mujoco_dir}", "results with enforcers in common")
    lines = [f"## `{name}`", "",
             f"HROM: `{hrom_dir}` ({hmeta.get('git_revision', '?')}, {hmeta.get('date_utc', '?')}); "
             f"MuJoCo: `{mujoco_dir}` ({mmeta.get('git_revision', '?')}, {mmeta.get('date_utc', '?')}).", ""]
    steers = _steers(hmeta) or _steers(mmeta)
    base = tuple(PATH_SPEED if steers and m.column == "mean_speed_mps" else m for m in METRICS)
    shown = (base + (LIMIT_METRICS if _has_actuators(hmeta) or _has_actuators(mmeta) else ())
             + (PATH_METRICS if steers else ()))
    head = ["enforcer"] + [f"{m.label} ({plant})" for m in shown for plant in ("HROM", "MuJoCo")]
    lines += ["| " + " | ".join(head) + " |", "|:--|" + "--:|" * (len(head) - 1)]
    for label in labels:
        cells = [f"`{label}`"]
        for m in shown:
            for frame in (hrom, mujoco):
                v = _value(frame, label, m)
                cells.append(("yes" if v else "no") if m.column == "fell" else _fmt(v))
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    rankings = [rank(m, hrom, mujoco, labels) for m in METRICS if m.rank]
    lines += ["| ranking by (lower first) | HROM | MuJoCo | same? |", "|:--|:--|:--|:--|"]
    for r in rankings:
        verdict = "yes" if r.same else "**no**: " + ", ".join(f"{a} / {b}" for a, b in r.reversals)
        if r.ties_broken:
            verdict += " (tie on one plant only: " + ", ".join(f"{a} / {b}" for a, b in r.ties_broken) + ")"
        tau = "" if not np.isfinite(r.tau) else f"; tau-b {r.tau:.2f}"
        lines.append(f"| {r.metric.label} | {r.hrom_order} | {r.mujoco_order} | {verdict}{tau} |")
    lines.append("")
    return lines, rankings


def build_page(scenarios: Sequence[str], hrom_root: Path, mujoco_root: Path, solvers: bool = False) -> str:
    """The whole page (Markdown)."""
    body, verdicts = [], []
    for name in scenarios:
        lines, rankings = scenario_section(name, hrom_root / name, mujoco_root / name, solvers)
        body += lines
        for r in rankings:
            verdicts.append((name, r))
    reversed_ = [(n, r) for n, r in verdicts if not r.same]
    out = ["# Two plants: the HROM and MuJoCo", "",
           "Every enforcer's headline metrics on the stick-slip HROM and on MuJoCo (the same robot, controller, "
           "enforcers, log and metrics; only the plant differs: docs/mujoco.md), from the committed results. "
           f"Rankings: lower is better, values within {100 * TIE_RELATIVE:g} % tie (sliding below "
           "0.01 mm counts as none); a ranking differs when a pair of enforcers is ordered one way on one plant "
           "and the other way on the other. "
           + ("" if solvers else "One row per enforcer, with its default solver (the "
              "reports list the other solvers, whose rows match their enforcer's). ") +
           "Generated by `python -m studies.two_plants`.", ""]
    if reversed_:
        out += ["**The ranking differs** in: "
                + "; ".join(f"`{n}` by {r.metric.label} "
                            f"({', '.join(f'{a} / {b}' for a, b in r.reversals)})"
                            for n, r in reversed_) + ".", ""]
    else:
        out += ["**The ranking of the enforcers is the same on both plants** for every scenario and ranking metric.",
                ""]
    return "\n".join(out + body)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.two_plants", description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS), help="comma-separated scenario names")
    parser.add_argument("--hrom-dir", default="reports", help="directory holding the HROM results <dir>/<scenario>")
    parser.add_argument("--mujoco-dir", default="reports/mujoco", help="directory holding the MuJoCo results")
    parser.add_argument("--out", default="reports/two_plants.md", help="the page to write")
    parser.add_argument("--solvers", action="store_true",
                        help="also the rows of the enforcers' other solvers (qp:..., mpc:...)")
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
        names = [s for s in args.scenarios.split(",") if s]
        if not names:
            raise InputError("--scenarios", args.scenarios, "one or more scenario names")
        page = build_page(names, Path(args.hrom_dir), Path(args.mujoco_dir), args.solvers)
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(out.suffix + ".tmp")
        tmp.write_text(page, encoding="utf-8")
        tmp.replace(out)
    except GrfbenchError as exc:
        print(f"two_plants: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"two_plants: error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
