"""The two tables of a robustness map: ``trials.parquet`` (one row per trial) and ``cells.csv`` (one per cell and
enforcer).

``trials.parquet``: ``cell`` (index in grid order), the varied keys (full dotted names), ``trial`` (index
within the cell), ``enforcer``, ``success`` (NA for a trial that failed to run), ``status``, ``error``, every
summary metric (:data:`bench.analysis.metrics.SUMMARY_KEYS`), ``draws`` (the trial's scenario overrides as JSON:
``grfbench run --set KEY=VALUE`` reruns the trial alone) and one ``draw:KEY[i]`` column per drawn number,
``trial_id``, ``fingerprint``, and the timing columns (:data:`bench.runs.robust.trial.TIMING_COLUMNS`: wall, loop
and CPU time of the trial, the worker). Rows in
grid order (cell, trial, enforcer as given), whatever executor ran them and in whatever order.

``cells.csv``: per cell and enforcer, over the trials that ran (status ``ok``; a failed trial is counted
in ``failed`` and left out): ``trials``, ``failed``, ``successes``, ``success_rate`` with its 95 % Wilson
interval ``success_lo95`` / ``success_hi95``, ``falls``; for ``sliding_distance_m``,
``friction_limit_steps``, ``model_violation_steps`` and ``speed_rmse_mps`` the median and quartiles
(``_median``, ``_q25``, ``_q75``; the interquartile range is ``q75 - q25``), over every trial that ran,
fallen ones included (a fallen run stops early, so its totals cover a shorter time); and the paired
comparison with ``none`` on the same draws: ``vs_none_pairs``, ``vs_none_only_this`` / ``vs_none_only_none``
(trials only this enforcer / only ``none`` succeeded), ``vs_none_difference`` (success rate minus that of
``none``) and ``vs_none_mcnemar_p`` (exact two-sided McNemar). No timing column: the table is the same
whichever executor ran the trials.
"""

from __future__ import annotations

import json
import math
from typing import Any, Mapping

import numpy as np
import pandas as pd

from bench.analysis import stats
from bench.analysis.maps import BASELINE, CELL_METRICS
from bench.analysis.metrics import SUMMARY_KEYS
from bench.runs.robust.plan import Plan
from bench.store.summary import METRIC_COLUMNS

_METRIC_DTYPES: dict[str, str] = {c.name: c.dtype for c in METRIC_COLUMNS}
_METRIC_DTYPES.update({"fell_time_s": "float64", "fell_reason": "string"})


# ------------------------------------------------------------------ trials.parquet
def trials_frame(plan: Plan, records: Mapping[str, Mapping[str, Any]]) -> pd.DataFrame:
    """One row per planned trial (grid order) from the finished ``records`` (trial id -> record; all present)."""
    cells = {c.index: c for c in plan.cells}
    draw_columns = _draw_columns(plan)
    rows = []
    for trial in plan.trials:
        record = records[trial.trial_id]
        summary = record.get("summary") or {}
        ok = record.get("status") == "ok"
        row: dict[str, Any] = {"cell": trial.cell}
        row.update(cells[trial.cell].coordinates)
        row.update(trial=trial.trial, enforcer=trial.label,
                   success=bool(plan.success(summary)) if ok else None,
                   status=str(record.get("status", "failed")), error=str(record.get("error", "")))
        for key in SUMMARY_KEYS:
            row[key] = summary.get(key)
        row["draws"] = json.dumps(trial.overrides, sort_keys=True)
        for column, (key, index) in draw_columns.items():
            value = trial.overrides.get(key)
            row[column] = float(value[index] if index is not None else value) if value is not None else math.nan
        row.update(trial_id=trial.trial_id, fingerprint=trial.fingerprint,
                   wall_time_s=float(record.get("wall_time_s", math.nan)),
                   loop_time_s=float(_number(record.get("loop_time_s"))),
                   cpu_time_s=float(_number(record.get("cpu_time_s"))), worker=str(record.get("worker", "")))
        rows.append(row)
    frame = pd.DataFrame(rows)
    dtypes = {"cell": "int64", "trial": "int64", "enforcer": "string", "success": "boolean", "status": "string",
              "error": "string", "draws": "string", "trial_id": "string", "fingerprint": "string",
              "wall_time_s": "float64", "loop_time_s": "float64", "cpu_time_s": "float64", "worker": "string"}
    dtypes.update(_METRIC_DTYPES)
    dtypes.update({c: "float64" for c in draw_columns})
    for key in plan.keys:
        dtypes[key] = "int64" if all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in
                                     next(a for a in plan.axes if a.key == key).values) else "float64"
    for name, dtype in dtypes.items():
        if name in frame:
            if dtype == "float64":
                frame[name] = pd.to_numeric(frame[name], errors="coerce").astype("float64")
            else:
                frame[name] = frame[name].astype(dtype)
    return frame


