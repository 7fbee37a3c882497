"""Huge MPC horizons through every way in (``--option mpc.horizon``, ``scale --horizons``): refused in one line
with exit 2 before anything is built or written (governors.mpc.enforcer.MAX_HORIZON; a horizon of 100000 used to
build for more than 10 min at 3 GB, deaf to SIGINT and SIGTERM in native CasADi code)."""

from __future__ import annotations

import time

import pytest

import governors
from bench.cli import main as cli
from tests.support.cli_fakes import one_error_line

pytestmark = pytest.mark.skipif("mpc" not in governors.available(), reason="the mpc enforcer is not available here")

REFUSED_WITHIN_S = 10.0
"""A refusal comes before any build: well under the ~5 s a horizon of 201 took to build (and run one step)."""


def _previous_output(out) -> bytes:
    out.mkdir(parents=True)
    (out / "metadata.json").write_text('{"kind": "comparison", "marker": "previous"}\n')
    return (out / "metadata.json").read_bytes()


@pytest.mark.parametrize("horizon", ["201", "100000"])
def test_run_refuses_a_horizon_above_the_bound_and_keeps_the_output(horizon, tmp_path, capsys):
    out = tmp_path / "D"
    before = _previous_output(out)
    start = time.perf_counter()
    status = cli.main(["run", "--scenario", "short", "--enforcer", "mpc", "--option", f"mpc.horizon={horizon}",
                       "--set", "run.n_steps=1", "--out", str(out)])
    assert status == 2
    assert time.perf_counter() - start < REFUSED_WITHIN_S
    one_error_line(capsys, "MpcEnforcer.horizon", horizon, "an integer from 1 to 200")
    assert (out / "metadata.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["D"]  # no staging directory, no lock left


@pytest.mark.parametrize("horizons", ["5,100000", "201"])
def test_scale_refuses_a_horizon_above_the_bound_before_recording_its_run(horizons, tmp_path, capsys):
    start = time.perf_counter()
    status = cli.main(["scale", "--scenario", "short", "--enforcers", "none", "--mpc-enforcers", "mpc:gi_numba",
                       "--horizons", horizons, "--out", str(tmp_path / "S")])
    assert status == 2
    assert time.perf_counter() - start < REFUSED_WITHIN_S
    one_error_line(capsys, "--horizons", horizons.split(",")[-1], "an integer from 1 to")
    assert list(tmp_path.iterdir()) == []
