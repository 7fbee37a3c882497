"""Scenario files: the shipped names, paths, reading TOML and inheritance through ``[scenario] base``.

A scenario is named (``"paper"``: ``bench/scenario/shipped/paper.toml``) or given as a path. A file may inherit:
``[scenario] base = "paper"`` (a shipped scenario's name, or a path ending in ``.toml``, relative to the file's
directory) loads the base first (itself possibly inheriting, and validated as a scenario of its own, so that a
bad value in a base names the base's file), then merges the file's tables into it key by key; the
``[scenario]`` table is the file's own. :func:`resolved_table` returns the fully resolved table and the files it
came from; :meth:`bench.scenario.model.Scenario.from_dict` validates it. Format: docs/harness.md ("Scenario
files", "Inheritance").
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any, Mapping

from bench.scenario.keys import OWN_TABLE
from bench.scenario.validate import checked_tables, scenario_fields
from plant.exceptions import InputError, ScenarioError, UnknownNameError

SCENARIO_DIR = Path(__file__).resolve().parent / "shipped"
"""The shipped scenarios: one ``NAME.toml`` each."""


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``bench/scenario/shipped``."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """The file a scenario name (``"paper"``) or path names.

    Raises
    ------
    InputError
        If ``name_or_path`` is neither a string nor a path.
    UnknownNameError
        If a bare name is not a shipped scenario (lists the available ones).
    ScenarioError
        If the path is not an existing file.
    """
    if not isinstance(name_or_path, (str, Path)):
        raise InputError("scenario", name_or_path, "a scenario name, a path to a .toml file, or a Scenario")
    text = str(name_or_path)
    path = Path(text)
    if path.suffix != ".toml" and not path.exists():
        if text not in list_scenarios():
            raise UnknownNameError("scenario", text, list_scenarios())
        path = SCENARIO_DIR / f"{text}.toml"
    if not path.is_file():
        raise ScenarioError(str(path), "<file>", text, "an existing TOML file")
    return path


def read_table(path: Path, given: str) -> dict:
    """The TOML table of the scenario file ``path`` (``given``: how it was named, for the messages)."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(path), "<syntax>", str(exc), "valid TOML") from None
    except UnicodeDecodeError as exc:
        where = f"byte {exc.object[exc.start:exc.start + 1]!r} at offset {exc.start}"
        raise ScenarioError(str(path), "<encoding>", where, "a UTF-8 text file (TOML)") from None
    except OSError as exc:
        raise ScenarioError(str(path), "<file>", given, f"a readable TOML file ({exc.strerror or exc})") from None


# ---------------------------------------------------------------- inheritance
MAX_BASE_DEPTH = 100
"""Most files a scenario may inherit from through ``[scenario] base`` (its base, the base's base, ...).

Not a limit of time or memory: the chain is walked in a loop (not by recursion, so Python's stack sets no depth)
and loads in linear time, about 0.3 ms per level measured on this project's host (a chain of 100 one-line files
in 0.03 s; the recursive code of before spent 28 s on 1200 files, resolving every path of the chain at every
level, and ended in a RecursionError). It is a guard against a runaway (generated or mis-linked) chain, two
orders of magnitude above any real use (the shipped scenarios inherit through one file), which refuses such a
chain after reading 101 files, in about 10 ms; the files past it are never read."""

CHAIN_SHOWN = 3
"""Files of a cyclic chain a message names at each end (the middle of a longer chain is elided)."""


