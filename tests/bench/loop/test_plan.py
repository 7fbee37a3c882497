"""Setting a run up (bench.loop.plan): the control rows, the packed run context, and a plan ready to loop."""

from __future__ import annotations

import math

import numpy as np

from bench.loop.buffers import CONTEXT, NOISE_SIZE, X_NOISE, X_NOISY
from bench.loop.plan import RowPlan, pack_context, plan_run
from bench.loop.seam import initial_state
from bench.scenario import load_scenario
from plant.hrom import HROM
from plant.state import I_POS


def test_the_rows_stand_then_walk_whole_phases():
    sc = load_scenario("short")
    rows = RowPlan.of(sc)
    dt = sc.control_dt_s
    assert rows.n_rows == round(sc.duration_s / dt) == len(rows.phases)
    assert (rows.stand_rows, rows.rows_per_phase) == (round(sc.gait.stand_time_s / dt), round(sc.gait.step_time_s / dt))
    assert set(rows.phases[:rows.stand_rows]) == {-1}
    walking = np.array(rows.phases[rows.stand_rows:])
    np.testing.assert_array_equal(walking, np.arange(walking.size) // rows.rows_per_phase)
    assert walking[-1] == sc.n_steps - 1 and all(type(p) is int for p in rows.phases)


def test_the_context_holds_the_runs_constants_then_the_noise():
    sc = load_scenario("short")
    rows = RowPlan.of(sc)
    ctx = pack_context(sc, np.array([0.1, 0.2, 0.3]), rows, None)
    assert ctx.size == CONTEXT.size and ctx[X_NOISY] == 0.0

    def field(name):
        return ctx[CONTEXT.slice(name)]

    assert field("p_ref0_m").tolist() == [0.1, 0.2, 0.3]
    assert field("max_tilt_rad")[0] == math.radians(sc.max_tilt_deg)
    assert (field("n_rows")[0], field("stand_rows")[0], field("rows_per_phase")[0]) == (
        rows.n_rows, rows.stand_rows, rows.rows_per_phase)
    assert not (field("rk4_work").any() or field("sensed").any() or field("u_leg").any())  # scratch, zero
    noisy = load_scenario("noisy")
    noise = noisy.sensing.draw(RowPlan.of(noisy).n_rows)
    packed = pack_context(noisy, np.zeros(3), RowPlan.of(noisy), noise)
    assert packed[X_NOISY] == 1.0 and packed.size == CONTEXT.size + noise.size
    np.testing.assert_array_equal(packed[X_NOISE + NOISE_SIZE:X_NOISE + 2 * NOISE_SIZE], noise[1])


def test_a_plan_starts_standing_at_the_initial_state():
    sc = load_scenario("short").with_overrides({"initial.com_offset_m": [0.0, 0.02, 0.0]})
    plan = plan_run(sc)
    np.testing.assert_array_equal(plan.plant.x, initial_state(HROM(sc.husky, sc.ground, backend="fast"), sc))
    expected_pairs = [p if p < 0 else p % 2 for p in plan.rows.phases]
    assert plan.buffers.stance_pair.tolist() == expected_pairs
    # the reference starts at the undisplaced standing CoM, so the controller starts with the offset as its error
    assert plan.x_stand[1] == plan.plant.x[I_POS + 1] - 0.02 and plan.x_stand[2] == sc.target_height_m
    assert plan.ctx[CONTEXT.slice("p_ref0_m")][1] == plan.plant.x[I_POS + 1] - 0.02
    assert plan.cs.any()  # the standing phase is started
    assert plan.K.shape == (3, 6) and plan.faces.shape == (4, 2)
