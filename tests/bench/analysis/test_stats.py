"""bench/analysis/stats.py against hand-computed and published values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.analysis import stats
from plant.exceptions import InputError


# Newcombe (1998), "Two-sided confidence intervals for the single proportion: comparison of seven methods",
# Statistics in Medicine 17, Table II, method 3 (Wilson score interval without continuity correction).
@pytest.mark.parametrize("k, n, lo, hi", [
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0, 0.1611),
    (1, 29, 0.0061, 0.1718),
])
def test_wilson_interval_matches_newcombe_1998(k, n, lo, hi):
    got = stats.wilson_interval(k, n)
    assert got[0] == pytest.approx(lo, abs=5e-5) and got[1] == pytest.approx(hi, abs=5e-5)


def test_wilson_interval_closed_form_and_edges():
    z = 1.959963984540054
    # 0 of n: the upper end is z^2 / (n + z^2); n of n: the mirror image
    assert stats.wilson_interval(0, 10) == (0.0, pytest.approx(z * z / (10 + z * z), rel=1e-12))
    lo, hi = stats.wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(10 / (10 + z * z), rel=1e-12)
    # symmetric about 1/2 at k = n/2, centred on the shrunk estimate otherwise
    lo, hi = stats.wilson_interval(5, 10)
    assert lo + hi == pytest.approx(1.0, abs=1e-15) and lo == pytest.approx(0.2366, abs=5e-5)
    assert all(math.isnan(v) for v in stats.wilson_interval(0, 0))
    # a wider level gives a wider interval
    assert stats.wilson_interval(3, 10, 0.99)[0] < stats.wilson_interval(3, 10, 0.95)[0]


@pytest.mark.parametrize("args", [(-1, 10), (11, 10), (1.5, 10), (True, 3)])
def test_wilson_interval_refuses_bad_counts(args):
    with pytest.raises(InputError):
        stats.wilson_interval(*args)


@pytest.mark.parametrize("b, c, p", [
    (1, 7, 18 / 256),        # 2 * (C(8,0) + C(8,1)) / 2^8
    (0, 5, 2 / 32),          # 2 * C(5,0) / 2^5
    (7, 1, 18 / 256),        # symmetric
    (2, 10, 2 * (1 + 12 + 66) / 4096),
    (3, 3, 1.0),             # 2 * 42/64 > 1: capped
    (0, 0, 1.0),             # no discordant pair
])
def test_exact_mcnemar_on_hand_computed_tables(b, c, p):
    assert stats.mcnemar_exact(b, c) == pytest.approx(p, rel=1e-12)


def test_exact_mcnemar_for_many_pairs_stays_finite():
    p = stats.mcnemar_exact(450, 600)  # 2^1050 overflows a float: the log branch
    assert 0.0 < p < 1e-4
    assert stats.mcnemar_exact(600, 600) == 1.0


def test_paired_comparison_counts_the_2x2_table():
    first = [True, True, False, True, False, True, True, True]
    second = [True, False, False, False, True, False, False, False]
    result = stats.paired_comparison(first, second)
    assert (result.n, result.both, result.only_first, result.only_second, result.neither) == (8, 1, 5, 1, 1)
    assert result.difference == pytest.approx((5 - 1) / 8)
    assert result.p_value == pytest.approx(2 * (1 + 6) / 64)
    with pytest.raises(InputError):
        stats.paired_comparison([True], [True, False])


def test_quartiles_interpolate_like_numpy_and_skip_nan():
    assert stats.quartiles([1.0, 2.0, 3.0, 4.0, np.nan]) == (1.75, 2.5, 3.25)
    assert all(math.isnan(v) for v in stats.quartiles([np.nan]))


def test_crossing_interpolates_the_first_pass_through_the_level():
    x = [0.0, 1.0, 2.0, 3.0]
    assert stats.crossing(x, [1.0, 0.8, 0.2, 0.0]) == pytest.approx(1.5)  # falling
    assert stats.crossing(x, [0.0, 0.25, 0.75, 1.0]) == pytest.approx(1.5)  # rising
    assert stats.crossing(x, [1.0, 0.5, 0.0, 0.0]) == pytest.approx(1.0)  # through a point exactly at 50 %
    assert math.isnan(stats.crossing(x, [1.0, 0.5, 1.0, 1.0]))  # touches 50 % and goes back: no crossing
    assert math.isnan(stats.crossing(x, [1.0, 0.9, 0.8, 0.7]))
    assert stats.crossing(x, [1.0, np.nan, 0.0, 0.0]) == pytest.approx(1.0)  # a NaN cell skipped


def test_bootstrap_crossing_brackets_the_crossing_and_is_repeatable():
    """Cells whose rates fall 1.0, 0.8, 0.3, 0.0 over 10 N steps cross 50 % at 26 N: the interval of 100-trial cells
    brackets it, is the same on a second call (fixed seed), and narrows with more trials per cell."""
    from bench.analysis.stats import bootstrap_crossing

    x = [10.0, 20.0, 30.0, 40.0]

    def cells(n):
        return [np.arange(n) < round(rate * n) for rate in (1.0, 0.8, 0.3, 0.0)]

    cross = stats.crossing(x, [1.0, 0.8, 0.3, 0.0])
    assert cross == pytest.approx(26.0)
    lo, hi, none = bootstrap_crossing(x, cells(100))
    assert lo < cross < hi and none == 0.0
    assert (lo, hi, none) == bootstrap_crossing(x, cells(100))
    lo_few, hi_few, _ = bootstrap_crossing(x, cells(10))
    assert hi_few - lo_few > hi - lo


def test_bootstrap_crossing_of_a_curve_that_never_crosses():
    from bench.analysis.stats import bootstrap_crossing

    lo, hi, none = bootstrap_crossing([1.0, 2.0], [np.ones(20, bool), np.ones(20, bool)])
    assert np.isnan(lo) and np.isnan(hi) and none == 1.0
