"""Typed columns of the stored tables: the error a stored table raises, plain cell values, casting to declared dtypes.

:func:`coerce_columns` casts a table to its declared dtypes; given the file it was read from, a value that is not of
its column's type raises :class:`ResultsSchemaError` naming the file, the CSV line and the column (nothing is
coerced silently). Used by the summary table (:mod:`bench.store.summary`) and the checked readers
(:mod:`bench.store.logs`).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
import pandas as pd

from plant.exceptions import GrfbenchError


class ResultsSchemaError(GrfbenchError, ValueError):
    """A stored result file does not have the declared form (columns, types, rows; parquet or JSON unreadable)."""


def one_line(text: str, limit: int = 300) -> str:
    """``text`` on one line (runs of whitespace made one space), cut to ``limit`` characters ending in ``...``."""
    line = " ".join(text.split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def plain_value(value: Any) -> Any:
    """NumPy scalars -> Python scalars; NaN/NA/None -> None."""
    if value is None or value is pd.NA:
        return None
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


_TRUE = ("true", "1", "1.0")
_FALSE = ("false", "0", "0.0")


def coerce_columns(frame: pd.DataFrame, dtypes: Mapping[str, str], source: str | None = None) -> pd.DataFrame:
    """Cast every column to its declared dtype. With ``source`` (a stored file) a value that is not of its
    column's type (``maybe`` in a boolean, ``abc`` or ``1.5`` in an integer column) raises
    :class:`ResultsSchemaError` naming the file, the CSV line and the column; without it (tables built in
    memory) such values become NA."""
    out = frame.copy()

    def refuse(name: str, index: int, value: Any, what: str) -> None:
        if source is not None:
            raise ResultsSchemaError(f"{source}: line {index + 2}, column {name}: {value!r} is not {what}")

    for name, dtype in dtypes.items():
        col = out[name]
        if dtype == "boolean":
            values = []
            for i, v in enumerate(col):
                if plain_value(v) is None:
                    values.append(pd.NA)
                    continue
                text = str(v).strip().lower()
                if text not in _TRUE + _FALSE:
                    refuse(name, i, v, "a boolean (True or False)")
                values.append(text in _TRUE)
            col = pd.Series(values, index=col.index, dtype="object")
        elif dtype in ("Int64", "float64"):
            numbers = pd.to_numeric(col, errors="coerce")
            if source is not None:
                for i, (raw, num) in enumerate(zip(col, numbers)):
                    if plain_value(raw) is not None and pd.isna(num) and str(raw).strip().lower() not in ("nan", ""):
                        refuse(name, i, raw, "a number")
                    if dtype == "Int64" and not pd.isna(num) and math.isfinite(num) and num != round(num):
                        refuse(name, i, raw, "an integer")
            col = numbers.round() if dtype == "Int64" else numbers
        elif dtype == "string":
            col = col.map(lambda v: pd.NA if plain_value(v) is None else str(v))
        out[name] = col.astype(dtype)
    out["error"] = out["error"].fillna("")
    return out