def _number(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def _draw_columns(plan: Plan) -> dict[str, tuple[str, int | None]]:
    """``draw:KEY[i]`` column -> (override key, index or None for a scalar), over every trial's draws."""
    out: dict[str, tuple[str, int | None]] = {}
    for trial in plan.trials:
        for key, value in trial.overrides.items():
            if isinstance(value, (list, tuple)):
                for i in range(len(value)):
                    out.setdefault(f"draw:{key}[{i}]", (key, i))
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                out.setdefault(f"draw:{key}", (key, None))
    return out


def records_from_frame(frame: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """The finished records a stored ``trials.parquet`` holds (trial id -> record), to resume from."""
    out: dict[str, dict[str, Any]] = {}
    needed = {"trial_id", "fingerprint", "status", "error", *SUMMARY_KEYS}
    if not needed <= set(frame.columns):
        return out
    for row in frame.to_dict("records"):
        summary = {key: _plain(row[key]) for key in SUMMARY_KEYS} if row["status"] == "ok" else {}
        out[str(row["trial_id"])] = {
            "trial_id": str(row["trial_id"]), "fingerprint": str(row["fingerprint"]), "status": str(row["status"]),
            "error": "" if _plain(row["error"]) is None else str(row["error"]), "summary": summary,
            "wall_time_s": _plain(row.get("wall_time_s")), "loop_time_s": _plain(row.get("loop_time_s")),
            "cpu_time_s": _plain(row.get("cpu_time_s")),
            "worker": "" if _plain(row.get("worker")) is None else str(row.get("worker")),
        }
    return out


def _plain(value: Any) -> Any:
    """A parquet cell as the plain Python value a run's summary holds (NA -> None)."""
    if value is None or value is pd.NA:
        return None
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    return value


# ------------------------------------------------------------------ cells.csv
def cells_frame(plan: Plan, trials: pd.DataFrame) -> pd.DataFrame:
    """Per cell and enforcer: success rate and interval, quartiles of :data:`CELL_METRICS`, paired test vs ``none``."""
    rows = []
    has_baseline = BASELINE in plan.labels
    for cell in plan.cells:
        in_cell = trials[trials["cell"] == cell.index]
        ran = {label: in_cell[(in_cell["enforcer"] == label) & (in_cell["status"] == "ok")] for label in plan.labels}
        for label in plan.labels:
            ok = ran[label]
            n = int(len(ok))
            successes = int(ok["success"].sum()) if n else 0
            lo, hi = stats.wilson_interval(successes, n)
            row: dict[str, Any] = dict(cell.coordinates)
            row.update(enforcer=label, trials=n,
                       failed=int(((in_cell["enforcer"] == label) & (in_cell["status"] != "ok")).sum()),
                       successes=successes, success_rate=successes / n if n else math.nan,
                       success_lo95=lo, success_hi95=hi, falls=int(ok["fell"].astype(bool).sum()) if n else 0)
            for metric in CELL_METRICS:
                q25, q50, q75 = stats.quartiles(ok[metric].to_numpy(dtype=float, na_value=np.nan))
                row[f"{metric}_median"], row[f"{metric}_q25"], row[f"{metric}_q75"] = q50, q25, q75
            row.update(_paired(ok, ran.get(BASELINE)) if has_baseline and label != BASELINE else _no_pairs())
            rows.append(row)
    frame = pd.DataFrame(rows)
    for name in ("trials", "failed", "successes", "falls"):
        frame[name] = frame[name].astype("int64")
    for name in ("vs_none_pairs", "vs_none_only_this", "vs_none_only_none"):
        frame[name] = frame[name].astype("Int64")
    frame["enforcer"] = frame["enforcer"].astype("string")
    return frame


def _paired(this: pd.DataFrame, baseline: pd.DataFrame) -> dict[str, Any]:
    joined = this[["trial", "success"]].merge(baseline[["trial", "success"]], on="trial", suffixes=("", "_base"))
    if joined.empty:
        return _no_pairs()
    result = stats.paired_comparison(joined["success"].astype(bool).to_numpy(),
                                     joined["success_base"].astype(bool).to_numpy())
    return {"vs_none_pairs": result.n, "vs_none_only_this": result.only_first, "vs_none_only_none": result.only_second,
            "vs_none_difference": result.difference, "vs_none_mcnemar_p": result.p_value}


def _no_pairs() -> dict[str, Any]:
    return {"vs_none_pairs": pd.NA, "vs_none_only_this": pd.NA, "vs_none_only_none": pd.NA,
            "vs_none_difference": math.nan, "vs_none_mcnemar_p": math.nan}
