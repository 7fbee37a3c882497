"""The scenario's events as actions at their control rows (bench.loop.actions): overlapping pushes add up, payloads
accumulate, rows past the run are dropped, and an action changes the plant's packed body and its row's log."""

from __future__ import annotations

import numpy as np
import pytest

from bench.loop.actions import EventActions, SetMass, SetPush, event_actions
from bench.loop.buffers import CONTEXT, L_MASS, L_PUSH, N_LOGF, X_BODY
from bench.scenario import Scenario
from plant import params_fast


def _short(events) -> Scenario:
    return Scenario.from_dict({"scenario": {"base": "short", "name": "actions_test"}, "events": events}, source="<t>")


def _rows(sc: Scenario) -> int:
    return round(sc.duration_s / sc.control_dt_s)


def test_overlapping_pushes_set_their_sum_where_it_changes():
    sc = _short([{"type": "push", "t_s": 0.5, "force_N": [0.0, 10.0, 0.0], "duration_s": 0.2},
                 {"type": "push", "t_s": 0.6, "force_N": [5.0, 0.0, 0.0], "duration_s": 0.2}])
    actions = event_actions(sc, _rows(sc))
    dt = sc.control_dt_s
    edges = [round(t / dt) for t in (0.5, 0.6, 0.7, 0.8)]
    assert sorted(actions.by_row) == edges and actions.first_row == edges[0]
    forces = [actions.by_row[row][0].force_N.tolist() for row in edges]
    assert forces == [[0.0, 10.0, 0.0], [5.0, 10.0, 0.0], [5.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    assert all(len(actions.by_row[row]) == 1 and isinstance(actions.by_row[row][0], SetPush) for row in edges)


def test_payloads_accumulate_and_rows_past_the_run_are_dropped():
    sc = _short([{"type": "payload", "t_s": 0.5, "mass_kg": 1.0}, {"type": "payload", "t_s": 0.9, "mass_kg": 0.5}])
    n = _rows(sc)
    actions = event_actions(sc, n)
    masses = [actions.by_row[row][0] for row in sorted(actions.by_row)]
    assert all(isinstance(m, SetMass) for m in masses)
    assert [m.mass_kg for m in masses] == pytest.approx([sc.husky.mass + 1.0, sc.husky.mass + 1.5])
    cut = event_actions(sc, round(0.9 / sc.control_dt_s))  # the second payload starts at the first row past the end
    assert len(cut.by_row) == 1
    assert event_actions(_short([]), n) == EventActions({}) and EventActions({}).first_row == -1


def test_apply_acts_on_the_body_and_the_row_and_says_the_next_row():
    sc = _short([{"type": "push", "t_s": 0.5, "force_N": [0.0, 10.0, 0.0], "duration_s": 0.1},
                 {"type": "payload", "t_s": 0.5, "mass_kg": 1.0}])
    actions = event_actions(sc, _rows(sc))
    start, end = sorted(actions.by_row)
    assert [type(a) for a in actions.by_row[start]] == [SetPush, SetMass]  # pushes first, then payloads
    body, ground = params_fast.pack_params(sc.husky, sc.ground)
    ctx = CONTEXT.pack({"body": body, "ground": ground})
    logf = np.zeros((_rows(sc), N_LOGF))
    assert actions.apply(start, ctx, logf) == end
    pushed = ctx[X_BODY:X_BODY + len(body)]
    np.testing.assert_array_equal(pushed[params_fast.B_FORCE:params_fast.B_FORCE + 3], [0.0, 10.0, 0.0])
    assert pushed[params_fast.B_MASS] == sc.husky.mass + 1.0
    np.testing.assert_array_equal(logf[start, L_PUSH:L_PUSH + 3], [0.0, 10.0, 0.0])
    assert logf[start, L_MASS] == sc.husky.mass + 1.0 and not logf[start - 1].any()
    assert actions.apply(end, ctx, logf) == -1
    np.testing.assert_array_equal(ctx[X_BODY + params_fast.B_FORCE:X_BODY + params_fast.B_FORCE + 3], 0.0)
