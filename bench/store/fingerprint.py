"""Result fingerprints: a hash of everything that determines a result's numbers.

A fingerprint has three parts, each a SHA-256 hex digest:

* ``files``: one hash per source file of the plant, the controller, the enforcers, the closed loop and
  the metrics, and of what turns a robustness map's trials into its tables (the draws, the success rule,
  the statistics): the files matched by :data:`FINGERPRINTED_SOURCES` (one list of globs, so a new module
  in ``plant/`` or ``governors/`` is covered without editing anything);
* ``scenario``: the resolved scenario text (the scenario file after ``--set`` overrides, as stored in
  ``metadata.json`` under ``scenario_toml``) and, for a sweep, the swept key and its values;
* ``options``: every enforcer run, by label, with its registry name and options.

``digest`` hashes the three together. The CLI, the report, the results storage, the replay timer and
the reproduce code are deliberately not fingerprinted: they do not change the closed-loop numbers (the
replay timer only changes the timing columns, which differ from run to run anyway).

:func:`for_definition` computes a fingerprint from a metadata-like mapping, so the same function serves
when a result is written (:func:`bench.store.metadata.collect_metadata`) and when ``grfbench reproduce --check``
recomputes what a manifest command would produce now (:mod:`bench.repro.reproduce`); :func:`differences` says
which parts differ.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from plant.exceptions import InputError

#: Format of the stored fingerprint; bump it when what is hashed changes (old results then check as stale).
FINGERPRINT_VERSION = 1

#: The fingerprinted source files, as globs relative to the source root (the directory that holds
#: ``plant/``, ``governors/`` and ``bench/``). The one place that says which code determines the numbers.
FINGERPRINTED_SOURCES: tuple[str, ...] = (
    "plant/**/*.py",  # the plant, its compiled twin, the controller
    "governors/**/*.py",  # the enforcers
    "bench/scenario/**/*.py",  # what a scenario file means: defaults, events, overrides, the trials' draws
    "bench/loop/**/*.py",  # the closed loop on either plant, and which enforcer a label builds
    "bench/analysis/**/*.py",  # the log schema, the summary metrics, the maps' statistics
    "bench/runs/robust/success.py",  # what a robustness map's trial counts as a success
    "bench/runs/robust/cells.py",  # how its trials become its tables
)

#: The source root of the code that is running.
SOURCE_ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Fingerprint:
    """What determines a result's numbers, hashed.

    Attributes
    ----------
    digest : str
        SHA-256 over the version and the three parts below.
    files : dict
        Source file path (relative to the source root, ``/``-separated) -> SHA-256 of its bytes.
    scenario : str
        SHA-256 of the resolved scenario text (and sweep grid).
    options : str
        SHA-256 of the enforcers and their options.
    version : int
        :data:`FINGERPRINT_VERSION` when it was computed.
    """

    digest: str
    files: dict[str, str]
    scenario: str
    options: str
    version: int = FINGERPRINT_VERSION

    def to_json(self) -> dict[str, Any]:
        """The form stored in ``metadata.json`` under ``fingerprint``."""
        return {
            "version": self.version,
            "digest": self.digest,
            "scenario": self.scenario,
            "options": self.options,
            "sources": list(FINGERPRINTED_SOURCES),
            "files": dict(sorted(self.files.items())),
        }

    @classmethod
    def from_json(cls, data: Any) -> "Fingerprint":
        """Read the stored form back.

        Raises
        ------
        InputError
            If ``data`` is not a stored fingerprint (missing or mistyped keys).
        """
        allowed = "a mapping with version (int), digest, scenario, options (str) and files (str -> str)"
        if not isinstance(data, Mapping):
            raise InputError("fingerprint", data, allowed)
        try:
            files = data["files"]
            fingerprint = cls(
                digest=str(data["digest"]),
                files={str(k): str(v) for k, v in dict(files).items()},
                scenario=str(data["scenario"]),
                options=str(data["options"]),
                version=int(data["version"]),
            )
        except (KeyError, TypeError, ValueError):
            raise InputError("fingerprint", data, allowed) from None
        return fingerprint


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _canonical(obj: Any) -> bytes:
    """Canonical JSON bytes of ``obj`` (sorted keys; anything not JSON as its ``str``)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str).encode("utf-8")


def source_files(root: str | Path = SOURCE_ROOT, patterns: tuple[str, ...] = FINGERPRINTED_SOURCES) -> list[str]:
    """The fingerprinted files under ``root``: relative ``/``-separated paths, sorted, ``__pycache__`` excluded.

    Raises
    ------
    InputError
        If a pattern matches no file (the list of globs no longer fits the source tree).
    """
    base = Path(root)
    found: set[str] = set()
    for pattern in patterns:
        matches = [p for p in base.glob(pattern) if p.is_file() and "__pycache__" not in p.parts]
        if not matches:
            raise InputError("FINGERPRINTED_SOURCES", pattern, f"a glob that matches at least one file under {base}")
        found.update(p.relative_to(base).as_posix() for p in matches)
    return sorted(found)


