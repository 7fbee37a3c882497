"""Statistics of robustness maps: binomial intervals, the exact McNemar test, quantiles, the 50 % crossing.

Everything here is plain arithmetic on counts (no random numbers), so it is tested against hand-computed
values (tests/bench/analysis/test_stats.py).

* :func:`wilson_interval`: the Wilson score interval of a binomial proportion (Wilson 1927; the interval
  Brown, Cai and DasGupta 2001 recommend for small n, and which, unlike the normal approximation, stays
  inside [0, 1] and is not degenerate at 0 or n successes).
* :func:`mcnemar_exact`: the exact (binomial) two-sided McNemar test for paired binary outcomes: under
  the null hypothesis that both enforcers succeed equally often on the same draws, the discordant pairs
  split ``Binomial(b + c, 1/2)``; ``p = min(1, 2 P(X <= min(b, c)))``.
* :func:`quartiles`: median and the 25th / 75th percentiles (linear interpolation, NumPy's default).
* :func:`crossing`: where a success-rate curve first crosses 50 %, linearly interpolated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist
from typing import Sequence

import numpy as np

from plant.exceptions import InputError


def _count(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise InputError(name, value, "an integer >= 0")
    return int(value)


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion.

    Parameters
    ----------
    successes, n : int
        Successes out of ``n`` trials (``0 <= successes <= n``).
    confidence : float
        Two-sided confidence level in (0, 1).

    Returns
    -------
    (lo, hi) : tuple of float
        ``(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` with ``p = successes / n`` and
        ``z`` the standard normal quantile of ``(1 + confidence) / 2``; ``(nan, nan)`` when ``n = 0``.
    """
    k, n = _count("successes", successes), _count("n", n)
    if k > n:
        raise InputError("successes", k, f"at most n = {n}")
    if not 0.0 < confidence < 1.0:
        raise InputError("confidence", confidence, "a level in (0, 1)")
    if n == 0:
        return float("nan"), float("nan")
    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p = k / n
    z2n = z * z / n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z * math.sqrt(p * (1.0 - p) / n + z2n / (4.0 * n)) / (1.0 + z2n)
    lo, hi = centre - half, centre + half
    # exact ends: the interval contains 0 (1) when there is no success (failure); rounding may miss it by 1e-17
    return (0.0 if k == 0 else max(0.0, lo)), (1.0 if k == n else min(1.0, hi))


def mcnemar_exact(b: int, c: int) -> float:
    """Exact two-sided McNemar p-value from the discordant pair counts.

    Parameters
    ----------
    b, c : int
        Pairs where only the first (``b``) or only the second (``c``) succeeded.

    Returns
    -------
    float
        ``min(1, 2 sum_{i <= min(b, c)} C(b + c, i) / 2^(b + c))``; 1 when there is no discordant pair.
    """
    b, c = _count("b", b), _count("c", c)
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1))
    return min(1.0, 2.0 * tail / 2.0**n) if n < 1000 else min(1.0, 2.0 * math.exp(math.log(tail) - n * math.log(2.0)))


@dataclass(frozen=True)
class PairedComparison:
    """Paired binary outcomes of an enforcer and a baseline on the same draws.

    Attributes
    ----------
    n : int
        Pairs (trials both ran).
    both, only_first, only_second, neither : int
        The 2 x 2 table: both succeeded, only the enforcer, only the baseline, neither.
    difference : float
        Success rate of the enforcer minus that of the baseline, ``(only_first - only_second) / n``.
    p_value : float
        :func:`mcnemar_exact` of ``(only_first, only_second)``.
    """

    n: int
    both: int
    only_first: int
    only_second: int
    neither: int
    difference: float
    p_value: float


def paired_comparison(first: Sequence[bool], second: Sequence[bool]) -> PairedComparison:
    """Compare paired success flags (same length, pair ``i`` on the same draws)."""
    a = np.asarray(first, dtype=bool)
    b = np.asarray(second, dtype=bool)
    if a.shape != b.shape or a.ndim != 1:
        raise InputError("paired outcomes", (a.shape, b.shape), "two flag vectors of the same length")
    both = int(np.count_nonzero(a & b))
    only_first = int(np.count_nonzero(a & ~b))
    only_second = int(np.count_nonzero(~a & b))
    neither = int(np.count_nonzero(~a & ~b))
    n = len(a)
    diff = (only_first - only_second) / n if n else float("nan")
    return PairedComparison(n, both, only_first, only_second, neither, diff, mcnemar_exact(only_first, only_second))


def quartiles(values: Sequence[float]) -> tuple[float, float, float]:
    """``(q25, median, q75)`` of the finite values (NaN when there are none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan"), float("nan")
    q25, q50, q75 = np.percentile(v, [25.0, 50.0, 75.0])
    return float(q25), float(q50), float(q75)


def crossing(x: Sequence[float], rate: Sequence[float], level: float = 0.5) -> float:
    """The first ``x`` where ``rate`` crosses ``level`` (either way), linearly interpolated between points.

    ``x`` ascending; points with a NaN rate are skipped. A point exactly at ``level`` is the crossing when
    the curve passes through it (the nearest points on either side lie on opposite sides). Returns NaN when
    the curve never crosses.
    """
    xs = np.asarray(x, dtype=float)
    rs = np.asarray(rate, dtype=float)
    ok = np.isfinite(rs)
    xs, rs = xs[ok], rs[ok] - level
    for i in range(1, xs.size):
        before, here = rs[i - 1], rs[i]
        if before * here < 0.0:
            return float(xs[i - 1] + before / (before - here) * (xs[i] - xs[i - 1]))
        if here == 0.0 and before != 0.0:
            after = next((r for r in rs[i + 1:] if r != 0.0), 0.0)
            if before * after < 0.0:
                return float(xs[i])
    return float("nan")


BOOTSTRAP_RESAMPLES = 2000
"""Resamples of :func:`bootstrap_crossing` (its 2.5 and 97.5 percentiles move by well under a cell's tenth between
seeds at 100 trials a cell)."""
BOOTSTRAP_SEED = 20261225
"""The resampling's seed: a report's interval is the same every time it is written from the same trials."""


def bootstrap_crossing(x: Sequence[float], successes: Sequence[Sequence[bool]], level: float = 0.5,
                       resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> tuple[float, float, float]:
    """A 95 % percentile-bootstrap interval of :func:`crossing`, resampling the trials within each cell.

    Parameters
    ----------
    x : sequence of float
        The cells' axis values, ascending.
    successes : sequence of sequences of bool
        Each cell's trial outcomes (a cell without trials has a NaN rate in every resample).
    level : float
        The rate whose crossing is sought.

    Returns
    -------
    lo, hi : float
        The 2.5 and 97.5 percentiles of the resampled crossings that exist [the axis' unit] (NaN if none does).
    none_fraction : float
        The fraction of resamples whose curve does not cross ``level`` (those are left out of ``lo``, ``hi``).
    """
    rng = np.random.default_rng(seed)
    cells = [np.asarray(c, dtype=float) for c in successes]
    xs = np.asarray(x, dtype=float)
    found = []
    for _ in range(int(resamples)):
        rates = [float(c[rng.integers(0, c.size, c.size)].mean()) if c.size else float("nan") for c in cells]
        value = crossing(xs, rates, level)
        if math.isfinite(value):
            found.append(value)
    none_fraction = 1.0 - len(found) / int(resamples)
    if not found:
        return float("nan"), float("nan"), none_fraction
    lo, hi = np.percentile(found, [2.5, 97.5])
    return float(lo), float(hi), none_fraction
