"""Results storage: the summary table (schema declared up front), atomic writes, logs and metadata.

In the manner of qpbenchmark's ``results.py``: the table's columns are declared
here once (:data:`SUMMARY_COLUMNS`), a row is identified by its key columns
(the enforcer label, plus the swept parameters in a sweep), and
:meth:`ResultsTable.update` replaces the row with the same key, so running a
case twice leaves one row (idempotent updates).

Every file is written atomically: to a temporary file in the same directory,
then :func:`os.replace` into place, so a crash leaves the previous file intact.
A whole comparison directory is staged beside its target and swapped in by
:func:`atomic_directory`.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from importlib import metadata as _importlib_metadata
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

import numpy as np
import pandas as pd

from bench.analysis.metrics import METRICS
from bench.analysis.schema import check_log
from bench.store import fingerprint as _fingerprint
from plant.exceptions import GrfbenchError, InputError

#: Marker file that identifies a directory written by grfbench (safe to replace wholesale).
METADATA_FILE = "metadata.json"

#: The other files of a result directory: the summary table, the replay table and its samples, a sweep's table.
SUMMARY_CSV = "summary.csv"
TIMING_CSV = "timing.csv"
TIMING_SAMPLES = "timing_samples.parquet"
SWEEP_CSV = "sweep.csv"


@dataclass(frozen=True)
class SummaryColumn:
    """One column of the summary table: name, pandas dtype, unit and meaning."""

    name: str
    dtype: str
    unit: str
    description: str


#: The per-run metrics stored in the table, in the order of :data:`bench.analysis.metrics.METRICS` (where they are declared).
METRIC_COLUMNS: tuple[SummaryColumn, ...] = tuple(
    SummaryColumn(m.name, m.dtype, m.unit, m.description) for m in METRICS if m.tabulated
)

#: Columns every row has before the metrics.
STATUS_COLUMNS: tuple[SummaryColumn, ...] = (
    SummaryColumn("enforcer", "string", "-", "enforcer label (registry name, ':solver' if one was chosen)"),
    SummaryColumn("status", "string", "-", "'ok', or 'failed' when the run raised (see error)"),
    SummaryColumn("error", "string", "-", "the error of a failed run ('' when ok)"),
    SummaryColumn("wall_time_s", "float64", "s", "wall-clock time of the whole run"),
)

#: Metric columns added after tables were first published: a stored table without them still loads (NA).
ADDED_COLUMNS: tuple[str, ...] = ("model_unknown_steps",)

SUMMARY_COLUMNS: tuple[SummaryColumn, ...] = STATUS_COLUMNS + METRIC_COLUMNS
METRIC_NAMES: tuple[str, ...] = tuple(c.name for c in METRIC_COLUMNS)
SUMMARY_NAMES: tuple[str, ...] = tuple(c.name for c in SUMMARY_COLUMNS)


class ResultsTable:
    """The summary table: one row per key (enforcer, plus any parameter columns), declared schema.

    Parameters
    ----------
    parameter_columns : sequence of str
        Extra key columns placed after ``enforcer`` (the swept parameters of a sweep), float64.
    """

    def __init__(self, parameter_columns: Iterable[str] = ()) -> None:
        self.parameter_columns: tuple[str, ...] = tuple(parameter_columns)
        for name in self.parameter_columns:
            if name in SUMMARY_NAMES:
                raise InputError("parameter_columns", name, f"a name not already a summary column ({', '.join(SUMMARY_NAMES)})")
        self.key_columns: tuple[str, ...] = ("enforcer",) + self.parameter_columns
        self._rows: dict[tuple, dict[str, Any]] = {}

    # ----------------------------------------------------------------- schema
    @property
    def columns(self) -> tuple[str, ...]:
        """All column names, in order: enforcer, parameters, status columns, metrics."""
        return ("enforcer",) + self.parameter_columns + SUMMARY_NAMES[1:]

    @property
    def dtypes(self) -> dict[str, str]:
        """Column name -> pandas dtype."""
        out = {c.name: c.dtype for c in SUMMARY_COLUMNS}
        out.update({name: "float64" for name in self.parameter_columns})
        return {name: out[name] for name in self.columns}

    # ---------------------------------------------------------------- updates
    def update(
        self,
        enforcer: str,
        summary: Mapping[str, Any] | None = None,
        *,
        parameters: Mapping[str, float] | None = None,
        status: str = "ok",
        error: str = "",
        wall_time_s: float = float("nan"),
    ) -> None:
        """Insert or replace the row of ``(enforcer, parameters)``.

        Metrics missing from ``summary`` (e.g. a failed run) are left empty (NA);
        keys of ``summary`` that are not declared metrics are ignored.
        """
        if not isinstance(enforcer, str) or not enforcer:
            raise InputError("enforcer", enforcer, "a non-empty string")
        parameters = dict(parameters or {})
        if set(parameters) != set(self.parameter_columns):
            raise InputError("parameters", sorted(parameters), f"exactly the keys {list(self.parameter_columns)}")
        row: dict[str, Any] = {"enforcer": enforcer}
        for name in self.parameter_columns:
            row[name] = float(parameters[name])
        row["status"] = str(status)
        row["error"] = _one_line(str(error))
        row["wall_time_s"] = float(wall_time_s)
        summary = summary or {}
        for name in METRIC_NAMES:
            row[name] = _plain(summary.get(name))
        self._rows[self._key(row)] = row

    def _key(self, row: Mapping[str, Any]) -> tuple:
        return tuple(row[name] for name in self.key_columns)

    def __len__(self) -> int:
        return len(self._rows)

    # ------------------------------------------------------------ conversions
    def to_frame(self) -> pd.DataFrame:
        """The table as a DataFrame with the declared columns and dtypes, rows in first-insertion order."""
        rows = list(self._rows.values())
        frame = pd.DataFrame(rows, columns=list(self.columns))
        return _coerce(frame, self.dtypes)

    def save(self, path: str | os.PathLike) -> None:
        """Write the table as CSV, atomically."""
        atomic_write_text(path, self.to_frame().to_csv(index=False))

    @classmethod
    def from_frame(cls, frame: pd.DataFrame, source: str = "summary table") -> "ResultsTable":
        """Rebuild a table from a DataFrame (e.g. read from CSV).

        Raises :class:`ResultsSchemaError` on a bad header, a value that is not of its column's type
        (naming ``source``, the CSV line and the column: nothing is coerced silently), a row without
        an enforcer or with a status other than ``ok``/``failed`` (a truncated file), or no row at all.
        """
        frame = frame.copy()
        for name in ADDED_COLUMNS:  # tables written before the column existed: unknown, not zero
            if name not in frame.columns:
                frame[name] = pd.NA
        names = list(frame.columns)
        missing = [n for n in SUMMARY_NAMES if n not in names]
        if missing:
            raise ResultsSchemaError(f"summary table misses the declared columns {missing}")
        parameters = [n for n in names if n not in SUMMARY_NAMES]
        table = cls(parameters)
        if frame.empty:
            raise ResultsSchemaError(f"{source}: no rows (an empty or truncated table)")
        frame = _coerce(frame[list(table.columns)], table.dtypes, source)
        for i, (enforcer, status) in enumerate(zip(frame["enforcer"], frame["status"])):
            if enforcer is pd.NA or not str(enforcer).strip() or status not in ("ok", "failed"):
                raise ResultsSchemaError(f"{source}: line {i + 2}: enforcer = {enforcer!s}, status = {status!s}: "
                                         "expected an enforcer label and status 'ok' or 'failed' (truncated or edited file?)")
        for record in frame.to_dict("records"):
            row = {name: _plain(record[name]) for name in table.columns}
            table._rows[table._key(row)] = row
        return table

    @classmethod
    def load(cls, path: str | os.PathLike) -> "ResultsTable":
        """Read a table written by :meth:`save`."""
        frame = read_csv_checked(path, {"error": "string", "enforcer": "string", "status": "string"}, "summary")
        return cls.from_frame(frame, str(path))


class ResultsSchemaError(GrfbenchError, ValueError):
    """A stored summary table does not have the declared columns."""


def _one_line(text: str, limit: int = 300) -> str:
    line = " ".join(text.split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _plain(value: Any) -> Any:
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


def _coerce(frame: pd.DataFrame, dtypes: Mapping[str, str], source: str | None = None) -> pd.DataFrame:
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
                if _plain(v) is None:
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
                    if _plain(raw) is not None and pd.isna(num) and str(raw).strip().lower() not in ("nan", ""):
                        refuse(name, i, raw, "a number")
                    if dtype == "Int64" and not pd.isna(num) and math.isfinite(num) and num != round(num):
                        refuse(name, i, raw, "an integer")
            col = numbers.round() if dtype == "Int64" else numbers
        elif dtype == "string":
            col = col.map(lambda v: pd.NA if _plain(v) is None else str(v))
        out[name] = col.astype(dtype)
    out["error"] = out["error"].fillna("")
    return out


# ---------------------------------------------------------------- atomic writes
@contextlib.contextmanager
def _temporary_beside(path: str | os.PathLike) -> Iterator[str]:
    """Yield a fresh temporary file name in ``path``'s directory; :func:`os.replace` it onto ``path`` when the
    body returns, remove it when anything raises (so ``path`` keeps its previous content)."""
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        yield tmp
        _respect_umask(tmp)  # mkstemp made it 0600
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def current_umask() -> int:
    """The process umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _respect_umask(path: str | os.PathLike, directory: bool = False) -> None:
    """``mkstemp``/``mkdtemp`` create 0600/0700 whatever the umask: give ``path`` the mode an ordinary
    ``open``/``mkdir`` would (0666/0777 minus the umask)."""
    with contextlib.suppress(OSError):
        os.chmod(path, (0o777 if directory else 0o666) & ~current_umask())


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same directory and :func:`os.replace`
    (mode 0666 minus the umask, like an ordinary file)."""
    with _temporary_beside(path) as tmp, open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON atomically (NaN written as null)."""
    atomic_write_text(path, json.dumps(_json_safe(obj), indent=2) + "\n")


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    value = _plain(obj)
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


