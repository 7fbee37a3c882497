"""Registry of the QP backends: name -> factory, built from guarded imports (qpsolvers' model).

Each backend is one module that imports its solver package at the top; a module whose package is
missing here is left out (:data:`UNAVAILABLE` says why), anything else it raises on import propagates
(:func:`governors.guarded.guarded_import`). The order of :data:`BACKENDS` is the order of
:func:`governors.qp.available_solvers`: the direct backends, then every qpsolvers backend by its plain
name (except ``osqp``, which means the direct API) and as ``qpsolvers:<name>``.
"""

from __future__ import annotations

from functools import partial
from typing import Callable

from ...guarded import guarded_import
from ..problem import QpSettings
from .base import QpBackend, RowsBackend

__all__ = ["BACKENDS", "UNAVAILABLE", "QpBackend", "RowsBackend", "discover", "make_backend"]

DIRECT = (
    ("gi_numba", f"{__name__}.gi_numba", "GiNumbaBackend"),
    ("osqp", f"{__name__}.osqp_direct", "OsqpBackend"),
    ("daqp_direct", f"{__name__}.daqp_direct", "DaqpBackend"),
    ("quadprog_direct", f"{__name__}.quadprog_direct", "QuadprogBackend"),
)
"""``(name, module, class)`` of the backends that call their solver directly."""

QPSOLVERS_MODULE = f"{__name__}.qpsolvers_any"
"""The module that offers every qpsolvers backend."""

Factory = Callable[[QpSettings], QpBackend]


def discover(direct: tuple[tuple[str, str, str], ...] = DIRECT, qpsolvers_module: str = QPSOLVERS_MODULE
             ) -> tuple[dict[str, Factory], dict[str, str]]:
    """``(backends, unavailable)``: name -> factory for every backend that imports here, in the order of
    :func:`governors.qp.available_solvers`, and module -> why for those that do not.

    Raises whatever a backend module raises on import other than a missing package.
    """
    backends: dict[str, Factory] = {}
    unavailable: dict[str, str] = {}
    for name, module_name, class_name in direct:
        module, why = guarded_import(module_name)
        if module is None:
            unavailable[module_name] = why
            continue
        backends[name] = getattr(module, class_name)
    module, why = guarded_import(qpsolvers_module)
    if module is None:
        unavailable[qpsolvers_module] = why
        return backends, unavailable
    solvers = module.solver_names()
    for solver in solvers:
        if solver != "osqp":
            backends[solver] = partial(module.QpsolversBackend, solver=solver)
    for solver in solvers:
        backends[module.PREFIX + solver] = partial(module.QpsolversBackend, solver=solver)
    return backends, unavailable


BACKENDS, UNAVAILABLE = discover()
"""Backend name -> factory ``f(settings) -> QpBackend`` for every backend that imports here; and
backend module -> why it is not available here."""


def make_backend(name: str, settings: QpSettings) -> QpBackend:
    """A fresh backend ``name`` (one of :data:`BACKENDS`) with ``settings``."""
    return BACKENDS[name](settings)
