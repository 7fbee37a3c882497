"""Indexed scenario overrides: one element of a list-valued key, ``initial.com_offset_m[1]`` or ``controller.kp[2]``.

:meth:`bench.scenario.Scenario.with_overrides` takes ``SECTION.KEY`` for a whole value and, through
:func:`set_indexed`, ``SECTION.KEY[i]`` (``[i][j]`` for a list of lists, e.g. ``robot.hip_offsets[0][1]``) for
one number of a list, so that ``--set``, ``--grid`` and ``--vary`` can change one component (the lateral
initial offset, one gain) without restating the others. The list is the scenario's resolved value (its file,
its base or :data:`bench.scenario.DEFAULTS`); the index must exist. The edited table is validated as a whole
afterwards, like every override.

The arrays of tables are addressed the same way: ``events[i].FIELD`` (one field of the ``i``-th
``[[events]]`` entry in file order, e.g. ``events[0].t_s``; ``events[0].force_N[1]`` one component of a
push's force) and ``ground.patches[i].FIELD`` (``ground.patches[0].mu_s``). A push also takes the derived
field ``events[i].force_magnitude_N``: its force scaled to that magnitude [N], the direction kept.
"""

from __future__ import annotations

import copy
import math
import re
from typing import Any, Mapping

import numpy as np

from plant.exceptions import ScenarioError

_TOKEN = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]")

#: The fields an override may set on an entry of an array of tables (the event's ``type`` is not one of them).
EVENT_FIELDS: dict[str, tuple[str, ...]] = {
    "push": ("t_s", "force_N", "duration_s", "force_magnitude_N"),
    "speed": ("t_s", "speed_mps", "ramp_s"),
    "payload": ("t_s", "mass_kg"),
}
PATCH_FIELDS: tuple[str, ...] = ("x_min_m", "x_max_m", "mu_s", "mu_c")

_INDEXED = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\.([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])+)$")


def is_indexed(key: str) -> bool:
    """True for ``SECTION.KEY[i]...`` keys."""
    return "[" in str(key)


def set_indexed(data: dict, key: str, value: Any, *, source: str, sections: Mapping[str, tuple[str, ...]],
                defaults: Mapping[str, Mapping[str, Any]]) -> None:
    """Set one element of a list-valued key of the scenario table ``data`` in place.

    Parameters
    ----------
    data : dict
        The scenario's resolved table (edited in place).
    key : str
        ``SECTION.KEY[i]`` or ``SECTION.KEY[i][j]``.
    value : number
        The element's new value.
    source : str
        For the error message.
    sections, defaults
        The scenario's sections with their keys, and the defaults of the keys it reads itself.

    Raises
    ------
    ScenarioError
        Naming ``key``: not of the form ``SECTION.KEY[i]``, an unknown section or key, a key that is not a list
        here, or an index out of range.
    """
    text = str(key)
    if text.startswith("events[") or text.startswith("ground.patches["):
        _set_entry(data, text, value, source=source)
        return
    match = _INDEXED.match(text)
    allowed = "SECTION.KEY[i] with an index into a list-valued key (e.g. initial.com_offset_m[1])"
    if match is None:
        raise ScenarioError(source, text, value, allowed)
    section, name, brackets = match.groups()
    if section not in sections or name not in sections[section] or text.startswith("scenario."):
        raise ScenarioError(source, text, value, f"{allowed}; {section}.{name} is not a scenario key")
    if isinstance(value, (list, tuple, dict)):
        raise ScenarioError(source, text, value, "one number for one element (set the whole key without [i])")
    indices = [int(i) for i in re.findall(r"\[(\d+)\]", brackets)]
    table = data.setdefault(section, {})
    if name not in table:
        default = defaults.get(section, {}).get(name)
        if not isinstance(default, list):
            raise ScenarioError(source, text, value, f"an element of a list the scenario holds ({section}.{name} is "
                                "not set here: set the whole key)")
        table[name] = copy.deepcopy(default)
    target = table
    step: Any = name
    for depth, index in enumerate(indices):
        container = target[step]
        if not isinstance(container, list) or not 0 <= index < len(container):
            where = f"{section}.{name}" + "".join(f"[{i}]" for i in indices[:depth])
            size = f"a list of {len(container)}" if isinstance(container, list) else "not a list"
            raise ScenarioError(source, text, value, f"an index into {where} ({size})")
        target, step = container, index
    target[step] = value


def _tokens(text: str) -> list[Any] | None:
    """``"events[0].force_N[1]"`` -> ``["events", 0, "force_N", 1]`` (None when malformed)."""
    out: list[Any] = []
    position = 0
    for match in _TOKEN.finditer(text):
        if match.start() != position or (match.group(0).startswith(".") and not out):
            return None
        out.append(match.group(1) if match.group(1) is not None else int(match.group(2)))
        position = match.end()
    return out if position == len(text) and out else None


def _set_entry(data: dict, text: str, value: Any, *, source: str) -> None:
    """Set a field of an ``[[events]]`` or ``[[ground.patches]]`` entry (``events[i].FIELD[j]``) in place."""
    tokens = _tokens(text)
    patches = text.startswith("ground.")
    head = ["ground", "patches"] if patches else ["events"]
    form = "ground.patches[i].FIELD" if patches else "events[i].FIELD or events[i].FIELD[j]"
    n = len(head)
    if tokens is None or tokens[:n] != head or len(tokens) not in (n + 2, n + 3) or not isinstance(tokens[n], int) \
            or not isinstance(tokens[n + 1], str) or (len(tokens) == n + 3 and not isinstance(tokens[n + 2], int)):
        raise ScenarioError(source, text, value, f"a key of the form {form}")
    index, name = tokens[n], tokens[n + 1]
    entries = data.get("ground", {}).get("patches") if patches else data.get("events")
    where = "ground.patches" if patches else "events"
    if not isinstance(entries, list) or not 0 <= index < len(entries):
        size = len(entries) if isinstance(entries, list) else 0
        raise ScenarioError(source, text, value, f"an index into {where} (the scenario has {size} entr"
                            f"{'y' if size == 1 else 'ies'}{'' if size else ': none to vary'})")
    entry = entries[index]
    if patches:
        allowed = PATCH_FIELDS
    else:
        kind = entry.get("type") if isinstance(entry, dict) else None
        allowed = EVENT_FIELDS.get(kind, ())
    if name not in allowed:
        what = "a friction patch" if patches else f"a {entry.get('type')} event ({where}[{index}])"
        raise ScenarioError(source, text, value, f"a field of {what}, one of: {', '.join(allowed)}")
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if name == "force_magnitude_N":
        if len(tokens) != n + 2 or isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value < 0.0:
            raise ScenarioError(source, text, value, "one finite magnitude >= 0 [N]")
        force = np.asarray(entry.get("force_N"), dtype=float)
        norm = float(np.linalg.norm(force))
        if not norm > 0.0:
            raise ScenarioError(source, text, value, f"a push with a direction ({where}[{index}].force_N is zero)")
        entry["force_N"] = [float(v) for v in force * (float(value) / norm)]
        return
    if len(tokens) == n + 2:
        entry[name] = value
        return
    if isinstance(value, (list, tuple, dict)):
        raise ScenarioError(source, text, value, "one number for one element (set the whole field without [j])")
    container, j = entry.get(name), tokens[n + 2]
    if not isinstance(container, list) or not 0 <= j < len(container):
        size = f"a list of {len(container)}" if isinstance(container, list) else "not a list"
        raise ScenarioError(source, text, value, f"an index into {where}[{index}].{name} ({size})")
    container[j] = value
