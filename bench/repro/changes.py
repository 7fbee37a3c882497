"""What changed between two versions of a result table (``summary.csv`` or ``sweep.csv``), timing aside.

:func:`table_changes` compares an old and a new table row by row (rows keyed by the enforcer and, in a
sweep, the swept parameter) over every column they share except the timing columns
(:func:`is_timing_column`), which differ from one run to the next on any machine. A value counts as
changed when it is not exactly the same (empty, NaN and NA count as the same). Rows present in only one
table and columns added or removed are reported too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import pandas as pd

#: Summary columns that measure time (machine load, not the closed-loop result); never compared.
#: Each must be a column of :data:`bench.store.summary.SUMMARY_COLUMNS` (tested).
TIMING_COLUMNS: tuple[str, ...] = (
    "wall_time_s",
    "compute_median_us",
    "compute_p95_us",
    "compute_p99_us",
    "compute_max_us",
    "solver_internal_median_us",
    "loop_steps_per_s",
    "realtime_factor",
)


def is_timing_column(name: str) -> bool:
    """True for :data:`TIMING_COLUMNS`, any column in micro- or nanoseconds (name ending ``_us``, ``_ns``) and
    any ratio of times (``*_ratio_to_*``, ``*_share_of_*``: the kernel timing's tables,
    bench/timing/kernel_tables.py)."""
    return (name in TIMING_COLUMNS or name.endswith(("_us", "_ns")) or "_ratio_to_" in name
            or "_share_of_" in name)


@dataclass(frozen=True)
class Change:
    """One difference: the result, the row (e.g. ``erg`` or ``erg @ mu_s=0.04``), the metric, old and new value as
    text."""

    result: str
    row: str
    metric: str
    old: str
    new: str


def read_table(path: str | Path) -> pd.DataFrame | None:
    """A stored table as written (no schema coercion, so tables of other schema versions compare too); None if absent
    or unreadable."""
    try:
        return pd.read_csv(path, keep_default_na=True)
    except (OSError, ValueError, pd.errors.ParserError):
        return None


def table_changes(result: str, old: pd.DataFrame | None, new: pd.DataFrame | None, keys: Sequence[str]) -> list[Change]:
    """Every difference between ``old`` and ``new`` beyond the timing columns.

    Parameters
    ----------
    result : str
        Name of the result (the first column of the change table).
    old, new : DataFrame or None
        The tables before and after; None when absent (then a single row says so).
    keys : sequence of str
        Columns identifying a row (``["enforcer"]``, plus the swept parameter in a sweep).
    """
    if old is None and new is None:
        return []
    if old is None or new is None:
        return [Change(result, "(table)", "(all)", "absent" if old is None else "present",
                       "absent" if new is None else "present")]
    keys = [k for k in keys if k in old.columns and k in new.columns]
    changes: list[Change] = []
    for name in [c for c in new.columns if c not in old.columns]:
        changes.append(Change(result, "(columns)", name, "absent", "added"))
    for name in [c for c in old.columns if c not in new.columns]:
        changes.append(Change(result, "(columns)", name, "present", "removed"))
    compared = [c for c in old.columns if c in new.columns and c not in keys and not is_timing_column(c)]
    old_rows = _rows(old, keys)
    new_rows = _rows(new, keys)
    for key, row in new_rows.items():
        label = _label(key, keys)
        if key not in old_rows:
            changes.append(Change(result, label, "(row)", "absent", "added"))
            continue
        before = old_rows[key]
        for name in compared:
            if not _same(before[name], row[name]):
                changes.append(Change(result, label, name, _text(before[name]), _text(row[name])))
    for key in old_rows:
        if key not in new_rows:
            changes.append(Change(result, _label(key, keys), "(row)", "present", "removed"))
    return changes


def _rows(frame: pd.DataFrame, keys: Sequence[str]) -> dict[tuple, dict[str, Any]]:
    out = {}
    for record in frame.to_dict("records"):
        out[tuple(_key_value(record[k]) for k in keys)] = record
    return out


def _key_value(value: Any) -> Any:
    """A key cell as a dictionary key: an empty cell (NaN, which never equals itself) is ``""`` in both tables."""
    if _missing(value):
        return ""
    if isinstance(value, float):
        return round(value, 12)
    return value


def _label(key: tuple, keys: Sequence[str]) -> str:
    if not keys:
        return "(row)"
    head = str(key[0])
    rest = ", ".join(f"{name}={_text(value)}" for name, value in zip(keys[1:], key[1:]))
    return f"{head} @ {rest}" if rest else head


def _missing(value: Any) -> bool:
    if value is None or value is pd.NA or value == "":  # an empty CSV cell reads back as NaN
        return True
    return isinstance(value, float) and math.isnan(value)


def _same(a: Any, b: Any) -> bool:
    if _missing(a) or _missing(b):
        return _missing(a) and _missing(b)
    if (isinstance(a, (int, float)) and isinstance(b, (int, float))
            and not isinstance(a, bool) and not isinstance(b, bool)):
        return float(a) == float(b)
    return str(a) == str(b)


def _text(value: Any) -> str:
    if _missing(value):
        return "–"
    if isinstance(value, float):
        short = f"{value:.6g}"
        return short if float(short) == value else repr(value)
    return str(value)


def format_changes(changes: Sequence[Change], results: Sequence[str]) -> str:
    """The change table as aligned text; every result of ``results`` without a change gets one line saying so."""
    lines = []
    changed = {c.result for c in changes}
    if changes:
        header = ("result", "row", "metric", "old", "new")
        rows = [header] + [(c.result, c.row, c.metric, c.old, c.new) for c in changes]
        widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
        for row in rows:
            lines.append("  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip())
    for name in results:
        if name not in changed:
            lines.append(f"{name}: no change beyond the timing columns")
    return "\n".join(lines)
