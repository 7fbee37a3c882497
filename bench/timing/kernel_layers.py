"""Embedded cost: each enforcer timed in three layers on the same replayed observations (``grfbench time --kernel``).

Layers, each measured interleaved in blocks as :mod:`bench.timing.replay` does (the order rotated from block to
block, every enforcer keeping its own state, repetitions each starting from ``reset``):

1. **kernel** (:func:`kernel_replay`): the compiled step of each enforcer that has one
   (:data:`bench.timing.kernel_loops.KERNEL_LABELS`), timed call by call inside one compiled loop
   (:mod:`bench.timing.kernel_loops`): no Python call, no ``Command``. The pass-through ``none`` is the floor (loop,
   two clock reads, reading the observation), stated and subtracted (``net``);
2. **solver-internal**: the time the solver reports for its own C code (OSQP ``solve_time + polish_time``,
   DAQP ``solve_time``, CasADi ``t_wall_solver``: ``Command.solver_time_us``);
3. **Python call** (:func:`bench.timing.replay.replay_timing`): ``enforcer.command(obs)`` from Python, as the
   control loop calls it.

Beside them (:func:`python_pass`, one instrumented pass over every observation of the recorded run):
the build-versus-solve split of every QP and MPC backend in the Python call (the backend's solver call
timed apart from the rest of ``command``, :data:`SOLVE_METHODS`), the solver-internal times and the
iteration counts over the whole run; and for the kernels (:func:`kernel_run`, one pass over the whole
run) their per-step counts (active-set steps, recovery passes) and the split of assembly and solve
(:func:`split_replay`).
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from bench.timing.kernel_loops import Kernel, ObservationArrays, kernel_for, pack_observations
from governors.base import Observation
from plant.exceptions import InputError

FLOOR_LABEL = "none"
"""The pass-through: the kernel layer's floor."""
REFERENCE_LABEL = "erg"
"""Ratios are taken against the ERG."""

SOLVE_METHODS = {"qp_rows": "solve_rows", "qp": "solve", "mpc": "solve"}
"""The backend method whose call is the 'solve' of the Python-call split: ``solve_rows`` for the QP
backends of the 6-variable problem (OSQP, DAQP, quadprog, qpsolvers: the solver call and the few array
writes the backend makes for it), ``solve`` for the QP's ``gi_numba`` (one compiled call: its own
assembly and the active set) and for every MPC backend (the parameter writes and the solver call); the
'build' is the rest of ``command`` (input check, the TIP rows or stage rows, the ``Command``)."""

DEADLINES_US = (100.0, 1000.0)
"""Real-time deadlines the worst-case table measures against [us]."""


@dataclass(frozen=True)
class StepSamples:
    """Per-step records of one kernel: time [ns], return code and count (recovery passes / active-set steps)."""

    ns: np.ndarray
    code: np.ndarray
    count: np.ndarray


@dataclass(frozen=True)
class PythonPass:
    """Per-call records of one enforcer's instrumented Python pass.

    ``total_ns`` the whole ``command``; ``solve_ns`` its backend's solver call (NaN without a backend or
    when the call did not happen); ``internal_us`` the solver-reported time; ``iterations``; ``fallback``.
    """

    total_ns: np.ndarray
    solve_ns: np.ndarray
    internal_us: np.ndarray
    iterations: np.ndarray
    fallback: np.ndarray
    solve_method: str = ""


def interleave(n: int, labels: Sequence[str], block_size: int, repetitions: int,
               reset: Callable[[str], None], run_block: Callable[[str, int, int, int], None]) -> None:
    """The replay's protocol over ``n`` observations: per repetition ``reset(label)`` for every label, then
    blocks of ``block_size``; in block ``b`` every label in turn (order rotated by ``b``) runs
    ``run_block(label, start, stop, k0)`` with ``k0 = rep * n + start``. The garbage collector is off
    inside a block and collected between blocks; what exists when the pass starts (the observations, the
    enforcers) is frozen out of the collections (``gc.freeze``), so that one costs microseconds, not the
    tens of milliseconds a heap of 50000 observations would."""
    labels = list(labels)
    gc_was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()  # the observations and enforcers built so far: never scanned again, so a collection is cheap
    try:
        for rep in range(repetitions):
            for label in labels:
                reset(label)
            for b, start in enumerate(range(0, n, block_size)):
                stop = min(start + block_size, n)
                order = labels[b % len(labels):] + labels[: b % len(labels)]
                gc.collect()
                gc.disable()
                for label in order:
                    run_block(label, start, stop, rep * n + start)
                if gc_was_enabled:
                    gc.enable()
    finally:
        gc.unfreeze()
        if gc_was_enabled:
            gc.enable()


def build_kernels(labels_and_factories: Mapping[str, Callable[[], Any]], arrays: ObservationArrays,
                  first: Observation) -> dict[str, Kernel]:
    """The kernels of the enforcers that have one (in the given order), each on a fresh enforcer."""
    out = {}
    for label, factory in labels_and_factories.items():
        kernel = kernel_for(label, factory(), arrays, first)
        if kernel is not None:
            out[label] = kernel
    return out