def resolved_table(data: Any, source: str) -> tuple[dict, tuple[str, ...]]:
    """The table ``data`` (read from ``source``) with its base chain merged in, and the files of that chain.

    Parameters
    ----------
    data : mapping
        A scenario table (checked: known sections and keys).
    source : str
        The file it was read from (a relative base path is taken from its directory), or ``"<dict>"``.

    Returns
    -------
    table : dict
        Every key of the chain, without ``base``; the ``[scenario]`` table is ``data``'s own.
    bases : tuple of str
        The files it inherits from, nearest first (empty without a base).

    Raises
    ------
    ScenarioError
        On ``scenario.base`` of the file whose base is missing, leads back into the chain, or would be the
        ``MAX_BASE_DEPTH + 1``-th (:data:`MAX_BASE_DEPTH`); any file's own bad key or value, naming that file.
    """
    chain = _base_chain(checked_tables(data, source), source)
    table = chain[-1][1]
    for (path, _), (child_source, child) in zip(reversed(chain), reversed(chain[:-1])):
        scenario_fields(table, path)  # the base is a scenario of its own: its bad values name its file
        meta = dict(child[OWN_TABLE])
        meta.pop("base")
        table = _merged(table, child)
        table[OWN_TABLE] = meta
    return table, tuple(path for path, _ in chain[1:])


def _base_chain(data: dict, source: str) -> list[tuple[str, dict]]:
    """``[(source, data), (its base's file, checked table), ...]`` up to the file without a base, read in a loop.

    Raises
    ------
    ScenarioError
        As :func:`resolved_table` says, for the base chain.
    """
    chain = [(source, data)]
    seen = {Path(source).resolve()} if source != "<dict>" else set()
    while "base" in chain[-1][1].get(OWN_TABLE, {}):
        child_source, child = chain[-1]
        base = child[OWN_TABLE]["base"]
        if len(chain) > MAX_BASE_DEPTH:
            raise ScenarioError(child_source, "scenario.base", base,
                                f"no further base: at most {MAX_BASE_DEPTH} bases below {source} "
                                "(a guard against a runaway chain)")
        path = _base_path(base, child_source)
        if path.resolve() in seen:
            raise ScenarioError(child_source, "scenario.base", base,
                                f"a base that does not lead back to a file of the chain "
                                f"({_chain_text([*(p for p, _ in chain), str(path)])})")
        seen.add(path.resolve())
        chain.append((str(path), checked_tables(read_table(path, base), str(path))))
    return chain


def _chain_text(files: list[str]) -> str:
    """``a.toml -> b.toml -> a.toml`` (file names; the message's first path is the full one), the middle elided past
    :data:`CHAIN_SHOWN` files at each end."""
    files = [Path(f).name for f in files]
    if len(files) > 2 * CHAIN_SHOWN:
        files = [*files[:CHAIN_SHOWN], f"... {len(files) - 2 * CHAIN_SHOWN} more", *files[-CHAIN_SHOWN:]]
    return " -> ".join(files)


def _base_path(base: Any, source: str) -> Path:
    """The file ``[scenario] base`` names: a path ending in ``.toml`` (relative to ``source``'s directory), or a
    shipped scenario's name."""
    if not isinstance(base, str) or not base:
        raise ScenarioError(source, "scenario.base", base, "a shipped scenario's name or a path to a .toml file")
    if base.endswith(".toml"):
        path = Path(base)
        if not path.is_absolute() and source != "<dict>":
            path = Path(source).parent / path
    else:
        if base not in list_scenarios():
            raise ScenarioError(source, "scenario.base", base,
                                f"a shipped scenario (one of: {', '.join(list_scenarios())}) or a path to a .toml file")
        path = SCENARIO_DIR / f"{base}.toml"
    if not path.is_file():
        raise ScenarioError(source, "scenario.base", base, f"an existing scenario file ({path} is not one)")
    return path


def _merged(base: Mapping[str, Mapping[str, Any]], child: Mapping[str, Mapping[str, Any]]) -> dict:
    """``base`` with ``child``'s tables merged in key by key (a new dict; base order, new keys after)."""
    out = {section: (table if isinstance(table, list) else dict(table))
           for section, table in copy.deepcopy(dict(base)).items()}
    for section, table in child.items():
        if isinstance(table, list):  # an array of tables ([[events]]) replaces the base's
            out[section] = copy.deepcopy(table)
        else:
            out.setdefault(section, {}).update(copy.deepcopy(dict(table)))
    return out
