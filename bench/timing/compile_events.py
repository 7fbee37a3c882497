"""What numba compiles in one process, and for how long: one JSON line per compile, cache load and cache save.

:func:`install` registers a listener of numba's ``"numba:compile"`` event (``numba.core.event``) and times
the numba cache's ``load_overload`` and ``save_overload``; each finished one appends a record to
``events-<pid>.jsonl`` in the directory it was given (written at once, so a pool worker that ends with
``os._exit`` loses nothing; a forked worker writes its own file). A compile that happens while another is
running (a callee typed for its caller) is that caller's child: each record carries its inclusive time and
its self time (inclusive minus its children's), in wall and thread-CPU seconds, so that summing the self
times counts every second once, and the part of its self time spent holding numba's LLVM lock (``llvm_*``:
LLVM's code generation and optimisation; the rest is numba's own typing, inlining and lowering). The first
cache load of a process is preceded by an ``init`` record: numba's one-time set-up of its target context.

Each record says where the compile came from: ``imported``, the project module whose top-level code was
running (the compile happened during its import: an eager signature, or a kernel called at module level;
empty for a compile at a first call), and ``trigger``, the innermost Python function outside numba on the
stack (``module:qualname``).

This module imports only the standard library and numba: :func:`hook_source` writes a ``sitecustomize`` that
loads it by file path in every Python process of a measured workload (the command, its pool and Dask
workers) before anything of the project is imported (:mod:`bench.timing.compile`).
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

EVENTS_ENV = "GRFBENCH_COMPILE_EVENTS"
"""Environment variable: the directory where every process of a workload writes its records."""

EVENTS_GLOB = "events-*.jsonl"
"""The files of one directory of records, one per process."""

_NOT_THE_CALLER = ("numba", "llvmlite", "importlib", "_frozen_importlib", "contextlib", "threading", "functools",
                   "typing", "abc", __name__, "_grfbench_compile_events")
"""Module-name prefixes skipped when looking for what triggered a compile (numba's own frames, the import
machinery, this module under its two names)."""


@dataclass
class _Open:
    """A compile, load or save that has started and not ended (a frame of the per-thread stack)."""

    fields: dict[str, Any]
    wall0: float
    cpu0: float
    child_wall: float = 0.0
    child_cpu: float = 0.0
    llvm_wall: float = 0.0
    llvm_cpu: float = 0.0
    id: int = 0


@dataclass
class CompileRecorder:
    """Appends one record per finished compile, cache load or cache save to ``directory/events-<pid>.jsonl``.

    Parameters
    ----------
    directory : Path
        Where the records go (created if missing).
    """

    directory: Path
    _local: threading.local = field(default_factory=threading.local, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _next_id: int = 0
    initialised: bool = False

    def __post_init__(self) -> None:
        self.directory = Path(self.directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    # ------------------------------------------------------------------ the per-thread stack
    def _stack(self) -> list[_Open]:
        stack = getattr(self._local, "stack", None)
        if stack is None:
            stack = self._local.stack = []
        return stack

    def begin(self, fields: dict[str, Any]) -> None:
        """Open a frame (a compile, load or save has started) on this thread's stack."""
        stack = self._stack()
        with self._lock:
            self._next_id += 1
            ident = self._next_id
        parent = stack[-1].id if stack else 0
        fields.update(id=ident, parent=parent, depth=len(stack))
        stack.append(_Open(fields=fields, wall0=time.perf_counter(), cpu0=time.thread_time(), id=ident))

    def end(self, **more: Any) -> None:
        """Close the innermost frame: its times (inclusive and self), written as one record."""
        wall1, cpu1 = time.perf_counter(), time.thread_time()
        stack = self._stack()
        if not stack:  # an end without its start (installed mid-compile): nothing to time
            return
        frame = stack.pop()
        wall, cpu = wall1 - frame.wall0, cpu1 - frame.cpu0
        if stack:
            stack[-1].child_wall += wall
            stack[-1].child_cpu += cpu
        record = dict(frame.fields, **more)
        record.update(wall_s=wall, cpu_s=cpu, self_wall_s=wall - frame.child_wall, self_cpu_s=cpu - frame.child_cpu,
                      llvm_wall_s=frame.llvm_wall, llvm_cpu_s=frame.llvm_cpu)
        self.write(record)

    def llvm_begin(self) -> None:
        """numba took its LLVM lock (code generation and optimisation): time it for the innermost frame."""
        depth = getattr(self._local, "llvm_depth", 0)
        self._local.llvm_depth = depth + 1
        if depth == 0:
            stack = self._stack()
            self._local.llvm_start = (stack[-1] if stack else None, time.perf_counter(), time.thread_time())

    def llvm_end(self) -> None:
        """The LLVM lock released: its time joins the self time's LLVM part of the frame it started in."""
        depth = getattr(self._local, "llvm_depth", 0) - 1
        self._local.llvm_depth = max(depth, 0)
        if depth == 0 and getattr(self._local, "llvm_start", None) is not None:
            frame, wall0, cpu0 = self._local.llvm_start
            self._local.llvm_start = None
            if frame is not None:
                frame.llvm_wall += time.perf_counter() - wall0
                frame.llvm_cpu += time.thread_time() - cpu0

    def write(self, record: dict[str, Any]) -> None:
        """Append ``record`` (with this process's pid) to this process's file."""
        record = dict(record, pid=os.getpid())
        line = json.dumps(record, default=str) + "\n"
        with self._lock, open(self.directory / f"events-{os.getpid()}.jsonl", "a", encoding="utf-8") as stream:
            stream.write(line)

    def process_record(self) -> None:
        """A ``process`` record: pid, parent pid, command line, cache directory (one per process)."""
        self.write({"kind": "process", "ppid": os.getppid(), "argv": list(sys.argv), "unix_s": time.time(),
                    "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR", "")})

    def after_fork(self) -> None:
        """In a forked child: a fresh stack (the parent's frames are not this process's) and its process record."""
        self._local = threading.local()
        self._lock = threading.Lock()
        self.process_record()


