"""Enforcers from other packages: the ``grfbench.enforcers`` entry points and unpackaged ``module:Class`` names.

A package adds an enforcer the way pytest plugins and qpsolvers backends are added, by declaring an entry point in
its ``pyproject.toml`` (docs/plugins.md)::

    [project.entry-points."grfbench.enforcers"]
    clip = "grfbench_clip:ClipEnforcer"

After ``pip install`` the name ``clip`` works wherever a built-in name does (:mod:`governors`). Discovery
(:func:`discover`) never imports more than the plugins' own modules and never raises: a plugin whose module raises
anything on import, that names no class, or whose class has no ``reset``/``command`` is listed with the error
(:attr:`Plugin.error`); a name that is a built-in's (or is not a plain name) is refused (:attr:`Plugin.refused`),
and the built-in wins.

An enforcer that is not packaged is named ``module:Class`` (:func:`load_target`). The rule that tells it from a
``kind:solver`` name (``qp:gi_numba``): when the part before the first ``:`` is a registered enforcer name (built-in
or plugin), the name is ``kind:solver``; otherwise, when the whole name is ``dotted.module:Class`` (Python
identifiers), it is ``module:Class``, imported from ``sys.path``.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import re
from dataclasses import dataclass
from typing import Any, Iterable

from plant.exceptions import InputError

ENTRY_POINT_GROUP = "grfbench.enforcers"
"""The entry-point group read for enforcer plugins (entry point name -> ``module:Class``)."""

UNPACKAGED = "unpackaged module"
"""The ``distribution`` recorded for a ``module:Class`` enforcer (no package, so no version)."""

TARGET_PATTERN = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")
"""A ``module:Class`` target: a dotted module, ``:``, a (dotted) attribute of it, all Python identifiers."""

NAME_PATTERN = re.compile(r"^[A-Za-z_][\w.-]*$")
"""A plugin's name: usable in ``--enforcers a,b`` and as a label (no ``:``, ``,``, ``(`` or spaces)."""

TARGET_ALLOWED = "NAME, NAME:SOLVER, or an importable module:Class whose class has reset(obs) and command(obs)"
"""What an enforcer name may be, as the errors say it."""


@dataclass(frozen=True)
class Plugin:
    """One entry point of :data:`ENTRY_POINT_GROUP` and what loading it gave.

    Attributes
    ----------
    name : str
        The entry point's name (the enforcer's name on the command line).
    target : str
        Its value, ``module:Class``.
    distribution : str
        The distribution (package) that declares it, or ``"unknown distribution"``.
    version : str
        That distribution's version, or ``""``.
    cls : type or None
        The enforcer class; ``None`` when it cannot be used (see ``error`` and ``refused``).
    error : str
        Why loading failed (``""`` when it loaded).
    refused : str
        Why the name is refused (a built-in's name, or not a plain name); ``""`` when accepted.
    """

    name: str
    target: str
    distribution: str
    version: str
    cls: type | None = None
    error: str = ""
    refused: str = ""

    @property
    def usable(self) -> bool:
        """Whether the enforcer can be built (loaded, and its name not refused)."""
        return self.cls is not None and not self.refused


def entry_points() -> Iterable[importlib.metadata.EntryPoint]:
    """The installed entry points of :data:`ENTRY_POINT_GROUP` (tests replace this function)."""
    return importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)


_FOUND: dict[tuple[Any, tuple[str, ...]], dict[str, Plugin]] = {}
"""What :func:`discover` found, by (the :func:`entry_points` function in use, the built-in names): the registry asks
on every name it parses (thousands of times in a ``reproduce --check``), and reading the installed distributions'
metadata costs about 12 ms a time, so the scan happens once per process (a test that replaces
:func:`entry_points` gets a scan of its own; :func:`refresh` forgets them all)."""


def refresh() -> None:
    """Forget what :func:`discover` found, so that its next call scans the entry points again (after a ``pip install``
    in a running process)."""
    _FOUND.clear()


