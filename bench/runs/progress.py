"""Phase lines on stderr: what a long command is doing, with the seconds since it started.

One reporter per process. The command line (:func:`bench.cli.main.main`) starts it with :func:`reporting` (silent
under ``-q``); the code that does the work says each phase with :func:`phase`, one line each, whether or not
stderr is a terminal::

    [  3.1 s] compare paper: compiling kernels (first run on this machine: about 2-3 min) ...
    [ 41.0 s] run erg: 12.3 s, ok
    [101.4 s] report written to reports/paper

Used as a library (no :func:`reporting`), :func:`phase` prints nothing. Progress bars (tqdm) are a terminal's
extra: :func:`bars` is true only when the phase lines are on and stderr is a terminal; a phase line said while a
bar is drawn goes through ``tqdm.write`` so that the bar is redrawn below it.

A first run is detected without compiling anything (:func:`first_run`): numba writes an index file
(``*.nbi``) per cached kernel beside its source, in ``__pycache__`` (or under ``NUMBA_CACHE_DIR``); when the
kernels every command needs have none, this run compiles them.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, TextIO

SOURCE_ROOT = Path(__file__).resolve().parents[2]
"""The checkout (or installed tree) whose kernels :func:`first_run` looks for."""

SENTINEL_KERNELS: tuple[str, ...] = ("plant/dynamics_fast.py", "bench/loop/kernels_fast.py", "governors/erg_fast.py")
"""Kernel sources of :data:`SOURCE_ROOT` that every closed-loop command compiles (the plant, the loop, the ERG)."""

COMPILE_ESTIMATES: dict[str, str] = {
    "compare": "about 1-3 min",
    "run": "about 1-2 min",
    "time": "about 2-3 min",
    "time --kernel": "about 5 min",
    "scale": "about 5 min",
    "sweep": "about 1-2 min",
    "robust": "about 2-3 min",
    "reproduce": "a few minutes per kind of command",
}
"""The first run's compile time of each command on the 2-core development machine (compile CPU seconds of
``docs/compile.md``, rounded up): what the "compiling kernels" line announces."""


@dataclass
class Progress:
    """The phase-line reporter of one command.

    Attributes
    ----------
    stream : text stream or None
        Where the lines go (stderr); None: silent.
    start_s : float
        :func:`time.perf_counter` at the command's start [s].
    """

    stream: TextIO | None = None
    start_s: float = field(default_factory=time.perf_counter)

    @property
    def enabled(self) -> bool:
        """Whether phase lines are printed."""
        return self.stream is not None

    @property
    def elapsed_s(self) -> float:
        """Seconds since the command started [s]."""
        return time.perf_counter() - self.start_s

    def line(self, text: str) -> str:
        """``text`` with the elapsed seconds in front: ``[ 41.0 s] text``."""
        return f"[{self.elapsed_s:5.1f} s] {text}"

    def phase(self, text: str) -> None:
        """Print one phase line (nothing when silent)."""
        if self.stream is None:
            return
        if _is_terminal(self.stream):
            from tqdm import tqdm

            tqdm.write(self.line(text), file=self.stream)  # above any bar being drawn
        else:
            print(self.line(text), file=self.stream, flush=True)

    def bars(self) -> bool:
        """Whether progress bars are drawn: phase lines on and the stream a terminal."""
        return self.stream is not None and _is_terminal(self.stream)


_current = Progress()


def _is_terminal(stream: TextIO) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except (ValueError, OSError):  # a closed stream
        return False


@contextlib.contextmanager
def reporting(enabled: bool, stream: TextIO | None = None, start_s: float | None = None) -> Iterator[Progress]:
    """Phase lines on ``stream`` (default: the current ``sys.stderr``) while the block runs, when ``enabled``;
    the elapsed seconds count from ``start_s`` (a :func:`time.perf_counter` value; default: now). The previous
    reporter is restored at the end."""
    global _current
    previous = _current
    start_s = time.perf_counter() if start_s is None else float(start_s)
    _current = Progress(stream or sys.stderr, start_s) if enabled else Progress(None, start_s)
    try:
        yield _current
    finally:
        _current = previous


def process_start_s() -> float:
    """When this process started, on the :func:`time.perf_counter` clock [s] (so the imports before ``main``
    count); now where the start is not known (not Linux)."""
    now = time.perf_counter()
    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        uptime_s = float(Path("/proc/uptime").read_text().split()[0])
        age_s = uptime_s - int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22 of stat: start time in ticks
    except (OSError, ValueError, IndexError):
        return now
    return now - age_s if 0.0 <= age_s < 3600.0 else now


def current() -> Progress:
    """The reporter of this process (silent unless inside :func:`reporting`)."""
    return _current


def phase(text: str) -> None:
    """Say one phase of the running command (see the module docstring)."""
    _current.phase(text)


def bars() -> bool:
    """Whether the running command draws progress bars (phase lines on and stderr a terminal)."""
    return _current.bars()


def first_run(root: Path = SOURCE_ROOT, kernels: tuple[str, ...] = SENTINEL_KERNELS,
              cache_dir: str | os.PathLike | None = None) -> bool:
    """Whether this run will compile the kernels: one of ``kernels`` (paths under ``root``) has no numba index
    file (``<module>.<function>-<line>.py<version>.nbi``) in its ``__pycache__``, or, with ``cache_dir`` (default:
    ``NUMBA_CACHE_DIR`` if set), anywhere under that directory. Compiles and imports nothing; an index left by
    older sources is not told apart (numba then recompiles without this warning)."""
    cache_dir = cache_dir if cache_dir is not None else os.environ.get("NUMBA_CACHE_DIR") or None
    for kernel in kernels:
        source = Path(root) / kernel
        if not source.is_file():
            continue
        pattern = f"{source.stem}.*.nbi"
        where = Path(cache_dir) if cache_dir else source.parent / "__pycache__"
        found = where.rglob(pattern) if cache_dir else where.glob(pattern)
        if next(iter(found), None) is None:
            return True
    return False


def say_compiling(what: str, command: str, *, root: Path = SOURCE_ROOT,
                  cache_dir: str | os.PathLike | None = None) -> None:
    """The "compiling kernels" phase line of ``what`` (e.g. ``compare paper``) when :func:`first_run` (of ``root``,
    ``cache_dir``) says this run compiles, with :data:`COMPILE_ESTIMATES` of ``command``; nothing otherwise (or
    when silent)."""
    if _current.enabled and first_run(root, cache_dir=cache_dir):
        estimate = COMPILE_ESTIMATES.get(command, "a few minutes")
        phase(f"{what}: compiling kernels (first run on this machine: {estimate}) ...")