# ------------------------------------------------------------------ where a compile comes from
def _module_of(frame) -> str:
    return str(frame.f_globals.get("__name__", "")) if frame is not None else ""


def _skipped(module: str) -> bool:
    return module.startswith(_NOT_THE_CALLER)


_PROGRAMS = ("__main__", "__channelexec__")
"""Top-level code that runs a program, not an import: a script, and pytest-xdist's worker (execnet runs its
bootstrap as the module ``__channelexec__``)."""


def call_site(frame) -> tuple[str, str]:
    """``(imported, trigger)`` of the Python stack from ``frame`` outwards.

    ``imported`` is the innermost module (not numba's, not a program of :data:`_PROGRAMS`) whose top-level code is
    running, '' if none; ``trigger`` is the innermost function outside numba, as ``module:qualname``.
    """
    imported = trigger = ""
    while frame is not None:
        module = _module_of(frame)
        if not _skipped(module):
            code = frame.f_code
            if not trigger:
                trigger = f"{module}:{getattr(code, 'co_qualname', code.co_name)}"
            if code.co_name == "<module>" and module not in _PROGRAMS:
                imported = module
                break
        frame = frame.f_back
    return imported, trigger


def kernel_name(py_func: Any) -> str:
    """``module.qualname`` of the Python function behind a dispatcher."""
    module = getattr(py_func, "__module__", None) or "?"
    return f"{module}.{getattr(py_func, '__qualname__', getattr(py_func, '__name__', '?'))}"


def short_type(numba_type: Any) -> str:
    """A compact spelling of one numba argument type: ``f8[:, :] C ro`` for a read-only C-order 2-d float64
    array, ``f8`` for a float, the numba name otherwise."""
    names = {"float64": "f8", "float32": "f4", "int64": "i8", "int32": "i4", "bool": "b1", "boolean": "b1"}
    dtype = getattr(numba_type, "dtype", None)
    ndim = getattr(numba_type, "ndim", None)
    layout = getattr(numba_type, "layout", None)
    if dtype is not None and isinstance(ndim, int) and layout is not None:
        base = names.get(str(dtype), str(dtype))
        readonly = "" if getattr(numba_type, "mutable", True) else " ro"
        return f"{base}[{', '.join(':' * ndim)}] {layout}{readonly}"
    return names.get(str(numba_type), str(numba_type))


def signature_text(args: Any) -> tuple[str, str]:
    """``(full, short)`` text of a compile's argument types."""
    items = tuple(args or ())
    return "(" + ", ".join(str(a) for a in items) + ")", "(" + ", ".join(short_type(a) for a in items) + ")"


# ------------------------------------------------------------------ numba's hooks
def _compile_listener(recorder: CompileRecorder):
    from numba.core import event as ev

    class _Listener(ev.Listener):
        def on_start(self, event):
            data = event.data or {}
            dispatcher = data.get("dispatcher")
            full, short = signature_text(data.get("args"))
            imported, trigger = call_site(sys._getframe(1))
            recorder.begin({"kind": "compile", "kernel": kernel_name(getattr(dispatcher, "py_func", None)),
                            "signature": full, "signature_short": short, "imported": imported, "trigger": trigger,
                            "unix_s": time.time()})

        def on_end(self, event):  # numba's Event.is_failed is inverted (0.60-0.68): read the details themselves
            recorder.end(ok=getattr(event, "_exc_details", None) is None)

    return _Listener()


