"""The layers of the embedded timing (bench/timing/kernel_layers.py): the split loop times both halves of a step,
the blocks interleave, the Python pass times the solver call inside the command."""

from __future__ import annotations

import numpy as np
import pytest

from bench.timing import kernel_layers as kt
from tests.support.kernels import OBS, enforcer_factory


@pytest.mark.slow  # compiles the timing loops of every kernel: minutes on a fresh machine
def test_the_split_loop_times_both_halves_of_the_same_step(arrays) -> None:
    factories = {label: enforcer_factory(label) for label in ("qp:gi_numba", "mpc:gi_numba")}
    built = kt.build_kernels(factories, arrays, OBS[0])
    split = kt.split_replay(built, arrays.n, repetitions=2, block_size=50)
    for label, (build, solve) in split.items():
        assert build.size == solve.size == 2 * arrays.n
        assert (build > 0).all() and (solve > 0).all()


def test_interleave_runs_every_block_of_every_label_once_per_repetition_in_rotated_order() -> None:
    calls: list[tuple[str, int, int, int]] = []
    resets: list[str] = []
    kt.interleave(7, ["a", "b", "c"], 3, 2, resets.append,
                  lambda label, start, stop, k0: calls.append((label, start, stop, k0)))
    assert resets == ["a", "b", "c"] * 2
    assert len(calls) == 2 * 3 * 3
    assert [c[0] for c in calls[:9]] == ["a", "b", "c", "b", "c", "a", "c", "a", "b"]
    assert calls[3][1:] == (3, 6, 3) and calls[-1][1:] == (6, 7, 13)


def test_the_python_pass_times_the_solver_call_inside_the_command() -> None:
    labels = ("erg", "qp", "qp:gi_numba", "mpc:gi_numba")
    records, errors = kt.python_pass(OBS[:120], {label: enforcer_factory(label) for label in labels}, block_size=40)
    assert not errors
    assert records["erg"].solve_method == "" and np.isnan(records["erg"].solve_ns).all()
    assert records["qp"].solve_method == "solve_rows"
    assert records["qp:gi_numba"].solve_method == records["mpc:gi_numba"].solve_method == "solve"
    for label in labels[1:]:
        r = records[label]
        assert np.isfinite(r.solve_ns).all()
        assert (r.solve_ns < r.total_ns).all()
    assert np.nanmedian(records["qp"].internal_us) > 0.0  # OSQP reports its own time
