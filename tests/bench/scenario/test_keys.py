"""bench/scenario/keys.py and validate.py: the declared format is consistent, and its walker checks what it declares."""

from __future__ import annotations

import re
from dataclasses import fields

import numpy as np
import pytest

from bench.scenario import keys, memory, validate
from bench.scenario.model import Scenario
from plant.exceptions import InputError, ScenarioError

KINDS = ("number", "integer", "vector", "flag", "choice", "count", "text", "name", "paragraphs")


def test_every_declared_key_is_a_key_of_its_section_and_declared_once():
    names = [key.name for key in keys.KEYS]
    assert len(names) == len(set(names))
    for key in keys.KEYS:
        section, name = key.name.split(".")
        assert name in keys.SECTIONS[section], key.name
        assert section not in keys.SECTION_CLASSES  # those sections are the plant dataclasses' to check
        assert key.kind in KINDS, key.name
        assert key.kind not in ("choice", "count") or key.allowed, key.name
        assert key.kind != "vector" or key.size > 0, key.name


def test_derived_defaults_are_none_and_follow_a_key_met_before_them():
    order = [key.name for key in keys.KEYS]
    for dotted, source in keys.DERIVED_DEFAULTS.items():
        section, name = dotted.split(".")
        assert keys.DEFAULTS[section][name] is None, dotted
        source_section = source.split(".")[0]
        if source_section not in keys.SECTION_CLASSES and dotted in order:
            assert order.index(source) < order.index(dotted), dotted
    nones = {f"{s}.{k}" for s, table in keys.DEFAULTS.items() for k, v in table.items() if v is None}
    assert nones == set(keys.DERIVED_DEFAULTS)


def test_the_declared_keys_and_the_rest_fill_every_attribute_of_a_scenario():
    filled = set(validate.scenario_fields({}, "<dict>")) | {"source", "data", "bases"}
    assert filled == {f.name for f in fields(Scenario)}
    attributes = [key.attribute for key in keys.KEYS if key.attribute]
    assert len(attributes) == len(set(attributes))


@pytest.mark.parametrize("key,value,expected", [
    (keys.Key("a.x", "number", minimum=0.0, strict=True), 0.0, "a number > 0.0"),
    (keys.Key("a.x", "number", minimum=0.0), float("nan"), "a finite number"),
    (keys.Key("a.x", "number", maximum=2.0, maximum_strict=True, range_text="below two"), 2.0, "below two"),
    (keys.Key("a.x", "integer", minimum=1), 1.5, "an integer >= 1"),
    (keys.Key("a.x", "vector", size=2), [1.0], "a list of 2 numbers"),
    (keys.Key("a.x", "vector", size=2, minimum=0.0), [1.0, -1.0], "a number >= 0.0"),
    (keys.Key("a.x", "flag"), 1, "true or false"),
    (keys.Key("a.x", "choice", allowed=("p", "q")), "r", "one of: p, q"),
    (keys.Key("a.x", "count", allowed=(4, 8)), True, "one of [4, 8]"),
    (keys.Key("a.x", "name"), "", "a non-empty string"),
    (keys.Key("a.x", "text"), 3, "a string"),
    (keys.Key("a.x", "paragraphs"), ["a", 1], "a list of strings (paragraphs)"),
])
def test_the_walker_refuses_what_a_key_does_not_allow(key, value, expected):
    with pytest.raises(ScenarioError, match=re.escape(f"expected {expected}")) as error:
        validate.checked_value("<test>", key, value)
    assert str(error.value).startswith("<test>: a.x")


def test_the_walker_returns_the_value_in_its_type():
    assert validate.checked_value("<t>", keys.Key("a.x", "number", maximum=1e-2), 1e-2) == 1e-2
    vector = validate.checked_value("<t>", keys.Key("a.x", "vector", size=2), [1, 2])
    assert vector.dtype == np.float64 and not vector.flags.writeable
    assert validate.checked_value("<t>", keys.Key("a.x", "paragraphs"), ["p"]) == ("p",)
    assert validate.checked_value("<t>", keys.Key("a.x", "count", allowed=(4, 8)), 8) == 8
    with pytest.raises(InputError, match="Key.kind"):
        validate.checked_value("<t>", keys.Key("a.x", "colour"), 1)


def test_a_run_whose_log_does_not_fit_in_memory_is_refused_naming_the_largest_that_fits(monkeypatch):
    monkeypatch.setattr(memory, "available_memory_bytes", lambda: 100 * memory.LOG_BYTES_PER_ROW)
    memory.check_log_fits("<t>", 3, stand_time_s=0.2, step_time_s=0.25, control_dt_s=0.01)  # 20 + 75 rows fit
    with pytest.raises(ScenarioError, match=r"run\.n_steps = 4 .* an integer from 1 to 3 on this machine"):
        memory.check_log_fits("<t>", 4, stand_time_s=0.2, step_time_s=0.25, control_dt_s=0.01)
