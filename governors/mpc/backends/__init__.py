"""Registry of the MPC backends: name -> factory, built from guarded imports (qpsolvers' model).

``casadi_plugins`` offers every CasADi plugin of its list that loads here, ``gi_numba`` the compiled
dual active set; a module whose package is missing is left out (:data:`UNAVAILABLE` says why),
anything else it raises on import propagates (:func:`governors.guarded.guarded_import`).
The order of :data:`BACKENDS` is the order of :func:`governors.mpc.available_solvers`.
"""

from __future__ import annotations

from functools import partial
from typing import Callable

from ...guarded import guarded_import
from .base import MpcBackend

__all__ = ["BACKENDS", "UNAVAILABLE", "MpcBackend", "discover", "make_backend"]

CASADI_MODULE = f"{__name__}.casadi_plugins"
"""The module that offers every CasADi plugin that loads here."""
GI_NUMBA_MODULE = f"{__name__}.gi_numba"
"""The compiled dual active set."""

Factory = Callable[..., MpcBackend]


def discover(casadi_module: str = CASADI_MODULE, gi_numba_module: str = GI_NUMBA_MODULE
             ) -> tuple[dict[str, Factory], dict[str, str]]:
    """``(backends, unavailable)``: name -> factory ``f(horizon, solver_options, call_mode)`` for every
    backend that imports here, in the order of :func:`governors.mpc.available_solvers`, and module -> why
    for those that do not.

    Raises whatever a backend module raises on import other than a missing package.
    """
    backends: dict[str, Factory] = {}
    unavailable: dict[str, str] = {}
    module, why = guarded_import(casadi_module)
    if module is None:
        unavailable[casadi_module] = why
    else:
        for plugin in module.plugin_names():
            backends[plugin] = partial(module.CasadiBackend, solver=plugin)
    module, why = guarded_import(gi_numba_module)
    if module is None:
        unavailable[gi_numba_module] = why
    else:
        backends[module.NAME] = module.GiNumbaBackend
    return backends, unavailable


BACKENDS, UNAVAILABLE = discover()
"""Backend name -> factory for every backend that imports here; backend module -> why it is not."""


def make_backend(name: str, horizon: int, solver_options: dict, call_mode: str) -> MpcBackend:
    """A fresh backend ``name`` (one of :data:`BACKENDS`) for ``horizon`` stages.

    Raises
    ------
    InputError
        If the backend refuses ``solver_options``.
    """
    return BACKENDS[name](horizon, solver_options=solver_options, call_mode=call_mode)
