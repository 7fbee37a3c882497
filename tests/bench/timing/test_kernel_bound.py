"""The kernel timing with the force-bound rows (bench/timing/kernel_loops.py): the hips and ``F_max`` pack into the
row arrays, a sequence has the bound on every observation or none, and each bound kernel (``erg``, ``erg_recover``,
``qp:gi_numba``, ``mpc:gi_numba``) equals its enforcer's ``command`` step by step on a recorded run with the bound
binding on part of the steps."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from bench.loop.run import run
from bench.scenario import load_scenario
from bench.timing import kernel_loops as kernels
from bench.timing import scaling
from bench.timing.kernel_layers import rows_description
from bench.timing.replay import subsample
from governors.erg_constants import STATUS_NAMES
from plant.exceptions import InputError
from tests.support.kernels import OBS, make_enforcer

BOUND = ["unilateral", "friction", "force_bound"]


@pytest.fixture(scope="module")
def bound_run():
    """300 observations of ``short`` recorded with the bound rows present (never binding: 1e9 N, so the hips are
    observed), then with the bound at the median of the target's largest axial force (binding on about half)."""
    sc = load_scenario("short").with_overrides({"model.constraints": BOUND, "model.force_max_N": 1e9})
    recorded = subsample(list(run(sc, make_enforcer("none"), record_observations=True).observations), 300)
    f_max = scaling.bound_force(recorded)
    return [dataclasses.replace(o, force_max_N=f_max) for o in recorded], f_max


def test_the_hips_and_the_bound_pack_into_rows(bound_run) -> None:
    obs, f_max = bound_run
    arrays = kernels.pack_observations(obs)
    assert arrays.bound and arrays.n_bound == 1
    assert arrays.stance_hips.shape == (len(obs), 2, 3) and arrays.stance_hips.flags.c_contiguous
    np.testing.assert_array_equal(arrays.stance_hips[7], obs[7].stance_hips)
    np.testing.assert_array_equal(arrays.force_max_N, f_max)
    assert "12 mixed rows" in rows_description(obs) and "force bound" in rows_description(obs)


def test_without_the_bound_the_arrays_are_the_paper_rows(arrays) -> None:
    assert not arrays.bound and arrays.n_bound == 0
    assert np.isinf(arrays.force_max_N).all() and np.isnan(arrays.stance_hips).all()
    assert rows_description(OBS).startswith("10 rows per stance pair")


def test_a_sequence_with_the_bound_on_some_observations_only_is_refused(bound_run) -> None:
    obs, _ = bound_run
    mixed = [obs[0], dataclasses.replace(obs[1], force_max_N=math.inf)]
    with pytest.raises(InputError, match="force_max_N"):
        kernels.pack_observations(mixed)


# compiling each bound loop takes 30 s to a few minutes on a fresh machine: with `pytest -m slow`, as the kernels
# without the bound (tests/bench/timing/test_kernel_loops.py)
@pytest.mark.slow
@pytest.mark.parametrize("label", ["erg", "erg_recover", "qp:gi_numba", "mpc:gi_numba"])
def test_each_bound_kernel_equals_its_enforcer_step_by_step(label, bound_run) -> None:
    obs, f_max = bound_run
    arrays = kernels.pack_observations(obs)
    kernel = kernels.kernel_for(label, make_enforcer(label), arrays, obs[0])
    reference = make_enforcer(label)
    kernel.reset()
    reference.reset(obs[0])
    n = arrays.n
    ns, code, count = (np.zeros(n, np.int64) for _ in range(3))
    busy = 0
    for i in range(n):
        kernel.run(i, i + 1, ns, code, count, i)
        cmd = reference.command(obs[i])
        a = kernel.outputs[10:13] if label == "qp:gi_numba" else kernel.a
        np.testing.assert_array_equal(a, cmd.a, err_msg=f"{label} step {i}")
        if label in ("qp:gi_numba", "mpc:gi_numba"):
            assert count[i] == cmd.iterations
            grf = kernel.outputs[0:6].reshape(2, 3) if label == "qp:gi_numba" else kernel.grf
            np.testing.assert_array_equal(grf, cmd.grf)
            assert code[i] == 0 and not cmd.fallback
        else:
            assert STATUS_NAMES[code[i]] == cmd.status
        busy += count[i] > 0
    assert (ns > 0).all()
    if label in ("erg_recover", "qp:gi_numba", "mpc:gi_numba"):
        assert busy > 0  # the rows bind: the active set / the recovery work
