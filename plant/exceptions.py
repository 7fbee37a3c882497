"""The project's exception hierarchy (shared by plant, governors and bench).

Every error the project raises on purpose derives from :class:`GrfbenchError`.
Errors caused by bad input also derive from :class:`ValueError`, so callers
that only know the standard library can still catch them. Each exception
carries the offending data in its message (field, value, what is allowed),
in the manner of pink's ``exceptions.py``.
"""

from __future__ import annotations

from typing import Any


class GrfbenchError(Exception):
    """Base class of every error raised on purpose by grfbench."""


class InputError(GrfbenchError, ValueError):
    """A value given by the caller is not allowed.

    Parameters
    ----------
    field : str
        Name of the offending field, argument or key (e.g. ``"HuskyParams.mass"``).
    value : Any
        The value that was given.
    allowed : str
        Human-readable description of what is allowed (e.g. ``"a finite number > 0 kg"``).
    """

    def __init__(self, field: str, value: Any, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {_short_repr(value)} is not allowed: expected {allowed}")


class ShapeError(InputError):
    """An array argument has the wrong shape."""

    def __init__(self, field: str, shape: tuple[int, ...], expected: tuple[int, ...] | str) -> None:
        super().__init__(field, f"<array of shape {tuple(shape)}>", f"an array of shape {expected}")


class UnknownNameError(InputError):
    """A name (enforcer, solver, scenario, key) is not one of the registered names."""

    def __init__(self, field: str, value: str, available: list[str] | tuple[str, ...]) -> None:
        listed = ", ".join(sorted(available)) if available else "(none available on this machine)"
        super().__init__(field, value, f"one of: {listed}")
        self.available = list(available)


class ScenarioError(InputError):
    """A scenario file has an unknown key or a bad value.

    The message names the file and the key.
    """

    def __init__(self, path: str, key: str, value: Any, allowed: str) -> None:
        super().__init__(f"{path}: {key}", value, allowed)
        self.path = path
        self.key = key


class EnforcerOutputError(InputError):
    """An enforcer's ``command(obs)`` returned something the closed loop cannot apply or log.

    The message names the enforcer and the field (``enforcer 'mine': command().a``), the value and what is
    allowed.

    Parameters
    ----------
    enforcer : str
        The enforcer's label (its ``name``).
    field : str
        What was wrong: ``""`` (the returned object itself) or a :class:`governors.base.Command` field (``"a"``).
    value : Any
        The value returned (an array as ``<array of shape ...>``).
    allowed : str
        What is allowed.
    """

    def __init__(self, enforcer: str, field: str, value: Any, allowed: str) -> None:
        super().__init__(f"enforcer {enforcer!r}: command(){'.' + field if field else ''}", value, allowed)
        self.enforcer = enforcer


class SingularSupportError(GrfbenchError, ValueError):
    """The TIP support is degenerate (e.g. the two stance feet coincide)."""


class SolverError(GrfbenchError):
    """A numerical solver failed; inside a run this is caught, logged and falls back."""


def _short_repr(value: Any, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
