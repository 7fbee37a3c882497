"""Fair timing: replay one recorded observation sequence to every enforcer, interleaved.

In-loop compute times differ between enforcers partly because their closed
loops differ (different states, different active constraints). The replay
timer removes that: it records the observation sequence of one run, then feeds
the *same* sequence to every enforcer, in the same process, interleaved in
blocks so that slow drifts of the machine (other processes, CPU frequency)
hit every enforcer alike, over several repetitions, and reports per-call
median / p95 / p99 / max and the ratios to a reference enforcer (the ERG).

Protocol (:func:`replay_timing`)
--------------------------------
For each repetition every enforcer is reset with the first observation
(a fresh instance, built once before timing starts, never the one used in
the recorded run, and warmed up with one untimed block so that numba
compilation or solver set-up is not billed as a call). The sequence is cut into blocks of ``block_size``
observations; for each block every enforcer in turn (the order rotated from
block to block) is fed that block, one ``command`` call per observation, each
call timed alone with :func:`time.perf_counter_ns`. So every enforcer sees
the whole sequence in order, keeps its own state across blocks, and the
enforcers take turns every few milliseconds. The garbage collector is
disabled inside timing blocks (``disable_gc=True``) so that a collection
triggered by one enforcer's garbage is not billed to another. It is kept
cheap: one full collection before the timed loop, then the whole heap is
frozen (:func:`gc.freeze`: the long-lived objects leave the collector's view)
and between blocks only the young generation is collected
(``gc.collect(0)``: the blocks' cyclic garbage, microseconds instead of the
milliseconds of a full collection over the whole heap); the heap is unfrozen
when the replay ends.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from governors.base import Enforcer, Observation
from plant.exceptions import InputError

#: Default repetitions of the whole sequence (the CLI's ``--repetitions``).
DEFAULT_REPETITIONS = 5
#: Default cap on the replayed sequence length; longer recordings are subsampled evenly.
DEFAULT_MAX_OBSERVATIONS = 2000
#: Default observations per interleaving block.
DEFAULT_BLOCK_SIZE = 50

EnforcerFactory = Callable[[], Enforcer]


@dataclass(frozen=True)
class ReplayTiming:
    """Per-call times of every enforcer on one replayed sequence.

    Attributes
    ----------
    call_ns : dict[str, ndarray]
        Enforcer label -> per-call times [ns] (int64), ``repetitions * n_observations`` entries
        (fewer if the enforcer raised).
    errors : dict[str, str]
        Enforcer label -> error text, for enforcers that raised during the replay.
    n_observations, repetitions, block_size : int
        The replay's protocol.
    reference : str
        The label ratios are taken against (the ERG).
    """

    call_ns: dict[str, np.ndarray]
    errors: dict[str, str] = field(default_factory=dict)
    n_observations: int = 0
    repetitions: int = 0
    block_size: int = 0
    reference: str = "erg"

    @property
    def labels(self) -> tuple[str, ...]:
        """Enforcer labels in the order they were given."""
        return tuple(self.call_ns)

    def table(self) -> pd.DataFrame:
        """One row per enforcer: calls, median/p95/p99/max [us], ratios to the reference, status, error."""
        return timing_table(self.call_ns, self.errors, self.reference)

    def samples_frame(self) -> pd.DataFrame:
        """Long-form per-call samples (``enforcer``, ``call_ns``) for storage and plots."""
        parts = [pd.DataFrame({"enforcer": label, "call_ns": ns}) for label, ns in self.call_ns.items()]
        if not parts:
            return pd.DataFrame({"enforcer": pd.Series([], dtype="string"), "call_ns": pd.Series([], dtype="int64")})
        frame = pd.concat(parts, ignore_index=True)
        frame["enforcer"] = frame["enforcer"].astype("string")
        frame["call_ns"] = frame["call_ns"].astype("int64")
        return frame


#: Columns of :meth:`ReplayTiming.table` (and of ``timing.csv``).
TIMING_COLUMNS: tuple[str, ...] = (
    "enforcer",
    "calls",
    "median_us",
    "p95_us",
    "p99_us",
    "max_us",
    "median_ratio_to_ref",
    "p99_ratio_to_ref",
    "status",
    "error",
)


def timing_table(call_ns: Mapping[str, np.ndarray], errors: Mapping[str, str] | None = None,
                 reference: str = "erg") -> pd.DataFrame:
    """Summarise per-call samples: see :meth:`ReplayTiming.table`. Ratios are NaN without a reference."""
    errors = dict(errors or {})
    stats = {}
    for label, ns in call_ns.items():
        us = np.asarray(ns, dtype=np.float64) / 1e3
        if us.size:
            stats[label] = (us.size, *np.percentile(us, [50, 95, 99]), us.max())
        else:
            stats[label] = (0, np.nan, np.nan, np.nan, np.nan)
    ref = stats.get(reference)
    rows = []
    for label, (n, med, p95, p99, mx) in stats.items():
        rows.append(
            {
                "enforcer": label,
                "calls": n,
                "median_us": med,
                "p95_us": p95,
                "p99_us": p99,
                "max_us": mx,
                "median_ratio_to_ref": med / ref[1] if ref is not None and ref[1] > 0 else np.nan,
                "p99_ratio_to_ref": p99 / ref[3] if ref is not None and ref[3] > 0 else np.nan,
                "status": "failed" if label in errors else "ok",
                "error": errors.get(label, ""),
            }
        )
    frame = pd.DataFrame(rows, columns=list(TIMING_COLUMNS))
    frame["calls"] = frame["calls"].astype("int64")
    return frame


def subsample(observations: Sequence[Observation], max_observations: int | None) -> list[Observation]:
    """Return at most ``max_observations`` of ``observations``, evenly spaced over the whole run, in order."""
    obs = list(observations)
    if max_observations is None or len(obs) <= max_observations:
        return obs
    if int(max_observations) < 1:
        raise InputError("max_observations", max_observations, "an integer >= 1 (or None for all)")
    index = np.unique(np.linspace(0, len(obs) - 1, int(max_observations)).round().astype(int))
    return [obs[i] for i in index]


def replay_timing(
    observations: Sequence[Observation],
    factories: Mapping[str, EnforcerFactory],
    *,
    repetitions: int = DEFAULT_REPETITIONS,
    block_size: int = DEFAULT_BLOCK_SIZE,
    reference: str = "erg",
    disable_gc: bool = True,
    warmup: int | None = None,
    progress: bool = False,
) -> ReplayTiming:
    """Time every enforcer on the same observation sequence, interleaved (see the module docstring).

    Parameters
    ----------
    observations : sequence of Observation
        The recorded sequence (at least one).
    factories : mapping label -> callable
        Each returns a fresh enforcer; called once per label before timing starts.
    repetitions : int
        Passes over the whole sequence (each starts with ``reset(observations[0])``).
    block_size : int
        Observations per interleaving block.
    reference : str
        Label the ratios are taken against.
    disable_gc : bool
        Disable the garbage collector inside timing blocks (one full collection and :func:`gc.freeze` before
        the timed loop, a young-generation collection between blocks, :func:`gc.unfreeze` at the end).
    warmup : int, optional
        Untimed calls per enforcer (reset, then the first ``warmup`` observations) before the
        first repetition, so that one-time costs (numba compilation, solver set-up, caches) are
        not billed as a call. Default: one block.
    progress : bool
        Show a tqdm progress bar on stderr.

    Returns
    -------
    ReplayTiming
        An enforcer that raises (at construction, reset or a call) is recorded in
        ``errors`` with the calls timed so far, and the others go on.
    """
    obs = list(observations)
    _check_protocol(obs, factories, repetitions, block_size)
    labels = list(factories)
    n = len(obs)
    samples = {label: np.zeros(repetitions * n, dtype=np.int64) for label in labels}
    counts = dict.fromkeys(labels, 0)
    errors: dict[str, str] = {}
    enforcers = _make_enforcers(factories, errors)
    _warm_up(enforcers, obs, min(n, block_size if warmup is None else int(warmup)), errors)
    blocks = [(start, min(start + block_size, n)) for start in range(0, n, block_size)]
    bar = _progress(repetitions * len(blocks), progress)
    gc_was_enabled = gc.isenabled()
    froze = disable_gc and _freeze_heap()
    try:
        for _rep in range(repetitions):
            _reset_all(enforcers, obs[0], errors)
            for b, (start, stop) in enumerate(blocks):
                order = labels[b % len(labels):] + labels[: b % len(labels)]
                if disable_gc:
                    gc.collect(0)  # the young generation only: the heap was frozen before the loop
                    gc.disable()
                for label in order:
                    if label not in errors:
                        counts[label] = _time_calls(label, enforcers[label].command, obs, start, stop, samples[label],
                                                    counts[label], errors)
                if disable_gc and gc_was_enabled:
                    gc.enable()
                bar.update(1)
    finally:
        if froze:
            gc.unfreeze()
        if gc_was_enabled:
            gc.enable()
        bar.close()
    call_ns = {label: samples[label][: counts[label]].copy() for label in labels}
    return ReplayTiming(call_ns, errors, n_observations=n, repetitions=int(repetitions), block_size=int(block_size),
                        reference=reference)


def _freeze_heap() -> bool:
    """Collect the whole heap once, then freeze it (:func:`gc.freeze`) so that the per-block collections only
    traverse what the replay allocates. Returns whether the caller must :func:`gc.unfreeze` at the end: not if
    someone else had frozen objects already (unfreezing would release theirs too; ours then stay frozen)."""
    gc.collect()
    if gc.get_freeze_count():
        return False
    gc.freeze()
    return True


def _check_protocol(obs: Sequence[Observation], factories: Mapping[str, EnforcerFactory], repetitions: Any,
                    block_size: Any) -> None:
    """Refuse an empty sequence, no enforcer, or a repetition count or block size that is not an integer >= 1."""
    if not obs:
        raise InputError("observations", "[]", "a non-empty sequence of Observation")
    if not isinstance(repetitions, (int, np.integer)) or isinstance(repetitions, bool) or repetitions < 1:
        raise InputError("repetitions", repetitions, "an integer >= 1")
    if not isinstance(block_size, (int, np.integer)) or isinstance(block_size, bool) or block_size < 1:
        raise InputError("block_size", block_size, "an integer >= 1")
    if not factories:
        raise InputError("factories", "{}", "at least one enforcer")


def _make_enforcers(factories: Mapping[str, EnforcerFactory], errors: dict[str, str]) -> dict[str, Any]:
    """One enforcer per label; a factory that raises is recorded in ``errors`` (the others go on)."""
    enforcers: dict[str, Any] = {}
    for label in factories:
        try:
            enforcers[label] = factories[label]()
        except Exception as exc:  # recorded, the others go on
            errors[label] = f"{type(exc).__name__}: {exc}"
    return enforcers


def _reset_all(enforcers: Mapping[str, Any], first: Observation, errors: dict[str, str]) -> None:
    """``reset(first)`` every enforcer that has not failed; one that raises is recorded in ``errors``."""
    for label, enforcer in enforcers.items():
        if label in errors:
            continue
        try:
            enforcer.reset(first)
        except Exception as exc:
            errors[label] = f"{type(exc).__name__}: {exc}"


def _warm_up(enforcers: Mapping[str, Any], obs: Sequence[Observation], n_warm: int, errors: dict[str, str]) -> None:
    """Untimed: reset each enforcer and call it on the first ``n_warm`` observations (one-time costs)."""
    for label, enforcer in enforcers.items():
        try:
            enforcer.reset(obs[0])
            for i in range(n_warm):
                enforcer.command(obs[i])
        except Exception as exc:
            errors[label] = f"{type(exc).__name__}: {exc}"


def _time_calls(label: str, command: Callable[[Observation], Any], obs: Sequence[Observation], start: int, stop: int,
                out: np.ndarray, k: int, errors: dict[str, str]) -> int:
    """Time ``command`` on ``obs[start:stop]``, each call alone, into ``out[k:]`` [ns]; returns the next free index.
    A call that raises ends the enforcer's timing (recorded in ``errors`` under ``label``)."""
    perf = time.perf_counter_ns
    try:
        for i in range(start, stop):
            t0 = perf()
            command(obs[i])
            out[k] = perf() - t0
            k += 1
    except Exception as exc:
        errors[label] = f"{type(exc).__name__}: {exc}"
    return k


