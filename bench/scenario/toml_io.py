"""Writing a scenario table back as TOML text: what a result's metadata stores and the fingerprint hashes.

:func:`dumps_toml` writes sections of scalars and lists, and arrays of tables (``[[events]]``,
``[[ground.patches]]``); reading it back with :mod:`tomllib` gives the same table
(:meth:`bench.scenario.model.Scenario.to_toml_text`). Format: docs/harness.md ("Scenario files").
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from plant.exceptions import InputError


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise InputError("scenario value", value, "a bool, number, string or list")


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Write a scenario table as TOML text: sections of scalars and lists, and arrays of tables
    (``[[events]]``, ``[[ground.patches]]``)."""
    lines: list[str] = []
    for section, table in data.items():
        if isinstance(table, list):  # an array of tables
            for entry in table:
                lines.append(f"[[{section}]]")
                lines.extend(f"{key} = {_toml_value(value)}" for key, value in entry.items())
                lines.append("")
            continue
        lines.append(f"[{section}]")
        nested = {key: value for key, value in table.items() if _table_list(value)}
        for key, value in table.items():
            if key not in nested:
                lines.append(f"{key} = {_toml_value(value)}")
        lines.append("")
        for key, entries in nested.items():
            for entry in entries:
                lines.append(f"[[{section}.{key}]]")
                lines.extend(f"{k} = {_toml_value(v)}" for k, v in entry.items())
                lines.append("")
    return "\n".join(lines)


def _table_list(value: Any) -> bool:
    """True for a non-empty list of tables (written as ``[[section.key]]``)."""
    return isinstance(value, list) and bool(value) and all(isinstance(v, Mapping) for v in value)
