"""Without ``[actuators]`` the MuJoCo closed loop is the one of before the MuJoCo actuator limits, bit for bit: the
``short`` run's log columns (all but the two wall-clock ones) hash to the digests taken on the code before them
(``data/mujoco_short_before_limits.json``, commit 040f053), with no table and with a table whose limits are all
infinite (docs/mujoco.md section 8)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import bench

BEFORE = json.loads((Path(__file__).parent / "data" / "mujoco_short_before_limits.json").read_text())


def _digests(log: pd.DataFrame) -> dict[str, str]:
    """sha256 (16 hex digits) of each column's bytes (strings joined), the wall-clock columns left out."""
    out = {}
    for column in log.columns:
        if column in BEFORE["excluded"]:
            continue
        values = log[column]
        if str(values.dtype) == "string":
            data = "\x1f".join("<NA>" if pd.isna(v) else str(v) for v in values).encode()
        else:
            data = np.ascontiguousarray(values.to_numpy()).tobytes()
        out[column] = hashlib.sha256(data).hexdigest()[:16]
    return out


@pytest.mark.parametrize("table", [{}, {"actuators.leg_force_max_N": float("inf")}], ids=["no table", "all infinite"])
def test_the_short_mujoco_run_without_limits_is_bit_identical_to_before(table):
    result = bench.run(BEFORE["scenario"], BEFORE["enforcer"], **BEFORE["overrides"], **table)
    assert len(result.log) == BEFORE["rows"]
    got = _digests(result.log)
    missing = set(BEFORE["sha256_16"]) - set(got)  # columns added since (the workspace class's minima) may be extra
    assert not missing, missing
    changed = [c for c, d in BEFORE["sha256_16"].items() if got[c] != d]
    assert not changed, changed
