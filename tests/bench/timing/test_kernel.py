"""Kernel timing (bench/timing/kernel_loops.py, bench/timing/kernel_layers.py, bench/timing/kernel_tables.py): the compiled steps
equal their enforcers, the clock is the replay's, the protocol and the tables say what they claim."""

from __future__ import annotations

import functools
import math
import sys
import time

import numpy as np
import pytest

import governors
from bench.timing import kernel_layers as kt
from bench.timing import kernel_loops as kernels
from bench.timing import kernel_tables as tables
from bench.timing.replay import synthetic_observations
from governors.erg_constants import STATUS_NAMES
from plant.exceptions import InputError

# mu_s = 0.05: the friction rows bind on most steps, so the active sets and the recovery do work
OBS = synthetic_observations(400, mu_s=0.05)


def _make(label: str):
    name, _, solver = label.partition(":")
    return governors.make(name, **({"solver": solver} if solver else {}))


def _factory(label: str):
    return functools.partial(_make, label)


@pytest.fixture(scope="module")
def arrays():
    return kernels.pack_observations(OBS)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="perf_counter_ns is CLOCK_MONOTONIC on Linux")
def test_the_compiled_clock_is_the_replay_clock() -> None:
    kernels.clock_ns()
    before = time.perf_counter_ns()
    now = kernels.clock_ns()
    after = time.perf_counter_ns()
    assert before <= now <= after


def test_observations_pack_into_rows_with_the_schedule_padded(arrays) -> None:
    assert arrays.n == len(OBS)
    assert arrays.x_p.shape == (len(OBS), 6) and arrays.K.shape == (len(OBS), 3, 6)
    assert arrays.x_p.flags.c_contiguous and arrays.schedule_feet.flags.c_contiguous
    i = 123
    np.testing.assert_array_equal(arrays.stance_feet[i], OBS[i].stance_feet)
    k = arrays.n_phases[i]
    assert k == OBS[i].schedule_times_s.shape[0]
    np.testing.assert_array_equal(arrays.schedule_times_s[i, :k], OBS[i].schedule_times_s)
    np.testing.assert_array_equal(arrays.schedule_feet[i, :k], OBS[i].schedule_feet)
    with pytest.raises(InputError):
        kernels.pack_observations([])


# The pass-through runs in the default suite; the other timing loops take 15-30 s each to compile on a fresh
# machine and run with `pytest -m slow` (the enforcers' own compiled-equals-reference tests stay in the default run).
@pytest.mark.parametrize("label", [pytest.param(label, marks=[] if label == "none" else [pytest.mark.slow])
                                   for label in kernels.KERNEL_LABELS])
def test_each_kernel_equals_its_enforcer_step_by_step(label, arrays) -> None:
    """The compiled step run from the compiled loop, observation by observation, commands exactly what
    the enforcer's Python ``command`` does (same state carried from step to step, same counts)."""
    kernel = kernels.kernel_for(label, _make(label), arrays, OBS[0])
    reference = _make(label)
    kernel.reset()
    reference.reset(OBS[0])
    n = arrays.n
    ns, code, count = (np.zeros(n, np.int64) for _ in range(3))
    busy = 0
    for i in range(n):
        kernel.run(i, i + 1, ns, code, count, i)
        cmd = reference.command(OBS[i])
        a = kernel.outputs[10:13] if label == "qp:gi_numba" else kernel.a
        np.testing.assert_array_equal(a, cmd.a, err_msg=f"{label} step {i}")
        if label in ("qp:gi_numba", "mpc:gi_numba"):
            assert count[i] == cmd.iterations
            grf = kernel.outputs[0:6].reshape(2, 3) if label == "qp:gi_numba" else kernel.grf
            np.testing.assert_array_equal(grf, cmd.grf)
        if label == "erg_recover":
            assert (count[i] == 0) == (cmd.status == "ok")
        busy += count[i] > 0
        assert not cmd.fallback
        if label.startswith("erg"):
            assert STATUS_NAMES[code[i]] == cmd.status
        else:
            assert code[i] == 0
    assert (ns > 0).all()
    if kernel.count_name:
        assert busy > n // 10  # the binding rows made the active set / the recovery work


def test_a_kernel_refuses_what_it_cannot_time(arrays) -> None:
    assert kernels.kernel_for("qp", _make("qp"), arrays, OBS[0]) is None
    with pytest.raises(InputError, match="resolve_every"):
        kernels.kernel_for("mpc:gi_numba", governors.make("mpc", solver="gi_numba", resolve_every=2), arrays, OBS[0])
    with pytest.raises(InputError, match="fast"):
        kernels.kernel_for("erg", governors.make("erg", fast=False), arrays, OBS[0])


@pytest.mark.slow  # compiles the timing loops of every kernel: minutes on a fresh machine
def test_the_split_loop_times_both_halves_of_the_same_step(arrays) -> None:
    built = kt.build_kernels({label: _factory(label) for label in ("qp:gi_numba", "mpc:gi_numba")}, arrays, OBS[0])
    split = kt.split_replay(built, arrays.n, repetitions=2, block_size=50)
    for label, (build, solve) in split.items():
        assert build.size == solve.size == 2 * arrays.n
        assert (build > 0).all() and (solve > 0).all()


def test_interleave_runs_every_block_of_every_label_once_per_repetition_in_rotated_order() -> None:
    calls: list[tuple[str, int, int, int]] = []
    resets: list[str] = []
    kt.interleave(7, ["a", "b", "c"], 3, 2, resets.append, lambda label, start, stop, k0: calls.append((label, start, stop, k0)))
    assert resets == ["a", "b", "c"] * 2
    assert len(calls) == 2 * 3 * 3
    assert [c[0] for c in calls[:9]] == ["a", "b", "c", "b", "c", "a", "c", "a", "b"]
    assert calls[3][1:] == (3, 6, 3) and calls[-1][1:] == (6, 7, 13)


def test_the_python_pass_times_the_solver_call_inside_the_command() -> None:
    labels = ("erg", "qp", "qp:gi_numba", "mpc:gi_numba")
    records, errors = kt.python_pass(OBS[:120], {label: _factory(label) for label in labels}, block_size=40)
    assert not errors
    assert records["erg"].solve_method == "" and np.isnan(records["erg"].solve_ns).all()
    assert records["qp"].solve_method == "solve_rows"
    assert records["qp:gi_numba"].solve_method == records["mpc:gi_numba"].solve_method == "solve"
    for label in labels[1:]:
        r = records[label]
        assert np.isfinite(r.solve_ns).all()
        assert (r.solve_ns < r.total_ns).all()
    assert np.nanmedian(records["qp"].internal_us) > 0.0  # OSQP reports its own time


@pytest.mark.slow  # compiles the timing loops of every kernel: minutes on a fresh machine
def test_embedded_timing_tables_state_the_floor_and_the_ratios() -> None:
    labels = ("none", "erg", "erg_recover", "qp", "qp:gi_numba", "mpc:gi_numba")
    et = kt.embedded_timing(OBS, {label: _factory(label) for label in labels}, max_observations=200, repetitions=2,
                            block_size=50, max_run_observations=300)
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
    assert ops["total_multiply_adds"] == sum(v for name, v in ops.items() if name not in ("rows_x_dimension", "total_multiply_adds"))
    assert tables.erg_operation_count(n_rows=34)["rows_x_dimension"] == 204
