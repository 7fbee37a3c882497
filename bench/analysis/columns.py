"""Reading a run's log by column, whether it is the log DataFrame or its columns before the frame is built.

:func:`bench.loop.log.log_columns` gives the log as a mapping ``column name -> array`` (the schema's dtypes), which
:func:`bench.loop.log.build_log` wraps in a DataFrame; a robustness trial keeps only the summary and never builds
the frame (``bench.run(..., keep_log=False)``). The metrics read either through :func:`column` and :func:`columns`,
so that one implementation summarises both and gives the same numbers (tests/bench/analysis/test_columns.py).
"""

from __future__ import annotations

from typing import Mapping, Sequence, Union

import numpy as np
import pandas as pd

LogTable = Union[pd.DataFrame, Mapping[str, np.ndarray]]
"""A log: the DataFrame of :mod:`bench.analysis.schema` or the mapping of its columns (same names and dtypes)."""


def column(table: LogTable, name: str) -> np.ndarray:
    """Column ``name`` of ``table`` as an array (a view where the table allows)."""
    values = table[name]
    return values.to_numpy() if isinstance(values, pd.Series) else np.asarray(values)


def columns(table: LogTable, names: Sequence[str]) -> np.ndarray:
    """Columns ``names`` of ``table`` side by side, (rows, len(names))."""
    if isinstance(table, pd.DataFrame):
        return table[list(names)].to_numpy()
    return np.column_stack([np.asarray(table[name]) for name in names])


def n_rows(table: LogTable) -> int:
    """The number of rows of ``table``."""
    if isinstance(table, pd.DataFrame):
        return len(table)
    return len(next(iter(table.values()))) if len(table) else 0


def take_rows(table: LogTable, keep: np.ndarray) -> LogTable:
    """The rows of ``table`` where ``keep`` (bool, one per row) holds: a slice (no copy) when they are all the rows
    from the first kept one on, as the walking rows of a run are (it stands, then walks)."""
    first = int(np.argmax(keep)) if keep.any() else len(keep)
    contiguous = bool(keep[first:].all())
    if isinstance(table, pd.DataFrame):
        return table.iloc[first:] if contiguous else table[keep]
    if contiguous:
        return {name: values[first:] for name, values in table.items()}
    return {name: np.asarray(values)[keep] for name, values in table.items()}