def kernel_replay(kernels: Mapping[str, Kernel], n: int, *, repetitions: int,
                  block_size: int) -> dict[str, StepSamples]:
    """Time every kernel on observations ``0..n-1`` of its arrays, interleaved (:func:`interleave`).

    One untimed pass over the first block first (numba compiles or loads each loop there).
    """
    if not kernels:
        return {}
    total = repetitions * n
    rec = {label: StepSamples(np.zeros(total, np.int64), np.zeros(total, np.int64), np.zeros(total, np.int64))
           for label in kernels}
    for label, kernel in kernels.items():  # warm-up (compilation / cache load)
        kernel.reset()
        r = rec[label]
        kernel.run(0, min(block_size, n), r.ns, r.code, r.count, 0)
    interleave(n, list(kernels), block_size, repetitions, lambda label: kernels[label].reset(),
               lambda label, start, stop, k0: kernels[label].run(start, stop, rec[label].ns, rec[label].code,
                                                                rec[label].count, k0))
    return rec


def split_replay(kernels: Mapping[str, Kernel], n: int, *, repetitions: int, block_size: int
                 ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``label -> (build_ns, solve_ns)`` per step of every kernel with a split loop, interleaved."""
    split = {label: k for label, k in kernels.items() if k.has_split}
    if not split:
        return {}
    total = repetitions * n
    rec = {label: (np.zeros(total, np.int64), np.zeros(total, np.int64)) for label in split}
    for label, kernel in split.items():
        kernel.reset()
        kernel.run_split(0, min(block_size, n), *rec[label], 0)
    interleave(n, list(split), block_size, repetitions, lambda label: split[label].reset(),
               lambda label, start, stop, k0: split[label].run_split(start, stop, *rec[label], k0))
    return rec


def kernel_run(kernels: Mapping[str, Kernel], n: int, *, block_size: int) -> dict[str, StepSamples]:
    """One pass of every kernel over all ``n`` observations of its arrays (the whole run): the per-step
    codes and counts for the worst-case table (and times, interleaved like the replay)."""
    return kernel_replay(kernels, n, repetitions=1, block_size=block_size)


class _SolveTimer:
    """Times one backend method: set as an instance attribute it shadows the class's method."""

    def __init__(self, backend: Any, method: str) -> None:
        self.inner = getattr(backend, method)
        self.last_ns = -1
        self._perf = time.perf_counter_ns
        setattr(backend, method, self)

    def __call__(self, *args):
        t0 = self._perf()
        result = self.inner(*args)
        self.last_ns = self._perf() - t0
        return result


def solve_method(enforcer: Any) -> str:
    """The backend method :func:`python_pass` times as the 'solve' of ``enforcer`` ('' if it has no backend)."""
    backend = getattr(enforcer, "backend", None)
    if backend is None:
        return ""
    from governors.qp.backends import RowsBackend

    if getattr(enforcer, "name", "") == "qp":
        return SOLVE_METHODS["qp_rows"] if isinstance(backend, RowsBackend) else SOLVE_METHODS["qp"]
    return SOLVE_METHODS["mpc"]


def python_pass(observations: Sequence[Observation], factories: Mapping[str, Callable[[], Any]], *,
                block_size: int) -> tuple[dict[str, PythonPass], dict[str, str]]:
    """One instrumented pass of every enforcer over ``observations``, interleaved: per call the whole
    ``command`` time, its backend's solver call (:data:`SOLVE_METHODS`), the solver-reported time, the
    iterations and the fallback flag. Returns ``(records, errors)``; an enforcer that raises is recorded
    in ``errors`` and left out."""
    obs = list(observations)
    n = len(obs)
    errors: dict[str, str] = {}
    enforcers, timers, methods = {}, {}, {}
    for label, factory in factories.items():
        try:
            enforcer = factory()
            enforcer.reset(obs[0])
            for o in obs[: min(block_size, n)]:  # warm-up
                enforcer.command(o)
        except Exception as exc:  # recorded, the others go on
            errors[label] = f"{type(exc).__name__}: {exc}"
            continue
        methods[label] = solve_method(enforcer)
        timers[label] = _SolveTimer(enforcer.backend, methods[label]) if methods[label] else None
        enforcers[label] = enforcer
    rec = {label: PythonPass(np.zeros(n, np.int64), np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, np.int64),
                             np.zeros(n, bool), methods[label]) for label in enforcers}
    perf = time.perf_counter_ns

    def run_block(label: str, start: int, stop: int, k0: int) -> None:
        if label in errors:
            return
        command = enforcers[label].command
        timer = timers[label]
        r = rec[label]
        try:
            for i in range(start, stop):
                if timer is not None:
                    timer.last_ns = -1
                t0 = perf()
                cmd = command(obs[i])
                r.total_ns[i] = perf() - t0
                if timer is not None and timer.last_ns >= 0:
                    r.solve_ns[i] = timer.last_ns
                r.internal_us[i] = cmd.solver_time_us
                r.iterations[i] = cmd.iterations
                r.fallback[i] = cmd.fallback
        except Exception as exc:
            errors[label] = f"{type(exc).__name__}: {exc}"

    def reset(label: str) -> None:
        if label not in errors:
            enforcers[label].reset(obs[0])

    interleave(n, list(enforcers), block_size, 1, reset, run_block)
    return {label: r for label, r in rec.items() if label not in errors}, errors


