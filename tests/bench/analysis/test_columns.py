"""The summary from the log's columns (``keep_log=False``, a robustness trial's) is the DataFrame's, metric by
metric, and the walking rows are taken alike from both (bench/analysis/columns.py)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

import bench
from bench.analysis import metrics
from bench.analysis.columns import column, columns, n_rows, take_rows


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@pytest.mark.parametrize("scenario, enforcer, overrides", [
    ("short", "erg", {}),
    ("short", "qp:gi_numba", {"ground.slope_deg": 8.0}),
    ("push_lateral", "none", {"run.n_steps": 12, "events[0].force_N": [0.0, 120.0, 0.0]}),  # falls
    ("turn", "erg_dsm", {"run.n_steps": 6}),
])
def test_the_summary_without_the_frame_is_the_frames(scenario, enforcer, overrides):
    kept = bench.run(scenario, enforcer, **overrides)
    bare = bench.run(scenario, enforcer, keep_log=False, **overrides)
    assert bare.log is None and isinstance(kept.log, pd.DataFrame)
    timing = {"loop_steps_per_s", "realtime_factor", "compute_median_us", "compute_p95_us", "compute_p99_us",
              "compute_max_us", "solver_internal_median_us"}
    differ = {k: (kept.summary[k], bare.summary[k]) for k in metrics.SUMMARY_KEYS
              if k not in timing and not _same(kept.summary[k], bare.summary[k])}
    assert not differ


def test_rows_are_taken_alike_from_a_frame_and_from_its_columns():
    frame = pd.DataFrame({"stance_pair": np.array([-1, -1, 0, 1, 0], dtype=np.int8), "v": np.arange(5.0)})
    cols = {name: frame[name].to_numpy() for name in frame.columns}
    for keep in (frame["stance_pair"].to_numpy() >= 0, np.array([True, False, True, False, True]),
                 np.zeros(5, dtype=bool)):
        from_frame, from_cols = take_rows(frame, keep), take_rows(cols, keep)
        assert n_rows(from_frame) == n_rows(from_cols) == int(keep.sum())
        np.testing.assert_array_equal(column(from_frame, "v"), column(from_cols, "v"))
        names = ["v", "stance_pair"]
        np.testing.assert_array_equal(columns(from_frame, names), columns(from_cols, names))
    walking = metrics.walking_rows(frame)
    assert list(walking["v"]) == [2.0, 3.0, 4.0]
