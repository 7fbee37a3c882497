"""Named fields packed one after another in a flat float64 array: offsets derived from one declaration.

The harness's compiled kernels take flat float arrays (a log row, the observation buffer, the run
context) because numba's dispatch cost grows with the number and kind of arguments. A :class:`Layout`
declares such an array once, as ``(field name, size)`` pairs in order; every offset is computed from the
sizes, never written by hand. The kernels need the offsets as compile-time constants, so the module that
owns a layout binds them to module-level ints at import (``L_P = LOG_ROW.offset("p")``), which numba
freezes like any other global.
"""

from __future__ import annotations

from typing import Iterable, Mapping

import numpy as np

from plant.exceptions import InputError, ShapeError


class Layout:
    """An ordered set of named fields of a flat float64 array.

    Parameters
    ----------
    fields : iterable of (str, int)
        Field names (unique) and sizes (>= 1), in storage order.

    Examples
    --------
    >>> obs = Layout([("x_p", 6), ("x_r", 6)])
    >>> obs.offset("x_r"), obs.size, obs.slice("x_r")
    (6, 12, slice(6, 12, None))
    """

    def __init__(self, fields: Iterable[tuple[str, int]]) -> None:
        self._offsets: dict[str, int] = {}
        self._sizes: dict[str, int] = {}
        offset = 0
        for name, size in fields:
            if name in self._offsets:
                raise InputError("Layout field", name, "a name not already declared")
            if isinstance(size, bool) or not isinstance(size, int) or size < 1:
                raise InputError(f"Layout field {name!r} size", size, "an integer >= 1")
            self._offsets[name] = offset
            self._sizes[name] = size
            offset += size
        self.size: int = offset
        """Total number of entries."""

    @property
    def names(self) -> tuple[str, ...]:
        """Field names in storage order."""
        return tuple(self._offsets)

    def _check(self, name: str) -> None:
        if name not in self._offsets:
            raise InputError("Layout field", name, f"one of: {', '.join(self._offsets)}")

    def offset(self, name: str) -> int:
        """Index of the first entry of field ``name``."""
        self._check(name)
        return self._offsets[name]

    def field_size(self, name: str) -> int:
        """Number of entries of field ``name``."""
        self._check(name)
        return self._sizes[name]

    def slice(self, name: str) -> slice:
        """The entries of field ``name``."""
        start = self.offset(name)
        return slice(start, start + self._sizes[name])

    def end(self, name: str) -> int:
        """One past the last entry of field ``name``."""
        return self.offset(name) + self._sizes[name]

    def pack(self, values: Mapping[str, object]) -> np.ndarray:
        """A new array with the given fields filled (scalars or arrays of the field's size); the others 0.

        Raises
        ------
        InputError
            For an unknown field name; :class:`~plant.exceptions.ShapeError` for a value of the wrong size.
        """
        out = np.zeros(self.size)
        for name, value in values.items():
            array = np.ravel(np.asarray(value, dtype=float))
            if array.size != self.field_size(name):
                raise ShapeError(f"Layout field {name!r}", array.shape, (self._sizes[name],))
            out[self.slice(name)] = array
        return out
