"""Provenance: what produced a result (versions, CPU, git revision, fingerprint) and reading it back.

:func:`collect_metadata` gathers it when a result is written (``metadata.json``,
:data:`bench.store.files.METADATA_FILE`, whose presence also marks a directory as a grfbench output);
:func:`read_metadata` and :func:`read_result_metadata` read it back with one error naming the file.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import platform
import subprocess
import sys
from importlib import metadata as _importlib_metadata
from pathlib import Path
from typing import Any, Iterable, Mapping

from bench.store import fingerprint as _fingerprint
from bench.store.columns import ResultsSchemaError, one_line
from bench.store.files import METADATA_FILE
from plant.exceptions import InputError

#: Packages whose versions go into every result's metadata.
METADATA_PACKAGES: tuple[str, ...] = (
    "grfbench",
    "numpy",
    "scipy",
    "numba",
    "osqp",
    "qpsolvers",
    "daqp",
    "quadprog",
    "clarabel",
    "casadi",
    "pandas",
    "pyarrow",
    "matplotlib",
    "mujoco",
)


def package_versions(names: Iterable[str] = METADATA_PACKAGES) -> dict[str, str]:
    """Installed version of each package ('not installed' when missing)."""
    out = {}
    for name in names:
        try:
            out[name] = _importlib_metadata.version(name)
        except _importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def cpu_name(cpuinfo: str | None = None) -> str:
    """The CPU model name, with its family, model and current clock where ``/proc/cpuinfo`` gives them (Linux; a
    virtual machine's name can be as short as ``AMD EPYC``, and the family tells one generation from another),
    else :func:`platform.processor`.

    Parameters
    ----------
    cpuinfo
        The text of ``/proc/cpuinfo``; None reads it (an unreadable file counts as empty).

    Example: ``AMD EPYC (family 26, model 2, 2596 MHz)``.
    """
    if cpuinfo is None:
        cpuinfo = ""
        with contextlib.suppress(OSError):
            cpuinfo = Path("/proc/cpuinfo").read_text()
    fields: dict[str, str] = {}
    for line in cpuinfo.splitlines():
        key, sep, value = line.partition(":")
        if not sep:
            if fields:
                break  # the blank line that ends the first processor's block
            continue
        fields.setdefault(key.strip().lower(), value.strip())
    name = fields.get("model name")
    if not name:
        return platform.processor() or platform.machine() or "unknown"
    detail = [f"{label} {fields[key]}" for key, label in (("cpu family", "family"), ("model", "model"))
              if key in fields]
    with contextlib.suppress(KeyError, ValueError):
        detail.append(f"{float(fields['cpu mhz']):.0f} MHz")
    return f"{name} ({', '.join(detail)})" if detail else name


def git_revision(repo_dir: str | os.PathLike | None = None) -> str:
    """``git describe``-like revision of the source tree: commit hash, '+dirty' if modified; 'unknown' outside git.

    Changes under ``reports/`` do not count as modified: regenerating a committed report rewrites its own
    files, and the revision is meant to name the code that produced it.
    """
    where = Path(repo_dir) if repo_dir is not None else Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short=12", "HEAD"], cwd=where, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)reports"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev + ("+dirty" if dirty else "")


def collect_metadata(*, scenario_name: str = "", scenario_text: str = "",
                     extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Everything needed to say what produced a result.

    Returns
    -------
    dict
        ``date_utc`` (ISO 8601), ``grfbench_version``, ``git_revision``, ``python``, ``platform``,
        ``cpu``, ``cpu_count``, ``packages`` (name -> version), ``scenario`` (name),
        ``scenario_toml`` (the scenario file's text), any ``extra`` items and ``fingerprint``
        (:func:`bench.store.fingerprint.for_definition` of all that: source file hashes, scenario, enforcer options).
    """
    versions = package_versions()
    if versions["grfbench"] == "not installed":
        versions["grfbench"] = _source_version()
    meta: dict[str, Any] = {
        "date_utc": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "grfbench_version": versions.pop("grfbench"),
        "git_revision": git_revision(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu": cpu_name(),
        "cpu_count": os.cpu_count(),
        "packages": versions,
        "scenario": scenario_name,
        "scenario_toml": scenario_text,
    }
    meta.update(dict(extra or {}))
    meta["fingerprint"] = _fingerprint.for_definition(meta).to_json()
    return meta


def _source_version() -> str:
    """The version in the source tree's pyproject.toml (when grfbench is run without being installed)."""
    import tomllib

    with contextlib.suppress(OSError, tomllib.TOMLDecodeError, KeyError):
        pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
        return str(tomllib.loads(pyproject.read_text())["project"]["version"]) + " (source tree)"
    return "unknown"


def read_metadata(directory: str | os.PathLike) -> dict[str, Any]:
    """Read ``metadata.json`` of a result directory (empty dict if absent)."""
    path = Path(directory) / METADATA_FILE
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise ResultsSchemaError(f"{path}: not valid JSON ({type(exc).__name__}: {one_line(str(exc), 160)})") from None
    except OSError as exc:
        raise InputError("metadata", str(path), f"a readable file ({exc.strerror or exc})") from None
    if not isinstance(data, dict):
        raise ResultsSchemaError(f"{path}: expected a JSON object, found {type(data).__name__}")
    return data


def read_result_metadata(directory: str | os.PathLike) -> dict[str, Any]:
    """``metadata.json`` of an existing result directory given as ``DIR`` (``grfbench report``, ``animate``).

    Raises
    ------
    InputError
        Naming ``DIR``: not an existing directory, or one without ``metadata.json`` (not a grfbench result).
    """
    where = Path(directory)
    if not where.is_dir():
        raise InputError("DIR", str(directory), "an existing result directory")
    metadata = read_metadata(where)
    if not metadata:
        raise InputError("DIR", str(directory), f"a grfbench result directory (holding {METADATA_FILE})")
    return metadata
