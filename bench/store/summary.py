"""The summary table: its columns declared up front (:data:`SUMMARY_COLUMNS`) and :class:`ResultsTable`.

In the manner of qpbenchmark's ``results.py``: the table's columns are declared here once, a row is identified
by its key columns (the enforcer label, plus the swept parameters in a sweep), and :meth:`ResultsTable.update`
replaces the row with the same key, so running a case twice leaves one row (idempotent updates). The table is
written atomically (:mod:`bench.store.atomic`) as ``summary.csv`` and read back strictly (:mod:`bench.store.logs`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import pandas as pd

from bench.analysis.metrics import METRICS
from bench.store.atomic import atomic_write_text
from bench.store.columns import ResultsSchemaError, coerce_columns, one_line, plain_value
from bench.store.logs import read_csv_checked
from plant.exceptions import InputError


@dataclass(frozen=True)
class SummaryColumn:
    """One column of the summary table: name, pandas dtype, unit and meaning."""

    name: str
    dtype: str
    unit: str
    description: str


#: The per-run metrics stored in the table, in the order of :data:`bench.analysis.metrics.METRICS` (where they are
#: declared).
METRIC_COLUMNS: tuple[SummaryColumn, ...] = tuple(
    SummaryColumn(m.name, m.dtype, m.unit, m.description) for m in METRICS if m.tabulated
)

#: Columns every row has before the metrics.
STATUS_COLUMNS: tuple[SummaryColumn, ...] = (
    SummaryColumn("enforcer", "string", "-", "enforcer label (registry name, ':solver' if one was chosen)"),
    SummaryColumn("status", "string", "-", "'ok', or 'failed' when the run raised (see error)"),
    SummaryColumn("error", "string", "-", "the error of a failed run ('' when ok)"),
    SummaryColumn("wall_time_s", "float64", "s", "wall-clock time of the whole run"),
)

#: Metric columns added after tables were first published: a stored table without them still loads (NA).
ADDED_COLUMNS: tuple[str, ...] = ("model_unknown_steps",
                                  "actuator_saturated_steps", "actuator_saturated_fraction",  # issue 26
                                  "joint_stop_steps", "leg_force_peak_N",
                                  *(f"model_violation_{what}"
                                    for cls in ("friction", "unilateral", "force_bound", "workspace")
                                    for what in (f"steps_{cls}", f"max_{cls}_N")),  # issue 26: the row classes
                                  "cross_track_rms_m", "cross_track_max_m", "heading_error_rms_deg",  # issue 21
                                  "path_progress_m", "path_speed_mps",
                                  "loop")  # issue 23

SUMMARY_COLUMNS: tuple[SummaryColumn, ...] = STATUS_COLUMNS + METRIC_COLUMNS
METRIC_NAMES: tuple[str, ...] = tuple(c.name for c in METRIC_COLUMNS)
SUMMARY_NAMES: tuple[str, ...] = tuple(c.name for c in SUMMARY_COLUMNS)


class ResultsTable:
    """The summary table: one row per key (enforcer, plus any parameter columns), declared schema.

    Parameters
    ----------
    parameter_columns : sequence of str
        Extra key columns placed after ``enforcer`` (the swept parameters of a sweep), float64.
    """

    def __init__(self, parameter_columns: Iterable[str] = ()) -> None:
        self.parameter_columns: tuple[str, ...] = tuple(parameter_columns)
        for name in self.parameter_columns:
            if name in SUMMARY_NAMES:
                raise InputError("parameter_columns", name,
                                 f"a name not already a summary column ({', '.join(SUMMARY_NAMES)})")
        self.key_columns: tuple[str, ...] = ("enforcer",) + self.parameter_columns
        self._rows: dict[tuple, dict[str, Any]] = {}

    # ----------------------------------------------------------------- schema
    @property
    def columns(self) -> tuple[str, ...]:
        """All column names, in order: enforcer, parameters, status columns, metrics."""
        return ("enforcer",) + self.parameter_columns + SUMMARY_NAMES[1:]

    @property
    def dtypes(self) -> dict[str, str]:
        """Column name -> pandas dtype."""
        out = {c.name: c.dtype for c in SUMMARY_COLUMNS}
        out.update({name: "float64" for name in self.parameter_columns})
        return {name: out[name] for name in self.columns}

    # ---------------------------------------------------------------- updates
    def update(
        self,
        enforcer: str,
        summary: Mapping[str, Any] | None = None,
        *,
        parameters: Mapping[str, float] | None = None,
        status: str = "ok",
        error: str = "",
        wall_time_s: float = float("nan"),
    ) -> None:
        """Insert or replace the row of ``(enforcer, parameters)``.

        Metrics missing from ``summary`` (e.g. a failed run) are left empty (NA);
        keys of ``summary`` that are not declared metrics are ignored.
        """
        if not isinstance(enforcer, str) or not enforcer:
            raise InputError("enforcer", enforcer, "a non-empty string")
        parameters = dict(parameters or {})
        if set(parameters) != set(self.parameter_columns):
            raise InputError("parameters", sorted(parameters), f"exactly the keys {list(self.parameter_columns)}")
        row: dict[str, Any] = {"enforcer": enforcer}
        for name in self.parameter_columns:
            row[name] = float(parameters[name])
        row["status"] = str(status)
        row["error"] = one_line(str(error))
        row["wall_time_s"] = float(wall_time_s)
        summary = summary or {}
        for name in METRIC_NAMES:
            row[name] = plain_value(summary.get(name))
        self._rows[self._key(row)] = row

    def _key(self, row: Mapping[str, Any]) -> tuple:
        return tuple(row[name] for name in self.key_columns)

    def __len__(self) -> int:
        return len(self._rows)

    # ------------------------------------------------------------ conversions
    def to_frame(self) -> pd.DataFrame:
        """The table as a DataFrame with the declared columns and dtypes, rows in first-insertion order."""
        rows = list(self._rows.values())
        frame = pd.DataFrame(rows, columns=list(self.columns))
        return coerce_columns(frame, self.dtypes)

    def save(self, path: str | os.PathLike) -> None:
        """Write the table as CSV, atomically."""
        atomic_write_text(path, self.to_frame().to_csv(index=False))

    @classmethod
    def from_frame(cls, frame: pd.DataFrame, source: str = "summary table") -> "ResultsTable":
        """Rebuild a table from a DataFrame (e.g. read from CSV).

        Raises :class:`ResultsSchemaError` on a bad header, a value that is not of its column's type
        (naming ``source``, the CSV line and the column: nothing is coerced silently), a row without
        an enforcer or with a status other than ``ok``/``failed`` (a truncated file), or no row at all.
        """
        frame = frame.copy()
        for name in ADDED_COLUMNS:  # tables written before the column existed: unknown, not zero
            if name not in frame.columns:
                frame[name] = pd.NA
        names = list(frame.columns)
        missing = [n for n in SUMMARY_NAMES if n not in names]
        if missing:
            raise ResultsSchemaError(f"summary table misses the declared columns {missing}")
        parameters = [n for n in names if n not in SUMMARY_NAMES]
        table = cls(parameters)
        if frame.empty:
            raise ResultsSchemaError(f"{source}: no rows (an empty or truncated table)")
        frame = coerce_columns(frame[list(table.columns)], table.dtypes, source)
        for i, (enforcer, status) in enumerate(zip(frame["enforcer"], frame["status"])):
            if enforcer is pd.NA or not str(enforcer).strip() or status not in ("ok", "failed"):
                raise ResultsSchemaError(f"{source}: line {i + 2}: enforcer = {enforcer!s}, status = {status!s}: "
                                         "expected an enforcer label and status 'ok' or 'failed' "
                                         "(truncated or edited file?)")
        for record in frame.to_dict("records"):
            row = {name: plain_value(record[name]) for name in table.columns}
            table._rows[table._key(row)] = row
        return table

    @classmethod
    def load(cls, path: str | os.PathLike) -> "ResultsTable":
        """Read a table written by :meth:`save`."""
        frame = read_csv_checked(path, {"error": "string", "enforcer": "string", "status": "string"}, "summary")
        return cls.from_frame(frame, str(path))
