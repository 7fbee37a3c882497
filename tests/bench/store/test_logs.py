"""bench/store/logs.py: the log round trip through parquet, checked against the log schema."""

from __future__ import annotations

import pandas as pd
import pytest

from bench.analysis.schema import LogSchemaError
from bench.store.logs import read_log, write_log
from tests.support.logs import synthetic_log


def test_log_schema_round_trip_through_parquet(tmp_path):
    log = synthetic_log(300)
    path = tmp_path / "erg.parquet"
    write_log(log, path)
    back = read_log(path)
    pd.testing.assert_frame_equal(log, back)


def test_write_log_rejects_a_log_off_schema(tmp_path):
    log = synthetic_log(10).drop(columns=["h_w_min"])
    with pytest.raises(LogSchemaError, match="h_w_min"):
        write_log(log, tmp_path / "x.parquet")
    assert not list(tmp_path.iterdir())


def test_read_log_rejects_a_file_with_a_wrong_dtype(tmp_path):
    log = synthetic_log(10)
    log["compute_ns"] = log["compute_ns"].astype("float64")
    path = tmp_path / "x.parquet"
    log.to_parquet(path, index=False)
    with pytest.raises(LogSchemaError, match="compute_ns"):
        read_log(path)