def _llvm_listener(recorder: CompileRecorder):
    from numba.core import event as ev

    class _Listener(ev.Listener):
        def on_start(self, event):
            recorder.llvm_begin()

        def on_end(self, event):
            recorder.llvm_end()

    return _Listener()


def _argument_types(sig: Any) -> tuple:
    """The argument types of a signature as the cache receives it (a tuple of types, a ``Signature`` or a
    string such as ``"float64(float64)"``)."""
    from numba.core import sigutils

    try:
        return tuple(sigutils.normalize_signature(sig)[0])
    except Exception:  # noqa: BLE001 - a spelling numba does not normalise: record it as it is
        return (sig,)


def _timed(recorder: CompileRecorder, kind: str, method: Callable) -> Callable:
    """``method`` (the cache's ``load_overload`` or ``save_overload``) timed as a ``kind`` frame."""

    def timed(cache, sig, *args, **kwargs):
        if kind == "load" and not recorder.initialised and args:  # numba's one-time set-up, on the first load
            recorder.begin({"kind": "init", "kernel": "", "signature": "", "signature_short": "",
                            "unix_s": time.time()})
            try:
                args[0].refresh()  # the target context, which load_overload refreshes first (idempotent)
            finally:
                recorder.initialised = True
                recorder.end(ok=True)
        full, short = signature_text(_argument_types(sig))
        recorder.begin({"kind": kind, "kernel": kernel_name(getattr(cache, "_py_func", None)), "signature": full,
                        "signature_short": short, "unix_s": time.time()})
        result, ok = None, False
        try:
            result = method(cache, sig, *args, **kwargs)
            ok = True
            return result
        finally:
            recorder.end(ok=ok, hit=result is not None if kind == "load" else None)

    timed.__wrapped__ = method
    return timed


def install(directory: str | os.PathLike) -> CompileRecorder:
    """Record this process's compiles, cache loads and cache saves into ``directory`` from now on."""
    from numba.core import caching
    from numba.core import event as ev

    recorder = CompileRecorder(Path(directory))
    ev.register("numba:compile", _compile_listener(recorder))
    ev.register("numba:llvm_lock", _llvm_listener(recorder))
    for kind, name in (("load", "load_overload"), ("save", "save_overload")):
        method = getattr(caching.Cache, name)
        setattr(caching.Cache, name, _timed(recorder, kind, getattr(method, "__wrapped__", method)))
    os.register_at_fork(after_in_child=recorder.after_fork)
    recorder.process_record()
    return recorder


def install_from_environment() -> CompileRecorder | None:
    """:func:`install` into the directory named by :data:`EVENTS_ENV`, if it is set (the hook's call)."""
    directory = os.environ.get(EVENTS_ENV)
    return install(directory) if directory else None


def hook_source() -> str:
    """The text of a ``sitecustomize.py`` that runs :func:`install_from_environment` of this file, loaded by
    path under another name (the project's packages are not imported by it); an existing ``sitecustomize``
    further down ``sys.path`` still runs."""
    return f'''"""Written by bench.timing.compile: records numba's compiles in every process started with it."""
import importlib.machinery
import importlib.util
import os
import sys

if os.environ.get({EVENTS_ENV!r}):
    _spec = importlib.util.spec_from_file_location("_grfbench_compile_events", {str(Path(__file__).resolve())!r})
    _module = importlib.util.module_from_spec(_spec)
    sys.modules[_spec.name] = _module
    _spec.loader.exec_module(_module)
    _module.install_from_environment()

_here = os.path.dirname(os.path.abspath(__file__))
_rest = [p for p in sys.path if os.path.abspath(p or ".") != _here]
_spec = importlib.machinery.PathFinder.find_spec("sitecustomize", _rest)
if _spec is not None and _spec.origin and os.path.dirname(_spec.origin) != _here:
    _spec.loader.exec_module(importlib.util.module_from_spec(_spec))
'''


def read_records(directory: str | os.PathLike) -> list[dict[str, Any]]:
    """Every record written into ``directory`` (all processes), in file order; a torn last line is skipped."""
    records = []
    for path in sorted(Path(directory).glob(EVENTS_GLOB)):
        for line in path.read_text(encoding="utf-8").splitlines():
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return records
