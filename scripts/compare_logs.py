"""Whether two checkouts give every enforcer the same closed-loop logs, bit for bit (timing columns aside).

Run it once per checkout with that checkout's code on ``PYTHONPATH`` (the script imports only ``bench.run``, which
every version has), then compare the two directories::

    PYTHONPATH=/path/to/main python3 scripts/compare_logs.py write /tmp/logs_main
    PYTHONPATH=. python3 scripts/compare_logs.py write /tmp/logs_branch
    python3 scripts/compare_logs.py compare /tmp/logs_main /tmp/logs_branch

``write`` runs the ``short`` scenario (and ``short`` with ``ground.mu_s = 0.1``, where the rows bind) for every
enforcer of :data:`ENFORCERS` and saves each log as Parquet; ``compare`` exits 1 naming the first column that
differs in any run (NaN equal to NaN), 0 if every run is identical. The wall-clock columns (:data:`TIMING`) are
left out: they are measurements, not results.
"""

from __future__ import annotations

import sys
from pathlib import Path

ENFORCERS = ("none", "erg", "erg_recover", "qp", "qp:gi_numba", "mpc", "mpc:gi_numba")
"""The enforcers (and backends) compared."""
CASES = (("short", {}), ("short_mu0.1", {"ground.mu_s": 0.1}))
"""``(label, overrides)`` of the ``short`` scenario's runs."""
TIMING = ("compute_ns", "solver_time_us")
"""Columns measured on the wall clock, not compared."""


def _file(directory: Path, label: str, enforcer: str) -> Path:
    return directory / f"{label}__{enforcer.replace(':', '_')}.parquet"


def write(directory: Path) -> int:
    """Run every case and enforcer and save the logs under ``directory``; returns 0."""
    import bench

    directory.mkdir(parents=True, exist_ok=True)
    for label, overrides in CASES:
        for enforcer in ENFORCERS:
            result = bench.run("short", enforcer, **overrides)
            result.log.to_parquet(_file(directory, label, enforcer))
            print(f"{label} {enforcer}: {len(result.log)} rows", flush=True)
    return 0


def compare(reference: Path, candidate: Path) -> int:
    """0 if every saved log of ``candidate`` equals ``reference``'s bit for bit (NaN = NaN), else 1."""
    import numpy as np
    import pandas as pd

    failures = 0
    for label, _ in CASES:
        for enforcer in ENFORCERS:
            a = pd.read_parquet(_file(reference, label, enforcer))
            b = pd.read_parquet(_file(candidate, label, enforcer))
            if list(a.columns) != list(b.columns) or len(a) != len(b):
                print(f"{label} {enforcer}: columns or length differ ({a.shape} vs {b.shape})")
                failures += 1
                continue
            differing = []
            for name in a.columns:
                if name in TIMING:
                    continue
                x, y = a[name].to_numpy(), b[name].to_numpy()
                if x.dtype.kind == "f" and y.dtype.kind == "f":
                    same = np.array_equal(x.view(np.uint64), y.view(np.uint64)) or np.array_equal(x, y, equal_nan=True)
                else:
                    same = bool((a[name].astype(str) == b[name].astype(str)).all())
                if not same:
                    differing.append(name)
            status = "identical" if not differing else f"DIFFERENT in {differing[:5]}"
            print(f"{label} {enforcer}: {status}")
            failures += bool(differing)
    return 1 if failures else 0


def main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "write":
        return write(Path(argv[1]))
    if len(argv) == 3 and argv[0] == "compare":
        return compare(Path(argv[1]), Path(argv[2]))
    print("usage: compare_logs.py write DIR | compare REFERENCE_DIR CANDIDATE_DIR", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
