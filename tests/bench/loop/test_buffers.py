"""The closed loop's flat buffers (bench.loop.buffers): layouts sized from the schema and the plant, and the log
buffers that record a command into a row."""

from __future__ import annotations

import numpy as np

from bench.analysis import schema
from bench.loop import buffers as B
from governors.base import Command
from plant import integrate_fast, params_fast
from plant.state import STATE_SIZE


def test_the_log_row_is_sized_from_the_schema():
    for name in B.LOG_ROW.names:
        if name in schema.GROUPS:
            assert B.LOG_ROW.field_size(name) == len(schema.group_columns(name))
    assert B.LOG_ROW.field_size("stance_feet") == 6 and "stance_feet" not in schema.GROUPS
    assert B.N_LOGF == B.LOG_ROW.size == sum(B.LOG_ROW.field_size(n) for n in B.LOG_ROW.names)
    assert (B.L_P, B.L_SLID) == (B.LOG_ROW.offset("p"), B.LOG_ROW.offset("slid"))


def test_the_observation_buffer_and_the_context():
    # x_p, x_r, stance feet; per phase a time and two feet; x_r_rate and the friction coefficient; the stance hips;
    # R_B (the workspace rows)
    assert B.N_OBS == 18 + 7 * B.N_SCHEDULE + 6 + 1 + 6 + 9
    assert B.O_ROT == B.O_HIPS + 6 and B.LOG_ROW.field_size("body_rotation") == 9
    ctx = B.CONTEXT
    assert ctx.field_size("rk4_work") == integrate_fast.WORK_ROWS * STATE_SIZE
    assert ctx.end("sensed") == ctx.size == B.X_NOISE  # the sensor noise table follows the context
    assert (B.X_BODY_END - B.X_BODY, B.X_GROUND_END - B.X_GROUND) == (params_fast.BODY_SIZE, params_fast.GROUND_SIZE)


def test_log_buffers_start_at_their_fill_values():
    logs = B.LogBuffers.allocate(5)
    assert logs.n_rows == 5 and logs.rows.shape == (5, B.N_LOGF) and np.isnan(logs.rows).all()
    assert np.isnan(logs.a).all() and np.isnan(logs.x_w).all() and np.isnan(logs.grf_pred).all()
    assert (logs.stance_pair == -1).all() and logs.stance_pair.dtype == np.int8
    assert (logs.compute_ns == 0).all() and logs.compute_ns.dtype == np.int64
    assert logs.solver_status == ["ok"] * 5 and (logs.solver_iterations == 0).all()
    assert np.isnan(logs.solver_time_us).all() and not logs.fallback.any()


def test_a_command_is_recorded_into_its_row_only():
    logs = B.LogBuffers.allocate(3)
    grf = np.arange(6.0).reshape(2, 3)
    logs.record_command(1, Command(a=np.zeros(3), x_w=np.ones(6), grf=grf, status="max_iter", iterations=7,
                                   solver_time_us=2.5, fallback=True))
    logs.record_command(2, Command(a=np.zeros(3)))  # no applied reference, no prediction
    np.testing.assert_array_equal(logs.x_w[1], np.ones(6))
    np.testing.assert_array_equal(logs.grf_pred[1], grf.ravel())
    assert np.isnan(logs.x_w[[0, 2]]).all() and np.isnan(logs.grf_pred[[0, 2]]).all()
    assert logs.solver_status == ["ok", "max_iter", "ok"]
    assert logs.solver_iterations.tolist() == [0, 7, 0] and logs.fallback.tolist() == [False, True, False]
    assert np.isnan(logs.solver_time_us[[0, 2]]).all() and logs.solver_time_us[1] == 2.5
    assert np.isnan(logs.a).all()  # the acceleration and the timing are the loop's to log
