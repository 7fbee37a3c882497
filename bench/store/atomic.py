"""Atomic files and directories, output locks, output-directory checks.

Every file is written atomically: to a temporary file in the same directory, then :func:`os.replace` into place,
so a crash leaves the previous file intact (:func:`atomic_write_bytes` and its text and JSON forms). A whole
output directory is staged beside its target and swapped in by :func:`atomic_directory`, under the exclusive
lock of :func:`output_lock` (a second writer of the same directory fails at once).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from bench.store.columns import plain_value
from bench.store.files import METADATA_FILE
from plant.exceptions import InputError


@contextlib.contextmanager
def temporary_beside(path: str | os.PathLike) -> Iterator[str]:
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
    with temporary_beside(path) as tmp, open(tmp, "wb") as handle:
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
    value = plain_value(obj)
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
            raise InputError("--out", str(path), "a new directory, an empty one or a previous grfbench output "
                             "(metadata.json); this one holds other files")
        try:
            staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.staging-", dir=target.parent))
            _respect_umask(staging, directory=True)
        except OSError as exc:
            raise InputError("--out", str(path), "a directory whose parent is writable: the output is staged "
                             f"beside it and swapped in ({exc.strerror or exc})") from None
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