def file_hashes(root: str | Path = SOURCE_ROOT, patterns: tuple[str, ...] = FINGERPRINTED_SOURCES) -> dict[str, str]:
    """Relative path -> SHA-256 of every fingerprinted file under ``root``."""
    base = Path(root)
    return {name: _sha256((base / name).read_bytes()) for name in source_files(base, patterns)}


def scenario_digest(definition: Mapping[str, Any]) -> str:
    """SHA-256 of the resolved scenario text (``scenario_toml``) and, for a sweep, ``sweep_key`` and ``sweep_values``;
    for a robustness map, ``robust`` (varied keys and values, trials, seed, success rule)."""
    part: dict[str, Any] = {"scenario_toml": str(definition.get("scenario_toml", ""))}
    if definition.get("sweep_key") is not None:
        part["sweep_key"] = str(definition["sweep_key"])
        part["sweep_values"] = [float(v) for v in definition.get("sweep_values") or []]
    if definition.get("robust") is not None:
        part["robust"] = definition["robust"]
    return _sha256(_canonical(part))


def options_digest(definition: Mapping[str, Any]) -> str:
    """SHA-256 of ``enforcers`` (label -> ``{"name", "options"}``), in the order they were run."""
    enforcers = definition.get("enforcers") or {}
    return _sha256(_canonical([[str(label), spec] for label, spec in dict(enforcers).items()]))


def for_definition(definition: Mapping[str, Any], *, files: Mapping[str, str] | None = None,
                   root: str | Path = SOURCE_ROOT) -> Fingerprint:
    """The fingerprint of a result defined by ``definition``.

    Parameters
    ----------
    definition : mapping
        A result's metadata, or the same keys recomputed from a command: ``scenario_toml``, ``enforcers``
        and, for a sweep, ``sweep_key`` and ``sweep_values``. Other keys are ignored.
    files : mapping, optional
        Precomputed :func:`file_hashes` (to hash the sources once for many results).
    root : path
        Source root whose files are hashed when ``files`` is not given.
    """
    hashes = dict(files) if files is not None else file_hashes(root)
    scenario = scenario_digest(definition)
    options = options_digest(definition)
    digest = _sha256(_canonical({"version": FINGERPRINT_VERSION, "files": hashes, "scenario": scenario,
                                 "options": options}))
    return Fingerprint(digest=digest, files=hashes, scenario=scenario, options=options)


def differences(stored: Fingerprint, current: Fingerprint) -> list[str]:
    """Why ``stored`` is not ``current``, one phrase per differing part ([] when they match).

    Examples: ``"files changed: plant/ground.py"``, ``"files added: governors/new.py"``,
    ``"scenario changed"``, ``"options changed"``, ``"fingerprint format changed (version 0, now 1)"``.
    """
    if stored.version != current.version:
        return [f"fingerprint format changed (version {stored.version}, now {current.version})"]
    reasons = []
    changed = sorted(n for n in set(stored.files) & set(current.files) if stored.files[n] != current.files[n])
    added = sorted(set(current.files) - set(stored.files))
    removed = sorted(set(stored.files) - set(current.files))
    for word, names in (("changed", changed), ("added", added), ("removed", removed)):
        if names:
            reasons.append(f"files {word}: {', '.join(names)}")
    if stored.scenario != current.scenario:
        reasons.append("scenario changed")
    if stored.options != current.options:
        reasons.append("options changed")
    if not reasons and stored.digest != current.digest:
        reasons.append("digest differs")
    return reasons


#: Fingerprinted files that only turn finished runs into tables (a robustness map's success rule and
#: statistics): a change makes a result stale (its tables would change) but no closed loop needs rerunning.
TABLE_SOURCES: tuple[str, ...] = (
    "bench/analysis/stats.py", "bench/runs/robust/success.py", "bench/runs/robust/cells.py")


def closed_loop_digest(files: Mapping[str, str] | None = None, root: str | Path = SOURCE_ROOT) -> str:
    """:func:`sources_digest` of the fingerprinted files but :data:`TABLE_SOURCES`: what a robustness trial's own
    fingerprint hashes (the code that determines one closed-loop run and its draws)."""
    hashes = dict(files) if files is not None else file_hashes(root)
    return sources_digest({k: v for k, v in hashes.items() if k not in TABLE_SOURCES})


def sources_digest(files: Mapping[str, str] | None = None, root: str | Path = SOURCE_ROOT) -> str:
    """SHA-256 over the fingerprinted files' hashes only (what a sweep case adds to its own fingerprint)."""
    hashes = dict(files) if files is not None else file_hashes(root)
    return _sha256(_canonical(hashes))
