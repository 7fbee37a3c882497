"""Per-step timing of the HROM backends and friction laws: ``python -m bench.timing.plant_step``.

Times ``HROM.step`` (checked, returns a new array) of both backends and the
unchecked in-place ``HROM.step_into`` of the fast one, each call timed on its
own with ``perf_counter_ns`` (the timer's own cost, printed, is included), on a
standing state with all four feet in contact and slipping slightly (every
branch of the ground model active), for both friction laws (``stick_slip``, the
default, and ``regularised``), and for the stick-slip law on a 10 deg slope with a
friction patch under the front feet (the surface-frame kernels, docs/plant.md 2c); the fast calls are
interleaved in blocks so that all see the same machine load, and their median ratios are printed. Also
runs the paper-length run (5 s at dt = 1e-4 s, 50,000 steps) through ``HROM.simulate`` and prints its
wall time.

Take the figures as upper bounds on a loaded machine: run it twice, and keep
the lower.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from plant import state as S
from plant.hrom import HROM
from plant.params import GroundParams


def bench_state(model: HROM) -> np.ndarray:
    """Standing, preloaded, all four feet in contact, body sliding and turning slightly."""
    x = model.standing_state(preload=True)
    x[S.VELOCITY] = [0.01, -0.004, 0.0]
    x[S.OMEGA] = [0.02, -0.01, 0.03]
    x[S.QD_LEGS] = 0.01
    return x


def time_calls(fn, n: int) -> np.ndarray:
    """Wall time of ``n`` separate calls of ``fn()`` [ns]."""
    out = np.empty(n)
    clock = time.perf_counter_ns
    for k in range(n):
        t0 = clock()
        fn()
        out[k] = clock() - t0
    return out


def interleaved(calls: dict, n: int, block: int = 1000) -> dict:
    """Time ``n`` calls of each function of ``calls`` in alternating blocks of ``block`` calls [ns]."""
    out = {name: [] for name in calls}
    done = 0
    while done < n:
        size = min(block, n - done)
        for name, fn in calls.items():
            out[name].append(time_calls(fn, size))
        done += size
    return {name: np.concatenate(parts) for name, parts in out.items()}


def _row(name: str, ns: np.ndarray) -> str:
    us = ns / 1e3
    return f"{name:<44} {np.median(us):>10.2f} {np.percentile(us, 99):>10.2f} {us.min():>10.2f} {len(us):>8d}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.timing.plant_step", description=__doc__.splitlines()[0])
    parser.add_argument("--n-fast", type=int, default=50_000, help="timed calls of the fast backend (default 50000)")
    parser.add_argument("--n-reference", type=int, default=2_000, help="timed calls of the reference (default 2000)")
    parser.add_argument("--dt", type=float, default=1e-4, help="physics step [s] (default 1e-4)")
    args = parser.parse_args(argv)
    if args.n_fast < 1 or args.n_reference < 1:
        parser.error("--n-fast and --n-reference must be >= 1")

    fast = HROM(backend="fast")
    regularised = HROM(ground=GroundParams(model="regularised"), backend="fast")
    surface = HROM(ground=GroundParams(slope_deg=10.0, mu_s=0.6,
                                       patches=[{"x_min_m": 0.1, "x_max_m": 1.0, "mu_s": 0.3}]), backend="fast")
    x_surface = bench_state(surface)
    ref = HROM(backend="reference")
    x = bench_state(fast)
    u = np.zeros(S.INPUT_SIZE)
    dt = args.dt
    out = np.empty(S.STATE_SIZE)

    t0 = time.perf_counter()
    fast.step(x, u, dt)  # compile or load the numba cache
    warm_s = time.perf_counter() - t0
    for _ in range(2000):
        for model, state in ((fast, x), (regularised, x), (surface, x_surface)):
            model.step(state, u, dt)
            model.step_into(state.copy(), u, dt, out)

    print(f"bench.timing.plant_step: HROM per-step wall time, dt = {dt:g} s, python {platform.python_version()}, "
          f"{platform.machine()}; first fast call (compile/cache load) {warm_s:.2f} s")
    print(f"{'call':<44} {'median us':>10} {'p99 us':>10} {'min us':>10} {'calls':>8}")
    print(_row("timer overhead (empty call)", time_calls(lambda: None, 20_000)))
    laws = {"stick_slip": (fast, x), "regularised": (regularised, x), "surface": (surface, x_surface)}
    step = interleaved({name: (lambda m=m, z=z: m.step(z, u, dt)) for name, (m, z) in laws.items()}, args.n_fast)
    into = interleaved({name: (lambda m=m, z=z: m.step_into(z, u, dt, out)) for name, (m, z) in laws.items()},
                       args.n_fast)
    for name in laws:
        print(_row(f"fast {name:<11} HROM.step", step[name]))
        print(_row(f"fast {name:<11} HROM.step_into (unchecked)", into[name]))
    for other in ("regularised", "surface"):
        print(f"stick_slip / {other} median: HROM.step {np.median(step['stick_slip']) / np.median(step[other]):.3f}, "
              f"step_into {np.median(into['stick_slip']) / np.median(into[other]):.3f}")
    print(_row("reference stick_slip  HROM.step", time_calls(lambda: ref.step(x, u, dt), args.n_reference)))

    n_run = int(round(5.0 / dt))
    t0 = time.perf_counter()
    fast.simulate(x, u, dt, n_run)
    run_s = time.perf_counter() - t0
    print(f"fast HROM.simulate, 5 s simulated ({n_run} steps): {run_s:.3f} s wall, "
          f"{run_s / n_run * 1e6:.2f} us/step, real-time factor {5.0 / run_s:.1f}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
