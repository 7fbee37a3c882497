"""Registry of the MPC backends: name -> factory, built from guarded imports (qpsolvers' model).

``casadi_plugins`` offers every CasADi plugin of its list that loads here, ``gi_numba`` the compiled
dual active set; a module whose package is missing is left out (:data:`UNAVAILABLE` says why),
anything else it raises on import propagates (:func:`governors.guarded_import.guarded_import`).
The order of :data:`BACKENDS` is the order of :func:`governors.mpc.available_solvers`.
"""

from __future__ import annotations

from functools import partial
from typing import Callable

from ...guarded_import import guarded_import
from .base import MpcBackend

__all__ = ["BACKENDS", "UNAVAILABLE", "MpcBackend", "make_backend"]

BACKENDS: dict[str, Callable[..., MpcBackend]] = {}
"""Backend name -> factory ``f(horizon, solver_options, call_mode) -> MpcBackend``."""

UNAVAILABLE: dict[str, str] = {}
"""Backend module -> why it is not available here."""


def _register() -> None:
    module, why = guarded_import(f"{__name__}.casadi_plugins")
    if module is None:
        UNAVAILABLE["casadi_plugins"] = why
    else:
        for plugin in module.plugin_names():
            BACKENDS[plugin] = partial(module.CasadiBackend, solver=plugin)
    module, why = guarded_import(f"{__name__}.gi_numba")
    if module is None:
        UNAVAILABLE["gi_numba"] = why
    else:
        BACKENDS[module.NAME] = module.GiNumbaBackend


_register()


def make_backend(name: str, horizon: int, solver_options: dict, call_mode: str) -> MpcBackend:
    """A fresh backend ``name`` (one of :data:`BACKENDS`) for ``horizon`` stages.

    Raises
    ------
    InputError
        If the backend refuses ``solver_options``.
    """
    return BACKENDS[name](horizon, solver_options=solver_options, call_mode=call_mode)
