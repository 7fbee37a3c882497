"""The results manifest (``reports/manifest.toml``): every committed result and the command that makes it.

Format: one ``[[result]]`` table per result directory, in the order ``grfbench reproduce`` runs them::

    [[result]]
    name = "paper"                                        # unique; what --only selects
    description = "the paper's scenario, every enforcer"  # optional, free text
    command = "grfbench compare --scenario paper --out reports/paper"

``command`` is the exact ``grfbench`` command line (``run``, ``compare`` or ``sweep``: the verbs that write
a result directory); its paths are relative to the manifest's root, the directory above the one holding
the manifest (the repository root for ``reports/manifest.toml``). An optional ``then`` lists commands run
after it on its result, in order: ``grfbench animate`` lines that write an animation into the result
directory (``then = ["grfbench animate reports/slippery --t0 0.4 --t1 2.4"]``). Any other key, a missing
or repeated name, a command that is not ``grfbench ...`` or does not split as a shell line raises
:class:`ManifestError`; :mod:`bench.repro.reproduce` also runs every command through the CLI's parser.
"""

from __future__ import annotations

import re
import shlex
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from plant.exceptions import InputError

#: Where the committed results' manifest lives, relative to the source root.
MANIFEST_RELATIVE = Path("reports") / "manifest.toml"

#: Keys a ``[[result]]`` table may have, and whether each is required.
ENTRY_KEYS: dict[str, bool] = {"name": True, "command": True, "description": False, "then": False}

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


class ManifestError(InputError):
    """A manifest does not parse or has a bad entry; the message names the file and the entry."""

    def __init__(self, path: str, key: str, value: Any, allowed: str) -> None:
        super().__init__(f"{path}: {key}", value, allowed)
        self.path = path
        self.key = key


@dataclass(frozen=True)
class ManifestEntry:
    """One committed result: its name, the command that produces it, what it is.

    Attributes
    ----------
    name : str
        Unique name (``--only`` selects by it).
    command : str
        The ``grfbench ...`` command line, as written in the manifest.
    description : str
        Free text ('' when absent).
    argv : tuple of str
        ``command`` split as a shell line, without the leading ``grfbench``.
    then : tuple of str
        The commands run after ``command`` on its result, as written (``()`` when absent).
    then_argv : tuple of tuple of str
        Each of ``then`` split as a shell line, without the leading ``grfbench``.
    """

    name: str
    command: str
    description: str
    argv: tuple[str, ...]
    then: tuple[str, ...] = ()
    then_argv: tuple[tuple[str, ...], ...] = ()


@dataclass(frozen=True)
class Manifest:
    """A loaded manifest: its file, the root its commands run in, and its entries in order."""

    path: Path
    root: Path
    entries: tuple[ManifestEntry, ...]

    @property
    def names(self) -> list[str]:
        """Entry names, in manifest order."""
        return [e.name for e in self.entries]

    def select(self, names: list[str] | None) -> list[ManifestEntry]:
        """The entries named in ``names`` (manifest order), or all of them when ``names`` is None or empty.

        Raises
        ------
        InputError
            Naming ``--only`` for a name that is not in the manifest.
        """
        if not names:
            return list(self.entries)
        unknown = [n for n in names if n not in self.names]
        if unknown:
            raise InputError("--only", unknown[0], f"a result name of {self.path}: one of {', '.join(self.names)}")
        return [e for e in self.entries if e.name in set(names)]


def load_manifest(path: str | Path) -> Manifest:
    """Read and check a manifest file.

    Raises
    ------
    ManifestError
        If the file is missing, is not valid TOML, has a key other than ``result``, no entry, or an entry
        with an unknown key, a missing, malformed or repeated ``name``, or a ``command`` that is not a
        ``grfbench`` command line.
    """
    file = Path(path)
    where = str(path)
    try:
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ManifestError(where, "<file>", str(path), f"a readable manifest file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ManifestError(where, "<file>", str(path), "a UTF-8 text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ManifestError(where, "<syntax>", str(exc), "valid TOML") from None
    extra = sorted(set(data) - {"result"})
    if extra:
        raise ManifestError(where, extra[0], data[extra[0]], "only [[result]] tables at the top level")
    tables = data.get("result")
    if not isinstance(tables, list) or not tables:
        raise ManifestError(where, "result", tables, "at least one [[result]] table")
    entries: list[ManifestEntry] = []
    seen: set[str] = set()
    for index, table in enumerate(tables):
        entry = _entry(where, index, table)
        if entry.name in seen:
            raise ManifestError(where, f"result[{index}].name", entry.name, "a name not used by another result")
        seen.add(entry.name)
        entries.append(entry)
    return Manifest(path=file, root=file.resolve().parent.parent, entries=tuple(entries))


def _entry(where: str, index: int, table: Any) -> ManifestEntry:
    key = f"result[{index}]"
    if not isinstance(table, dict):
        raise ManifestError(where, key, table, "a [[result]] table")
    unknown = sorted(set(table) - set(ENTRY_KEYS))
    if unknown:
        raise ManifestError(where, f"{key}.{unknown[0]}", table[unknown[0]], f"one of the keys {', '.join(ENTRY_KEYS)}")
    for name, required in ENTRY_KEYS.items():
        if required and name not in table:
            raise ManifestError(where, f"{key}.{name}", None, f"a {name} (required)")
        if name == "then":
            continue
        if name in table and not isinstance(table[name], str):
            raise ManifestError(where, f"{key}.{name}", table[name], "a string")
    name = table["name"]
    if not _NAME.fullmatch(name):
        raise ManifestError(where, f"{key}.name", name, "a name of letters, digits, '_', '.', '-'")
    command = table["command"]
    then = table.get("then", [])
    if not isinstance(then, list) or not all(isinstance(c, str) for c in then):
        raise ManifestError(where, f"{name}.then", then, "a list of command lines 'grfbench animate ...'")
    return ManifestEntry(name=name, command=command, description=table.get("description", ""),
                         argv=_argv(where, f"{name}.command", command), then=tuple(then),
                         then_argv=tuple(_argv(where, f"{name}.then[{i}]", c) for i, c in enumerate(then)))


def _argv(where: str, key: str, command: str) -> tuple[str, ...]:
    """``command`` split as a shell line, without the leading ``grfbench``."""
    try:
        words = shlex.split(command)
    except ValueError as exc:
        raise ManifestError(where, key, command, f"a shell command line ({exc})") from None
    if len(words) < 2 or words[0] != "grfbench":
        raise ManifestError(where, key, command, "a command line 'grfbench VERB ...'")
    return tuple(words[1:])