def record_observations(scenario: Any, enforcer: Any = "none", **overrides: Any) -> list[Observation]:
    """Run ``scenario`` once with ``enforcer`` and return its observation sequence
    (``bench.run(..., record_observations=True)``)."""
    from bench.loop.run import run  # the harness; imported here so this module works without it

    result = run(scenario, enforcer, record_observations=True, **overrides)
    if not result.observations:
        raise InputError("scenario", str(scenario), "a scenario whose run records at least one observation")
    return list(result.observations)


def _progress(total: int, enabled: bool):
    if enabled:
        from tqdm import tqdm

        return tqdm(total=total, desc="replay timing", unit="block", leave=False)
    return _NoBar()


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def synthetic_observations(n: int, *, dt_s: float = 1e-3, speed_mps: float = 0.2, mu_s: float = 0.2,
                           seed: int = 0) -> list[Observation]:
    """A plausible trot-like observation sequence without the plant (for tests and budgets without the harness).

    The body moves forward at ``speed_mps`` at 0.5 m height with small noise; the stance
    pair alternates every 0.25 s, the stance feet sit under the diagonal hips.
    Gains are the authors' ``K_p = diag(0, 15, 20)``, ``K_d = diag(5, 5, 0)``.
    """
    if int(n) < 1:
        raise InputError("n", n, "an integer >= 1")
    rng = np.random.default_rng(seed)
    K = np.hstack([np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])])
    hips = np.array([[0.2, -0.1], [0.2, 0.1], [-0.2, -0.1], [-0.2, 0.1]])
    pairs = ((0, 3), (1, 2))
    half_period_s = 0.25
    out = []
    for k in range(int(n)):
        t = k * dt_s
        phase = int(t // half_period_s)
        pair = pairs[phase % 2]
        x_r = np.array([speed_mps * t, 0.0, 0.5, speed_mps, 0.0, 0.0])
        x_p = x_r + rng.normal(0.0, [0.01, 0.01, 0.005, 0.05, 0.05, 0.02])
        touchdown_x = speed_mps * phase * half_period_s
        feet = np.array([[touchdown_x + hips[i, 0], hips[i, 1], 0.0] for i in pair])
        times = np.array([(phase + 1 + j) * half_period_s for j in range(3)])
        sched_pairs = tuple(pairs[(phase + j) % 2] for j in range(3))
        sched_feet = np.array(
            [[[speed_mps * (phase + j) * half_period_s + hips[i, 0], hips[i, 1], 0.0] for i in p]
             for j, p in enumerate(sched_pairs)]
        )
        out.append(
            Observation(
                time_s=t,
                x_p=x_p,
                x_r=x_r,
                x_r_rate=np.array([speed_mps, 0.0, 0.0, 0.0, 0.0, 0.0]),
                stance_pair=pair,
                stance_feet=feet,
                K=K,
                mass=4.3,
                mu_s=mu_s,
                u_min=1.0,
                dt=dt_s,
                schedule_times_s=times,
                schedule_pairs=sched_pairs,
                schedule_feet=sched_feet,
            )
        )
    return out
