"""Import a plug-in module that may need a package this machine does not have.

The registries (:mod:`governors`, :mod:`governors.qp.backends`, :mod:`governors.mpc.backends`) list
only what imports here, like qpsolvers' ``solvers/__init__.py``: a backend whose solver package is
missing is left out, with the reason. Only ``ImportError`` means "missing"; anything else a module
raises while it is imported is a bug and propagates, and so does an ``ImportError`` about a module
of this project itself (a renamed module or name), so that a broken backend fails the tests instead
of silently leaving the comparison.
"""

from __future__ import annotations

import importlib
from types import ModuleType

PROJECT_PACKAGES = ("plant", "governors", "bench")
"""Top-level packages of this project: an import of one of them that fails is a bug, never "missing"."""


def guarded_import(module_name: str) -> tuple[ModuleType | None, str]:
    """``(module, "")``, or ``(None, why)`` if importing ``module_name`` needs a package that is missing.

    Raises
    ------
    ImportError
        If the import fails on a module of this project (:data:`PROJECT_PACKAGES`), including
        ``module_name`` itself: a bug, not a missing optional package.
    Exception
        Whatever else the module raises while it is imported (propagated unchanged).
    """
    try:
        return importlib.import_module(module_name), ""
    except ImportError as exc:
        missing = exc.name or ""
        if missing.split(".")[0] in PROJECT_PACKAGES:
            raise
        return None, f"cannot import {module_name}: {type(exc).__name__}: {exc}"
