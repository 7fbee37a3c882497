"""The seam's compiled building blocks (bench.loop.kernels_fast): what the run context says about a row, and the
gait's phase switch at the phase boundaries only. (The observation and the log row: tests/bench/loop/test_run.py.)"""

from __future__ import annotations

import numpy as np

from bench.loop import kernels_fast as K
from bench.loop.buffers import NOISE_SIZE
from bench.loop.plan import RowPlan, pack_context
from bench.loop.seam import initial_state
from bench.scenario import load_scenario
from plant import gait_fast as gf
from plant.hrom import HROM
from plant.state import POSITION, TROT_PAIRS


def test_phase_stance_legs_and_noise_of_a_row():
    sc = load_scenario("noisy")
    rows = RowPlan.of(sc)
    noise = sc.sensing.draw(rows.n_rows)
    ctx = pack_context(sc, np.zeros(3), rows, noise)
    assert [K.phase_of(row, ctx) for row in range(rows.n_rows)] == list(rows.phases)
    assert [K.stance_legs(p) for p in range(4)] == [tuple(TROT_PAIRS[p % 2]) for p in range(4)]
    np.testing.assert_array_equal(K.noise_of(7, ctx), noise[7])
    quiet = pack_context(sc, np.zeros(3), rows, None)
    assert K.noise_of(7, quiet).shape == (NOISE_SIZE,)  # a stand-in, never read


def test_the_phase_switches_at_the_phase_boundaries_only():
    sc = load_scenario("short")
    rows = RowPlan.of(sc)
    x = initial_state(HROM(sc.husky, sc.ground, backend="fast"), sc)
    ctx = pack_context(sc, x[POSITION], rows, None)
    cs = np.zeros(gf.N_CS)
    boundaries = {rows.stand_rows + k * rows.rows_per_phase for k in range(sc.n_steps)}
    for row in sorted(boundaries | {0, rows.stand_rows - 1, rows.stand_rows + 1, rows.n_rows, rows.n_rows + 5}):
        switched = cs.copy()
        K.start_phase_if_due(x.copy(), switched, row, ctx)
        assert (not np.array_equal(switched, cs)) == (row in boundaries), row
    first = cs.copy()
    K.start_phase_if_due(x.copy(), first, rows.stand_rows, ctx)
    np.testing.assert_array_equal(first[gf.C_VREF:gf.C_VREF + 3], [sc.speed_mps, 0.0, 0.0])  # the target's velocity
