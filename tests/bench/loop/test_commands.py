"""The loop's check of a command from an enforcer it did not build (bench/loop/commands.py)."""

from __future__ import annotations

import numpy as np
import pytest

import governors
from bench.loop.commands import MAX_ITERATIONS, NON_FINITE_COMMAND, CommandCheck, command_check
from bench.timing.replay import synthetic_observations
from governors.base import Command
from governors.fallback import LAST_GOOD, UNCONSTRAINED_PD
from plant.exceptions import EnforcerOutputError, InputError


class Mine:
    name = "mine"

    def reset(self, obs):
        pass

    def command(self, obs):
        return Command(a=np.zeros(3))


@pytest.fixture(scope="module")
def obs():
    return synthetic_observations(1, dt_s=1e-3, mu_s=0.5, seed=1)[0]


def test_built_in_enforcers_are_taken_unchecked_any_other_is_checked():
    for name in ("none", "erg"):
        assert command_check(governors.make(name), name) is None
    assert isinstance(command_check(Mine(), "mine"), CommandCheck)


def test_a_valid_command_passes_unchanged_and_a_list_becomes_an_array(obs):
    check = CommandCheck("mine")
    cmd = Command(a=np.array([1.0, 2.0, 3.0]), grf=np.zeros((2, 3)), iterations=np.int64(4))
    assert check(cmd, obs) is cmd
    listed = check(Command(a=[1, 2, 3], status="solved"), obs)
    assert listed.a.dtype == np.float64 and listed.a.tolist() == [1.0, 2.0, 3.0] and listed.status == "solved"


def test_a_non_finite_acceleration_falls_back_to_the_last_good_one_then_flags_it(obs):
    check = CommandCheck("mine")
    first = check(Command(a=np.array([np.inf, 0.0, 0.0])), obs)
    assert first.fallback and first.status == f"{NON_FINITE_COMMAND}; fallback: {UNCONSTRAINED_PD}"
    np.testing.assert_allclose(first.a, obs.K @ (obs.x_r - obs.x_p))
    good = np.array([0.1, 0.2, 0.3])
    check(Command(a=good), obs)
    good[:] = 9.0  # the enforcer reusing its array does not change the last good command
    later = check(Command(a=np.array([0.0, np.nan, 0.0]), iterations=2), obs)
    assert later.status == f"{NON_FINITE_COMMAND}; fallback: {LAST_GOOD}" and later.iterations == 2
    assert later.a.tolist() == [0.1, 0.2, 0.3]


@pytest.mark.parametrize("changes, field", [
    ({"a": np.zeros(3, dtype=bool)}, "a"), ({"a": np.zeros(3, dtype=complex)}, "a"), ({"a": 1.0}, "a"),
    ({"iterations": True}, "iterations"), ({"iterations": -1}, "iterations"),
    ({"iterations": MAX_ITERATIONS + 1}, "iterations"), ({"solver_time_us": -1.0}, "solver_time_us"),
    ({"grf": np.zeros(6)}, "grf"), ({"x_w": [[0.0] * 6]}, "x_w"),
])
def test_a_field_the_log_cannot_hold_is_refused_naming_it(obs, changes, field):
    with pytest.raises(EnforcerOutputError) as info:
        CommandCheck("mine")(Command(**{"a": np.zeros(3), **changes}), obs)
    assert isinstance(info.value, InputError) and info.value.enforcer == "mine"
    assert str(info.value).startswith(f"enforcer 'mine': command().{field} = ")
