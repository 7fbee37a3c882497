"""What the loop accepts from an enforcer it did not build: every :class:`governors.base.Command` checked.

The built-in enforcers (the classes of :mod:`governors`) are held to the command contract by their own tests
(tests/contracts/test_enforcer_contract.py, test_hostile_inputs.py): the loop takes their commands unchecked, so
their hot path costs nothing more. Any other object with ``reset(obs)`` and ``command(obs)`` (``bench.run(scenario,
my_enforcer)``) gets a :class:`CommandCheck` (:func:`command_check`), which the loop calls on every command after
the timed call:

* a command the loop cannot apply or log (not a ``Command``; ``a`` not 3 real numbers; ``x_w``, ``grf`` of another
  shape; ``status``, ``iterations``, ``solver_time_us``, ``fallback`` of another type) raises
  :class:`~plant.exceptions.EnforcerOutputError` naming the enforcer, the field and what is allowed;
* a non-finite ``a`` is the enforcer's fault, not the robot's: like a built-in enforcer's failed solve
  (:mod:`governors.fallback`) it is replaced by the first that applies of the last good command of the run, the
  unconstrained PD ``K (x_r - x_p)`` and zero acceleration, flagged ``fallback`` with the status
  ``"non_finite_command; fallback: <which>"``, so that the summary counts it in ``fallbacks`` and the run does not
  end as a fall ("non-finite state").
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from governors.base import Command, Observation
from governors.fallback import fallback_acceleration, fallback_status
from plant.exceptions import EnforcerOutputError

NON_FINITE_COMMAND = "non_finite_command"
"""The status (before ``"; fallback: ..."``) of a command whose acceleration had a NaN or an infinity."""

BUILT_IN_PACKAGE = "governors"
"""The package whose enforcer classes the loop trusts (their tests check every command they return)."""

MAX_ITERATIONS = int(np.iinfo(np.int32).max)
"""Largest ``Command.iterations`` the log holds (its ``solver_iterations`` column is int32)."""

_SHAPES = {"x_w": ((6,), "[m, m/s]"), "grf": ((2, 3), "[N]")}
"""The optional array fields of a command: their shape and unit."""


def command_check(enforcer: object, label: str) -> CommandCheck | None:
    """None for a built-in enforcer (an instance of a class of :data:`BUILT_IN_PACKAGE`), else the
    :class:`CommandCheck` of ``enforcer`` labelled ``label``."""
    if type(enforcer).__module__.split(".")[0] == BUILT_IN_PACKAGE:
        return None
    return CommandCheck(label)


class CommandCheck:
    """Checks one run's commands from an enforcer the loop did not build (the module's rules).

    Parameters
    ----------
    label : str
        The enforcer's label, for the messages.
    """

    def __init__(self, label: str) -> None:
        self.label = label
        self.last_good_a: np.ndarray | None = None

    def __call__(self, cmd: Any, obs: Observation) -> Command:
        """``cmd`` if it is a valid command with a finite acceleration (``a`` as a float64 array of shape (3,)),
        else its fallback (a non-finite ``a``).

        Raises
        ------
        EnforcerOutputError
            If ``cmd`` is not a :class:`~governors.base.Command` the loop can apply and log.
        """
        if not isinstance(cmd, Command):
            raise EnforcerOutputError(self.label, "", _shown(cmd), "a governors.base.Command")
        a = self._acceleration(cmd.a)
        self._check_fields(cmd)
        if math.isfinite(a[0] + a[1] + a[2]):
            self.last_good_a = a.copy()  # the enforcer may reuse its array
            return cmd if a is cmd.a else _replace_a(cmd, a, cmd.status, cmd.fallback)
        a, why = fallback_acceleration(obs, True, self.last_good_a)
        return _replace_a(cmd, a, fallback_status(NON_FINITE_COMMAND, why), True)

    def _acceleration(self, a: Any) -> np.ndarray:
        """``Command.a`` as a float64 array of shape (3,) (``a`` itself if it is one)."""
        if type(a) is np.ndarray and a.dtype == np.float64 and a.shape == (3,):
            return a
        array = _real_array(a)
        if array is None:
            raise EnforcerOutputError(self.label, "a", _shown(a), "3 real numbers, an array of shape (3,) [m/s^2]")
        if array.shape != (3,):
            raise EnforcerOutputError(self.label, "a", _shown(a), "an array of shape (3,) [m/s^2]")
        return array.astype(np.float64)

    def _check_fields(self, cmd: Command) -> None:
        """The fields but ``a``: the optional arrays' shapes, and the scalars' types and ranges."""
        for field, (shape, unit) in _SHAPES.items():
            value = getattr(cmd, field)
            if value is not None:
                array = _real_array(value)
                if array is None or array.shape != shape:
                    raise EnforcerOutputError(self.label, field, _shown(value),
                                              f"None or real numbers, an array of shape {shape} {unit}")
        if not isinstance(cmd.status, str):
            raise EnforcerOutputError(self.label, "status", cmd.status, "a string (\"ok\" or the solver's status)")
        its = cmd.iterations
        if (isinstance(its, (bool, np.bool_)) or not isinstance(its, (int, np.integer))
                or not 0 <= its <= MAX_ITERATIONS):
            raise EnforcerOutputError(self.label, "iterations", its, f"an integer in [0, {MAX_ITERATIONS}]")
        us = cmd.solver_time_us
        if (isinstance(us, (bool, np.bool_)) or not isinstance(us, (int, float, np.integer, np.floating))
                or not (math.isnan(us) or 0.0 <= us < math.inf)):
            raise EnforcerOutputError(self.label, "solver_time_us", us, "a time >= 0 [us], or NaN (not reported)")
        if not isinstance(cmd.fallback, (bool, np.bool_)):
            raise EnforcerOutputError(self.label, "fallback", cmd.fallback, "true or false")


def _real_array(value: Any) -> np.ndarray | None:
    """``value`` as an array of real numbers (integers or floats, not booleans), or None if it is not one."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        return None
    return array if array.dtype.kind in "iuf" else None


def _shown(value: Any) -> Any:
    """``value`` as a message shows it: an array by its shape (as :class:`~plant.exceptions.ShapeError` does)."""
    return f"<array of shape {value.shape}>" if isinstance(value, np.ndarray) else value


def _replace_a(cmd: Command, a: np.ndarray, status: str, fallback: bool) -> Command:
    """``cmd`` with the acceleration ``a``, ``status`` and ``fallback``."""
    return Command(a=a, x_w=cmd.x_w, grf=cmd.grf, status=status, iterations=cmd.iterations,
                   solver_time_us=cmd.solver_time_us, fallback=fallback)
