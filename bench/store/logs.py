"""Log and table I/O: parquet logs checked against the log schema, checked readers of the stored CSV tables.

Every reader names the file in its one error: a missing, empty, truncated, non-UTF-8 or garbage file, a missing
column, a value not of its column's type (with the CSV line and column), a ``sweep.csv`` that does not hold the
cases its ``metadata.json`` describes.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Iterable, Mapping

import pandas as pd

from bench.analysis.schema import check_log
from bench.store.atomic import temporary_beside
from bench.store.columns import ResultsSchemaError, coerce_columns, one_line
from plant.exceptions import GrfbenchError, InputError


def write_log(log: pd.DataFrame, path: str | os.PathLike) -> None:
    """Check ``log`` against :mod:`bench.analysis.schema` and write it as parquet, atomically."""
    check_log(log)
    with temporary_beside(path) as tmp:
        log.to_parquet(tmp, index=False)


def read_log(path: str | os.PathLike) -> pd.DataFrame:
    """Read a parquet log and check it against the schema.

    Raises :class:`ResultsSchemaError` naming the file if it is not a readable parquet file (truncated,
    garbage), :class:`bench.analysis.schema.LogSchemaError` (with the file name) if its columns do not match.
    """
    log = read_parquet_checked(path)
    try:
        check_log(log)
    except GrfbenchError as exc:
        raise type(exc)(f"{path}: {exc}") from None
    return log


def read_parquet_checked(path: str | os.PathLike) -> pd.DataFrame:
    """``pd.read_parquet`` with one clear error naming the file for anything that is not a parquet table."""
    try:
        return pd.read_parquet(path)
    except FileNotFoundError:
        raise InputError("file", str(path), "an existing parquet file") from None
    except Exception as exc:  # pyarrow's ArrowInvalid / OSError on truncated or garbage files
        reason = f"{type(exc).__name__}: {one_line(str(exc), 160)}"
        raise ResultsSchemaError(f"{path}: not a readable parquet file ({reason})") from None


def read_csv_checked(path: str | os.PathLike, dtype: Mapping[str, str] | None = None, what: str = "table",
                     required: Iterable[str] = ()) -> pd.DataFrame:
    """``pd.read_csv`` with one clear error naming the file: missing, empty, not UTF-8, not CSV, or
    without the ``required`` columns."""
    try:
        frame = pd.read_csv(path, keep_default_na=True, dtype=dict(dtype or {}), encoding="utf-8")
    except FileNotFoundError:
        raise InputError(what, str(path), f"an existing {Path(path).name}") from None
    except pd.errors.EmptyDataError:
        raise ResultsSchemaError(f"{path}: empty file (expected a CSV table with a header)") from None
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError, TypeError) as exc:
        reason = f"{type(exc).__name__}: {one_line(str(exc), 160)}"
        raise ResultsSchemaError(f"{path}: not a readable CSV table ({reason})") from None
    missing = [c for c in required if c not in frame.columns]
    if missing:
        raise ResultsSchemaError(f"{path}: misses the columns {missing} (has {list(frame.columns)[:12]})")
    _check_complete_records(path)
    return frame


def _check_complete_records(path: str | os.PathLike) -> None:
    """Every record has the header's number of fields and the file ends with a newline (what grfbench
    writes): pandas would fill the fields of a row cut short with NaN without a word."""
    import csv
    import io

    text = Path(path).read_text(encoding="utf-8")
    if not text.endswith("\n"):
        raise ResultsSchemaError(f"{path}: the last line is not terminated (a truncated file)")
    rows = csv.reader(io.StringIO(text, newline=""))  # quoted fields may hold newlines
    header = next(rows, [])
    for line, row in enumerate(rows, start=2):
        if row and len(row) != len(header):
            raise ResultsSchemaError(f"{path}: line {line} has {len(row)} fields, the header {len(header)} "
                                     "(a truncated or edited file)")



#: Columns of ``timing.csv`` (:meth:`bench.timing.replay.ReplayTiming.table`) and their types.
TIMING_DTYPES: dict[str, str] = {
    "enforcer": "string", "calls": "Int64", "median_us": "float64", "p95_us": "float64", "p99_us": "float64",
    "max_us": "float64", "median_ratio_to_ref": "float64", "p99_ratio_to_ref": "float64", "status": "string",
    "error": "string",
}


def read_timing_csv(path: str | os.PathLike) -> pd.DataFrame:
    """Read ``timing.csv`` strictly: every column present and of its type, else one error naming file and line."""
    frame = read_csv_checked(path, {"enforcer": "string", "status": "string", "error": "string"}, "timing",
                             required=TIMING_DTYPES)
    if frame.empty:
        raise ResultsSchemaError(f"{path}: no rows (an empty or truncated table)")
    frame = coerce_columns(frame, TIMING_DTYPES, str(path))
    for i, (enforcer, status) in enumerate(zip(frame["enforcer"], frame["status"])):
        if enforcer is pd.NA or status is pd.NA:
            raise ResultsSchemaError(f"{path}: line {i + 2}: a row without enforcer or status (truncated file?)")
    return frame


def check_sweep_complete(sweep: pd.DataFrame, metadata: Mapping[str, Any], path: str | os.PathLike) -> None:
    """Refuse a ``sweep.csv`` that does not hold exactly the cases ``metadata.json`` describes (a truncated
    file, or a table of another sweep definition)."""
    values = metadata.get("sweep_values")
    enforcers = metadata.get("enforcers")
    param = metadata.get("sweep_parameter")
    if not isinstance(values, list) or not isinstance(enforcers, Mapping) or param not in sweep.columns:
        raise ResultsSchemaError(f"{path}: metadata.json does not describe this sweep (sweep_values, enforcers, "
                                 f"sweep_parameter {param!r})")
    expected = {(str(e), float(v)) for e in enforcers for v in values}
    found = [(str(e), float(v)) for e, v in zip(sweep["enforcer"], sweep[param])]
    if len(found) != len(expected) or set(found) != expected:
        missing = sorted(expected - set(found))[:3]
        extra = sorted(set(found) - expected)[:3]
        raise ResultsSchemaError(
            f"{path}: holds {len(found)} cases, metadata.json describes {len(expected)} "
            f"(missing e.g. {missing}, not described e.g. {extra}): truncated, or from another sweep definition")
