"""The enforcer a run is given (bench.loop.enforcers.resolve_enforcer): a label is built, an instance passed through.
(The labels' grammar, options and defaults: tests/bench/cli/test_cli.py.)"""

from __future__ import annotations

import pytest

import governors
from bench.loop.enforcers import default_enforcers, parse_enforcers, resolve_enforcer
from governors.none import NoEnforcer
from plant.exceptions import InputError, UnknownNameError
from tests.support.plugin_enforcers import PassThrough, install_fake_plugins

PASS_THROUGH = "tests.support.plugin_enforcers:PassThrough"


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


def test_every_name_is_checked_before_any_enforcer_is_built(monkeypatch):
    """``erg,magic`` fails on ``magic`` without building (and on a cold cache compiling) the ERG first."""

    def must_not_build(name, **options):
        raise AssertionError(f"built {name!r} before every name was checked")

    monkeypatch.setattr(governors, "make", must_not_build)
    for text in ("none,magic", "erg,qp:nosolver", "none,none"):
        with pytest.raises(InputError):
            parse_enforcers(text)
    with pytest.raises(InputError, match="--option"):
        parse_enforcers("none", ["erg.alpha_r=1"])


def test_a_plugin_and_a_module_class_label_are_parsed_like_built_in_names(monkeypatch):
    install_fake_plugins(monkeypatch, {"passthrough": PASS_THROUGH})
    specs = parse_enforcers(f"none,passthrough,{PASS_THROUGH}")
    assert [(s.label, s.name) for s in specs] == [("none", "none"), ("passthrough", "passthrough"),
                                                  (PASS_THROUGH, PASS_THROUGH)]
    assert all(isinstance(s.make(), NoEnforcer) for s in specs) and isinstance(specs[2].make(), PassThrough)
    enforcer, label = resolve_enforcer(PASS_THROUGH)
    assert label == PASS_THROUGH and isinstance(enforcer, PassThrough)
    assert "passthrough" not in default_enforcers()  # installing a plugin does not change the default comparison
