"""The enforcer a run is given (bench.loop.enforcers.resolve_enforcer): a label is built, an instance passed through.
(The labels' grammar, options and defaults: tests/bench/cli/test_cli.py.)"""

from __future__ import annotations

import pytest

from bench.loop.enforcers import resolve_enforcer
from governors.none import NoEnforcer
from plant.exceptions import InputError, UnknownNameError


def test_a_label_is_built_and_labelled_as_given():
    enforcer, label = resolve_enforcer("qp:gi_numba")
    assert label == "qp:gi_numba" and enforcer.name == "qp"
    enforcer, label = resolve_enforcer("none", {})
    assert label == "none" and isinstance(enforcer, NoEnforcer)
    with pytest.raises(UnknownNameError):
        resolve_enforcer("no-such-enforcer")


def test_an_instance_is_passed_through_without_options():
    mine = NoEnforcer()
    assert resolve_enforcer(mine) == (mine, "none")
    unnamed = type("Stub", (), {"reset": lambda self, obs: None, "command": lambda self, obs: None})()
    assert resolve_enforcer(unnamed)[1] == "Stub"
    with pytest.raises(InputError, match="enforcer_options"):
        resolve_enforcer(mine, {"eps": 1.0})
    with pytest.raises(InputError, match="reset"):
        resolve_enforcer(object())
