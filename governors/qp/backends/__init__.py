"""Registry of the QP backends: name -> factory, built from guarded imports (qpsolvers' model).

Each backend is one module that imports its solver package at the top; a module whose package is
missing here is left out (:data:`UNAVAILABLE` says why), anything else it raises on import propagates
(:func:`governors.guarded_import.guarded_import`). The order of :data:`BACKENDS` is the order of
:func:`governors.qp.available_solvers`: the direct backends, then every qpsolvers backend by its plain
name (except ``osqp``, which means the direct API) and as ``qpsolvers:<name>``.
"""

from __future__ import annotations

from functools import partial
from typing import Callable

from ...guarded_import import guarded_import
from ..problem import QpSettings
from .base import QpBackend, RowsBackend

__all__ = ["BACKENDS", "UNAVAILABLE", "QpBackend", "RowsBackend", "make_backend"]

DIRECT = (
    ("gi_numba", "gi_numba", "GiNumbaBackend"),
    ("osqp", "osqp_direct", "OsqpBackend"),
    ("daqp_direct", "daqp_direct", "DaqpBackend"),
    ("quadprog_direct", "quadprog_direct", "QuadprogBackend"),
)
"""``(name, module in this package, class)`` of the backends that call their solver directly."""

BACKENDS: dict[str, Callable[[QpSettings], QpBackend]] = {}
"""Backend name -> factory ``f(settings) -> QpBackend``, for every backend that imports here."""

UNAVAILABLE: dict[str, str] = {}
"""Backend module -> why it is not available here."""


def _register() -> None:
    for name, module_name, class_name in DIRECT:
        module, why = guarded_import(f"{__name__}.{module_name}")
        if module is None:
            UNAVAILABLE[module_name] = why
            continue
        BACKENDS[name] = getattr(module, class_name)
    module, why = guarded_import(f"{__name__}.qpsolvers_any")
    if module is None:
        UNAVAILABLE["qpsolvers_any"] = why
        return
    names = module.solver_names()
    for solver in names:
        if solver != "osqp":
            BACKENDS[solver] = partial(module.QpsolversBackend, solver=solver)
    for solver in names:
        BACKENDS[module.PREFIX + solver] = partial(module.QpsolversBackend, solver=solver)


_register()


def make_backend(name: str, settings: QpSettings) -> QpBackend:
    """A fresh backend ``name`` (one of :data:`BACKENDS`) with ``settings``."""
    return BACKENDS[name](settings)
