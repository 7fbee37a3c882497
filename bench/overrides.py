"""Indexed scenario overrides: one element of a list-valued key, ``initial.com_offset_m[1]`` or ``controller.kp[2]``.

:meth:`bench.scenario.Scenario.with_overrides` takes ``SECTION.KEY`` for a whole value and, through
:func:`set_indexed`, ``SECTION.KEY[i]`` (``[i][j]`` for a list of lists, e.g. ``robot.hip_offsets[0][1]``) for
one number of a list, so that ``--set``, ``--grid`` and ``--vary`` can change one component (the lateral
initial offset, one gain) without restating the others. The list is the scenario's resolved value (its file,
its base or :data:`bench.scenario.DEFAULTS`); the index must exist. The edited table is validated as a whole
afterwards, like every override.
"""

from __future__ import annotations

import copy
import re
from typing import Any, Mapping

from plant.exceptions import ScenarioError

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
