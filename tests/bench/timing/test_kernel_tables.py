"""The embedded-timing tables (bench/timing/kernel_tables.py): the floor and the ratios they state, the step-cost
fit, the ERG's operation count."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.timing import kernel_layers as kt
from bench.timing import kernel_tables as tables
from tests.support.kernels import OBS, enforcer_factory


@pytest.mark.slow  # compiles the timing loops of every kernel: minutes on a fresh machine
def test_embedded_timing_tables_state_the_floor_and_the_ratios() -> None:
    labels = ("none", "erg", "erg_recover", "qp", "qp:gi_numba", "mpc:gi_numba")
    et = kt.embedded_timing(OBS, {label: enforcer_factory(label) for label in labels}, max_observations=200,
                            repetitions=2, block_size=50, max_run_observations=300)
    assert not et.errors
    k = tables.kernel_table(et).set_index("enforcer")
    assert list(k.index) == ["none", "erg", "erg_recover", "qp:gi_numba", "mpc:gi_numba"]
    assert (k["calls"] == 400).all()
    assert k.loc["none", "net_median_ns"] == 0.0
    assert k.loc["erg", "median_ratio_to_erg"] == 1.0 and k.loc["erg", "net_ratio_to_erg"] == 1.0
    assert math.isclose(k.loc["erg", "net_median_ns"], k.loc["erg", "median_ns"] - k.loc["none", "median_ns"])
    layers = tables.layers_table(et).set_index("enforcer")
    assert math.isnan(layers.loc["qp", "kernel_median_us"])  # no compiled whole-step kernel for OSQP
    assert layers.loc["qp", "solver_internal_median_us"] > 0.0
    assert (layers["kernel_share_of_call"].dropna() < 1.0).all()  # a kernel is cheaper than its Python call
    split = tables.split_table(et)
    assert set(split["layer"]) == {"kernel", "python call"}
    worst = tables.worst_case_table(et).set_index("enforcer")
    assert worst.loc["qp:gi_numba", "count_limit"] == 50 and worst.loc["mpc:gi_numba", "count_limit"] == 200
    assert worst.loc["qp:gi_numba", "count_max"] >= 1 and worst.loc["erg_recover", "count_max"] >= 1
    assert worst.loc["qp:gi_numba", "run_calls"] == 300
    deadlines = tables.deadline_table(et)
    assert (deadlines["over_1000us"] <= deadlines["over_100us"]).all()


def test_the_step_cost_fit_recovers_a_linear_cost() -> None:
    counts = np.repeat(np.arange(6), 20)
    ns = 300.0 + 45.0 * counts + np.tile(np.linspace(-5, 5, 20), 6)
    base, per_step = tables.step_cost_fit(counts, ns)
    assert base == pytest.approx(300.0) and per_step == pytest.approx(45.0)
    assert all(math.isnan(v) for v in tables.step_cost_fit(np.zeros(50), np.ones(50)))


def test_the_erg_operation_count_is_rows_times_dimension_based() -> None:
    ops = tables.erg_operation_count()
    assert ops["rows_x_dimension"] == 60
    assert ops["J_r = J_a K"] == 180
    parts = (v for name, v in ops.items() if name not in ("rows_x_dimension", "total_multiply_adds"))
    assert ops["total_multiply_adds"] == sum(parts)
    assert tables.erg_operation_count(n_rows=34)["rows_x_dimension"] == 204
