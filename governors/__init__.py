"""Registry of the constraint enforcers: :func:`available`, :func:`make`, :func:`solvers`.

Registered names (docs/design.md section 5):

* ``none``        -- :class:`governors.none.NoEnforcer`, no enforcement (baseline);
* ``erg``         -- :class:`governors.erg.ErgEnforcer`, the paper's Algorithm 1, literal;
* ``erg_recover`` -- :class:`governors.erg.ErgRecoverEnforcer`, Algorithm 1 + closed-form feasibility restoration;
* ``qp``          -- ``governors.qp.QpEnforcer``, force-distribution QP (OSQP by default);
* ``mpc``         -- ``governors.mpc.MpcEnforcer``, CasADi MPC on the TIP point-mass model.

Modules are imported lazily and guardedly: a module that is missing, fails to import (e.g. its
solver package is not installed) or whose ``available_solvers()`` is empty is simply not
available on this machine; :func:`unavailable` says why.

>>> import governors
>>> "erg" in governors.available()
True
>>> enforcer = governors.make("erg", alpha_r=50.0)
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

from plant.exceptions import UnknownNameError

_REGISTRY: dict[str, tuple[str, str]] = {
    "none": ("governors.none", "NoEnforcer"),
    "erg": ("governors.erg", "ErgEnforcer"),
    "erg_recover": ("governors.erg", "ErgRecoverEnforcer"),
    "qp": ("governors.qp", "QpEnforcer"),
    "mpc": ("governors.mpc", "MpcEnforcer"),
}
"""name -> (module, class). Order is the order of :func:`available`."""

__all__ = ["available", "unavailable", "registered", "make", "solvers", "options", "enforcer_class"]


def registered() -> list[str]:
    """Every registered enforcer name, whether or not it can be built here."""
    return list(_REGISTRY)


def _load(name: str) -> tuple[type | None, Any, str]:
    """``(class, module, reason)``; ``class`` is ``None`` (with the reason) when it cannot be built."""
    module_name, class_name = _REGISTRY[name]
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # missing module, missing solver package, or a broken file
        return None, None, f"cannot import {module_name}: {type(exc).__name__}: {exc}"
    cls = getattr(module, class_name, None)
    if cls is None:
        return None, module, f"{module_name} has no class {class_name}"
    lister = getattr(module, "available_solvers", None)
    if lister is not None:
        try:
            names = list(lister())
        except Exception as exc:
            return None, module, f"{module_name}.available_solvers() failed: {type(exc).__name__}: {exc}"
        if not names:
            return None, module, f"{module_name}.available_solvers() lists no solver on this machine"
    return cls, module, ""


def available() -> list[str]:
    """Names of the enforcers that can be built on this machine (registry order)."""
    return [name for name in _REGISTRY if _load(name)[0] is not None]


def unavailable() -> dict[str, str]:
    """Registered names that cannot be built here, each with the reason."""
    out = {}
    for name in _REGISTRY:
        cls, _, reason = _load(name)
        if cls is None:
            out[name] = reason
    return out


def _check_name(name: Any) -> str:
    if not isinstance(name, str) or name not in _REGISTRY:
        raise UnknownNameError("enforcer", name, available())
    return name


def enforcer_class(name: str) -> type:
    """The class registered under ``name``.

    Raises
    ------
    UnknownNameError
        If ``name`` is not registered, or cannot be built here (the message lists the available names
        and, for a registered one, why it is unavailable).
    """
    _check_name(name)
    cls, _, reason = _load(name)
    if cls is None:
        raise UnknownNameError(f"enforcer (registered, but here {reason})", name, available())
    return cls


def options(name: str) -> dict[str, Any]:
    """Keyword-only options of enforcer ``name`` with their defaults (from its ``__init__`` signature)."""
    cls = enforcer_class(name)
    return _keyword_options(cls)


def _keyword_options(cls: type) -> dict[str, Any]:
    if cls.__init__ is object.__init__:
        return {}
    params = inspect.signature(cls.__init__).parameters.values()
    return {p.name: p.default for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY}


def _accepts_any_keyword(cls: type) -> bool:
    if cls.__init__ is object.__init__:
        return False
    return any(p.kind is inspect.Parameter.VAR_KEYWORD for p in inspect.signature(cls.__init__).parameters.values())


def make(name: str, **options: Any):
    """Build enforcer ``name`` with keyword ``options``.

    Raises
    ------
    UnknownNameError
        Unknown (or here unbuildable) name: the message lists :func:`available`; or an unknown option:
        the message lists the enforcer's accepted options.
    InputError
        A bad option value (raised by the enforcer itself, naming the option).
    """
    cls = enforcer_class(name)
    if not _accepts_any_keyword(cls):
        accepted = _keyword_options(cls)
        for key in options:
            if key not in accepted:
                raise UnknownNameError(f"governors.make({name!r}) option", key, list(accepted))
    return cls(**options)


def solvers(name: str) -> list[str]:
    """Solver backends enforcer ``name`` can use here (``qp``, ``mpc``); ``[]`` for enforcers without one.

    Delegates to the module's ``available_solvers()``.
    """
    _check_name(name)
    cls, module, reason = _load(name)
    if module is None:
        raise UnknownNameError(f"enforcer (registered, but here {reason})", name, available())
    lister = getattr(module, "available_solvers", None)
    return [] if lister is None else list(lister())