# ------------------------------------------------------------------------------------ the result


@dataclass(frozen=True)
class EmbeddedTiming:
    """Everything ``grfbench time --kernel`` measured (tables built by :mod:`bench.timing.kernel_tables`)."""

    labels: tuple[str, ...]
    kernel: dict[str, StepSamples]
    split: dict[str, tuple[np.ndarray, np.ndarray]]
    python_call_ns: dict[str, np.ndarray]
    run_kernel: dict[str, StepSamples]
    run_python: dict[str, PythonPass]
    errors: dict[str, str] = field(default_factory=dict)
    count_names: dict[str, str] = field(default_factory=dict)
    n_observations: int = 0
    n_run_observations: int = 0
    repetitions: int = 0
    block_size: int = 0


def embedded_timing(run_observations: Sequence[Observation], factories: Mapping[str, Callable[[], Any]], *,
                    max_observations: int | None, repetitions: int, block_size: int,
                    max_run_observations: int | None = None, progress: bool = False) -> EmbeddedTiming:
    """Measure every layer (module docstring) for the enforcers ``factories`` (label -> fresh instance).

    ``run_observations`` is the recorded run; the timed layers replay its even subsample of at most
    ``max_observations`` (:func:`bench.timing.replay.subsample`), the per-run pass (counts, split, solver-internal
    times) at most ``max_run_observations`` of it (None: all).
    """
    from bench.timing.replay import replay_timing, subsample

    run_obs = list(run_observations)
    if not run_obs:
        raise InputError("observations", "[]", "a recorded run with at least one observation")
    for name, value in (("repetitions", repetitions), ("block_size", block_size)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise InputError(name, value, "an integer >= 1")
    obs = subsample(run_obs, max_observations)
    run_obs = subsample(run_obs, max_run_observations)
    arrays = pack_observations(obs)
    kernels = build_kernels(factories, arrays, obs[0])
    kernel = kernel_replay(kernels, arrays.n, repetitions=repetitions, block_size=block_size)
    split = split_replay(kernels, arrays.n, repetitions=repetitions, block_size=block_size)
    replayed = replay_timing(obs, dict(factories), repetitions=repetitions, block_size=block_size,
                             reference=REFERENCE_LABEL, progress=progress)
    run_arrays = pack_observations(run_obs)
    run_kernels = build_kernels(factories, run_arrays, run_obs[0])
    run_kernel = kernel_run(run_kernels, run_arrays.n, block_size=block_size)
    run_python, errors = python_pass(run_obs, factories, block_size=block_size)
    errors = {**replayed.errors, **errors}
    return EmbeddedTiming(
        labels=tuple(factories), kernel=kernel, split=split, python_call_ns=dict(replayed.call_ns),
        run_kernel=run_kernel, run_python=run_python, errors=errors,
        count_names={label: k.count_name for label, k in kernels.items()},
        n_observations=len(obs), n_run_observations=len(run_obs), repetitions=int(repetitions),
        block_size=int(block_size),
    )


def rows_description(observations: Sequence[Observation]) -> str:
    """Which constraint rows the timed steps enforce (the first observation's; a sequence has one pyramid and the bound
    on every observation or none, :func:`bench.timing.kernel_loops.pack_observations`)."""
    from governors import tip

    o = observations[0]
    faces = int(np.shape(o.friction_faces)[0])
    n_bound = o.n_bound_rows
    rows = tip.n_rows(o.friction_faces, n_bound)
    if n_bound:
        return (f"{rows} mixed rows per stance pair: {faces} friction faces, unilateral and force bound per foot "
                f"(F_max = {float(o.force_max_N):g} N; the bound kernels)")
    return f"{rows} rows per stance pair: {faces} friction faces and unilateral per foot (no force bound)"


def median_ns(values: np.ndarray) -> float:
    """Median of the finite entries [ns] (NaN if none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else math.nan


__all__ = ["EmbeddedTiming", "StepSamples", "PythonPass", "embedded_timing", "kernel_replay", "split_replay",
           "kernel_run", "python_pass", "interleave", "build_kernels", "solve_method", "FLOOR_LABEL",
           "REFERENCE_LABEL", "SOLVE_METHODS", "DEADLINES_US", "median_ns", "rows_description"]
