"""plant/layout.py: offsets derived from one declaration (the closed loop's buffers: tests/bench/loop/test_buffers.py)."""

from __future__ import annotations

import numpy as np
import pytest

from bench.analysis import schema
from plant.exceptions import InputError, ShapeError
from plant.layout import Layout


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


def test_schema_groups_cover_every_column_once():
    names = [n for group in schema.GROUPS.values() for n in group]
    assert sorted(names) == sorted(schema.COLUMN_NAMES) and len(names) == len(set(names))
    assert schema.group_columns("p") == ("p_x", "p_y", "p_z") and schema.group_size("grf") == 12
    with pytest.raises(InputError, match="log column group"):
        schema.group_columns("nope")