def check_writable_dir(path: str | os.PathLike, field: str = "--out") -> Path:
    """Return ``path`` as a Path after checking a directory can be created there and written.

    Raises
    ------
    InputError
        Naming ``field`` when the directory (or its parent) cannot be created or written,
        or when it is an existing file.
    """
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise InputError(field, str(path), "a directory path (this is an existing file)")
    probe_dir = target if target.exists() else target.parent
    try:
        probe_dir.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".grfbench-write-test.", dir=probe_dir)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(field, str(path), f"a writable directory ({exc.strerror or exc})") from None
    return target


def is_grfbench_output(path: Path) -> bool:
    """True if ``path`` is a directory grfbench wrote (it holds ``metadata.json``) or an empty one."""
    return path.is_dir() and ((path / METADATA_FILE).is_file() or not any(path.iterdir()))


class OutputBusyError(InputError):
    """Another grfbench process is writing the same output directory (its lock is held)."""


LOCK_SUFFIX = ".lock"


def lock_path(target: Path) -> Path:
    """The lock file of output directory ``target``: ``.<name>.lock`` beside it."""
    return target.parent / f".{target.name}{LOCK_SUFFIX}"


@contextlib.contextmanager
def output_lock(path: str | os.PathLike, field: str = "--out") -> Iterator[Path]:
    """Hold the exclusive lock of output directory ``path`` for the body (an ``flock`` on ``.<name>.lock``
    beside it, released by the kernel whatever way the process ends; the file is removed on release).

    A second writer fails at once with :class:`OutputBusyError` naming the directory and the pid that
    holds it. While the lock is held, leftovers of an earlier writer that was killed (``.<name>.staging-*``,
    ``.<name>.old-*`` directories, ``*.tmp`` files of interrupted atomic writes) are stale and removed.
    """
    import fcntl

    target = Path(path)
    lock = lock_path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~current_umask())
    except OSError as exc:
        raise InputError(field, str(path), f"a directory whose parent is writable (for the lock file {lock.name}: "
                         f"{exc.strerror or exc})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode("ascii", "replace").strip() or "unknown"
            raise OutputBusyError(field, str(path), f"a directory no other grfbench process is writing (pid {holder} "
                                  f"holds {lock}; wait for it to finish or choose another --out)") from None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the previous holder removed the file between our open and our flock
            raise OutputBusyError(field, str(path), "a directory no other grfbench process is writing (its lock "
                                  "changed hands while this one started: retry)")
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        remove_stale_leftovers(target)
        try:
            yield lock
        finally:
            with contextlib.suppress(OSError):
                os.unlink(lock)  # still holding the flock: nobody else can be using this file
    finally:
        os.close(fd)  # releases the flock


def remove_stale_leftovers(target: Path) -> list[Path]:
    """Remove what a killed writer of ``target`` left behind (call only while holding its lock)."""
    removed = []
    for pattern in (f".{target.name}.staging-*", f".{target.name}.old-*"):
        for leftover in target.parent.glob(pattern):
            if leftover.is_dir():
                shutil.rmtree(leftover, ignore_errors=True)
                removed.append(leftover)
    if target.is_dir():
        for sub in (target, target / "cases", target / "logs"):
            for tmp in sub.glob(".*.tmp") if sub.is_dir() else ():
                with contextlib.suppress(OSError):
                    tmp.unlink()
                    removed.append(tmp)
    return removed


@contextlib.contextmanager
def atomic_directory(path: str | os.PathLike) -> Iterator[Path]:
    """Stage a whole output directory beside ``path`` and swap it into place on success.

    Yields the staging directory. If the body raises (an error, a Ctrl-C), the staging
    directory is removed and ``path`` is untouched. On success, an existing ``path`` is moved
    aside, the staging directory renamed to ``path`` and the old one deleted. An
    existing ``path`` must be a previous grfbench output (it holds
    ``metadata.json``) or empty, so that a directory of other files is never replaced.
    The whole time :func:`output_lock` is held: a concurrent writer of the same ``path``
    fails at once, and leftovers of a killed earlier writer are removed. The directories
    get the umask's mode.
    """
    target = Path(path)
    with output_lock(target):
        if target.exists() and not is_grfbench_output(target):
            raise InputError(
                "--out", str(path), "a new directory, an empty one or a previous grfbench output (metadata.json); this one holds other files"
            )
        try:
            staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.staging-", dir=target.parent))
            _respect_umask(staging, directory=True)
        except OSError as exc:
            raise InputError("--out", str(path), f"a directory whose parent is writable: the output is staged beside it "
                             f"and swapped in ({exc.strerror or exc})") from None
        try:
            yield staging
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        try:
            replace_subdirectory(staging, target)
        except OSError as exc:
            shutil.rmtree(staging, ignore_errors=True)
            raise InputError("--out", str(path), f"a directory that can be replaced ({exc.strerror or exc})") from None


def replace_subdirectory(staging: Path, target: Path) -> None:
    """Swap the finished directory ``staging`` in for ``target`` (both in the same parent).

    An existing ``target`` is first renamed aside (to a fresh hidden name), then ``staging`` renamed to
    ``target``, then the old one deleted.
    """
    _respect_umask(staging, directory=True)  # mkdtemp made it 0700
    old = None
    if target.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old-", dir=target.parent))
        os.rmdir(old)
        os.replace(target, old)
    os.replace(staging, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


# ------------------------------------------------------------------------- logs
def write_log(log: pd.DataFrame, path: str | os.PathLike) -> None:
    """Check ``log`` against :mod:`bench.analysis.schema` and write it as parquet, atomically."""
    check_log(log)
    with _temporary_beside(path) as tmp:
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
        raise ResultsSchemaError(f"{path}: not a readable parquet file ({type(exc).__name__}: {_one_line(str(exc), 160)})") from None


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
        raise ResultsSchemaError(f"{path}: not a readable CSV table ({type(exc).__name__}: {_one_line(str(exc), 160)})") from None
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


# --------------------------------------------------------------------- metadata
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


def cpu_name() -> str:
    """The CPU model name (from /proc/cpuinfo on Linux, else :func:`platform.processor`)."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine() or "unknown"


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


def collect_metadata(*, scenario_name: str = "", scenario_text: str = "", extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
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
        raise ResultsSchemaError(f"{path}: not valid JSON ({type(exc).__name__}: {_one_line(str(exc), 160)})") from None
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
    frame = _coerce(frame, TIMING_DTYPES, str(path))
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
