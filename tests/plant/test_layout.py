"""plant/layout.py and the harness's flat buffers: offsets derived from one declaration each."""

from __future__ import annotations

import numpy as np
import pytest

from bench.analysis import schema
from bench.loop import run as harness
from plant import integrate_fast, params_fast
from plant.exceptions import InputError, ShapeError
from plant.layout import Layout
from plant.state import STATE_SIZE


def test_offsets_follow_the_sizes_in_order():
    layout = Layout([("a", 1), ("b", 3), ("c", 2)])
    assert layout.names == ("a", "b", "c")
    assert [layout.offset(n) for n in layout.names] == [0, 1, 4]
    assert layout.size == 6 and layout.end("b") == 4 and layout.slice("c") == slice(4, 6)
    packed = layout.pack({"b": [1.0, 2.0, 3.0], "c": np.array([[4.0, 5.0]])})
    assert packed.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]


@pytest.mark.parametrize("fields", [[("a", 1), ("a", 2)], [("a", 0)], [("a", 1.5)], [("a", True)]])
def test_bad_declarations_are_refused(fields):
    with pytest.raises(InputError, match="Layout field"):
        Layout(fields)


def test_pack_refuses_unknown_fields_and_wrong_sizes():
    layout = Layout([("a", 2)])
    with pytest.raises(InputError, match="one of: a"):
        layout.pack({"b": 1.0})
    with pytest.raises(ShapeError, match="'a'"):
        layout.pack({"a": [1.0, 2.0, 3.0]})


def test_the_log_row_is_sized_from_the_schema():
    for name in harness.LOG_ROW.names:
        if name in schema.GROUPS:
            assert harness.LOG_ROW.field_size(name) == len(schema.group_columns(name))
    assert harness.LOG_ROW.field_size("stance_feet") == 6 and "stance_feet" not in schema.GROUPS
    assert harness.N_LOGF == harness.LOG_ROW.size == sum(harness.LOG_ROW.field_size(n) for n in harness.LOG_ROW.names)
    assert (harness.L_P, harness.L_SLID) == (harness.LOG_ROW.offset("p"), harness.LOG_ROW.offset("slid"))


def test_the_observation_buffer_and_the_context():
    # x_p, x_r, stance feet; per phase a time and two feet; x_r_rate and the friction coefficient
    assert harness.N_OBS == 18 + 7 * harness.N_SCHEDULE + 6 + 1
    ctx = harness.CONTEXT
    assert ctx.field_size("rk4_work") == integrate_fast.WORK_ROWS * STATE_SIZE
    assert ctx.end("sensed") == ctx.size == harness.X_NOISE  # the sensor noise table follows the context
    assert harness.X_BODY_END - harness.X_BODY == params_fast.BODY_SIZE
    assert harness.X_GROUND_END - harness.X_GROUND == params_fast.GROUND_SIZE


def test_schema_groups_cover_every_column_once():
    names = [n for group in schema.GROUPS.values() for n in group]
    assert sorted(names) == sorted(schema.COLUMN_NAMES) and len(names) == len(set(names))
    assert schema.group_columns("p") == ("p_x", "p_y", "p_z") and schema.group_size("grf") == 12
    with pytest.raises(InputError, match="log column group"):
        schema.group_columns("nope")