def discover(builtins: Iterable[str]) -> dict[str, Plugin]:
    """Every plugin entry point, by name, in the order found, each loaded (or with its error or refusal).

    Parameters
    ----------
    builtins : iterable of str
        The built-in enforcer names: a plugin of the same name is refused (the built-in wins).

    Never raises for a plugin's fault; of two entry points with one name the first is kept, the second refused.
    Scanned once per process and :func:`entry_points` function (:data:`_FOUND`); a copy is returned.
    """
    key = (entry_points, tuple(builtins))
    if key not in _FOUND:
        _FOUND[key] = _scan(key[1])
    return dict(_FOUND[key])


def _scan(builtins: tuple[str, ...]) -> dict[str, Plugin]:
    """:func:`discover`'s scan: the entry points read and loaded now."""
    builtin_names = set(builtins)
    out: dict[str, Plugin] = {}
    for point in entry_points():
        distribution, version = _distribution_of(point)
        refused = _refusal(point.name, builtin_names, out)
        plugin = Plugin(point.name, point.value, distribution, version, refused=refused)
        if refused:
            out.setdefault(f"{point.name} ({distribution})", plugin)
            continue
        cls, error = _load_class(point.value)
        out[point.name] = Plugin(point.name, point.value, distribution, version, cls=cls, error=error)
    return out


def _refusal(name: str, builtin_names: set[str], found: dict[str, Plugin]) -> str:
    if name in builtin_names:
        return f"the name of a built-in enforcer (the built-in {name!r} is used)"
    if not NAME_PATTERN.match(name):
        return "not a plain name (letters, digits, _ . -; no ':' or ',')"
    if name in found:
        return f"already declared by {found[name].distribution}"
    return ""


def _distribution_of(point: Any) -> tuple[str, str]:
    dist = getattr(point, "dist", None)
    if dist is None:
        return "unknown distribution", ""
    try:
        return str(dist.metadata["Name"] or dist.name), str(dist.version or "")
    except Exception:  # noqa: BLE001 - broken package metadata must not break discovery
        return str(getattr(dist, "name", "unknown distribution")), ""


def _load_class(target: str) -> tuple[type | None, str]:
    """``(class, "")`` or ``(None, why)`` for a ``module:Class`` target; never raises (but on Ctrl-C)."""
    module_name, _, attribute = target.partition(":")
    try:
        obj: Any = importlib.import_module(module_name.strip())
        for part in attribute.strip().split("."):
            obj = getattr(obj, part)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a plugin's bug must not break the CLI or the built-ins
        return None, f"cannot load {target}: {type(exc).__name__}: {' '.join(str(exc).split())}"
    if not isinstance(obj, type) or not (callable(getattr(obj, "reset", None))
                                         and callable(getattr(obj, "command", None))):
        return None, f"{target} is not an enforcer class (a class with reset(obs) and command(obs))"
    return obj, ""


def is_target(name: object) -> bool:
    """Whether ``name`` has the form ``dotted.module:Class`` (:data:`TARGET_PATTERN`)."""
    return isinstance(name, str) and TARGET_PATTERN.match(name) is not None


def module_missing(name: str) -> bool:
    """Whether the module part of the ``module:Class`` name ``name`` is nowhere on ``sys.path`` (then the name is
    more likely a mistyped ``kind:solver`` than an enforcer module; importing the parents of a dotted module is the
    one side effect)."""
    module_name = name.partition(":")[0]
    try:
        return importlib.util.find_spec(module_name) is None
    except (ImportError, ValueError):  # a parent package is missing (ModuleNotFoundError), or no spec
        return True
    except Exception:  # noqa: BLE001 - a parent package that raises on import: the module is there, and broken
        return False


def load_target(name: str) -> type:
    """The class of a ``module:Class`` name, imported now.

    Raises
    ------
    InputError
        Field ``enforcer``: the module does not import (any exception, quoted), has no such class, or the class is
        not an enforcer.
    """
    cls, error = _load_class(name)
    if cls is None:
        raise InputError("enforcer", name, f"{TARGET_ALLOWED} ({error})")
    return cls
