"""Named fields packed one after another in a flat array: offsets derived from one declaration.

The compiled kernels of the project take flat arrays (the packed plant parameters, the gait controller's
memory, a log row, the ERG's scratch) because numba's dispatch cost grows with the number and kind of
arguments. A :class:`Layout` declares such an array once, as ``(field name, size)`` pairs in order; every
offset is computed from the sizes, never written by hand. The kernels need the offsets as compile-time
constants, so the module that owns a layout binds them to module-level ints at import
(``C_SWT = GAIT_MEMORY.offset("swing_target_m")``), which numba freezes like any other global.

The unit of a layout is whatever its array is indexed by first: the entries of a flat array (the usual
case), the rows of a 2-D array (the ERG's ``work``, the columns being its width), or the columns of one
row of a table (the MuJoCo contact summary, one row per foot). ``dtype`` is the type of the entries
(float64 unless declared otherwise, e.g. int64 for arrays of addresses or counters).
"""

from __future__ import annotations

from typing import Iterable, Mapping

import numpy as np

from plant.exceptions import InputError, ShapeError


class Layout:
    """An ordered set of named fields of a flat array.

    Parameters
    ----------
    fields : iterable of (str, int)
        Field names (unique) and sizes (>= 1), in storage order.
    dtype : numpy dtype, optional
        Type of the entries (float64 by default); :meth:`pack` builds arrays of it.

    Examples
    --------
    >>> obs = Layout([("x_p", 6), ("x_r", 6)])
    >>> obs.offset("x_r"), obs.size, obs.slice("x_r")
    (6, 12, slice(6, 12, None))
    """

    def __init__(self, fields: Iterable[tuple[str, int]], dtype: type | np.dtype = np.float64) -> None:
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
        self.dtype: np.dtype = np.dtype(dtype)
        """Type of the entries."""

    def __repr__(self) -> str:
        fields = ", ".join(f"({name!r}, {size})" for name, size in self._sizes.items())
        return f"Layout([{fields}], dtype={self.dtype.name})"

    @property
    def names(self) -> tuple[str, ...]:
        """Field names in storage order."""
        return tuple(self._offsets)

    @property
    def fields(self) -> tuple[tuple[str, int, int], ...]:
        """``(name, offset, size)`` of every field, in storage order."""
        return tuple((name, self._offsets[name], self._sizes[name]) for name in self._offsets)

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

    def span(self, first: str, last: str) -> slice:
        """The entries of the consecutive fields from ``first`` to ``last`` (both included).

        Raises
        ------
        InputError
            For an unknown name or a ``last`` declared before ``first``.
        """
        start, stop = self.offset(first), self.end(last)
        if stop <= start:
            raise InputError(f"Layout span from {first!r}", last, f"a field declared after {first!r}")
        return slice(start, stop)

    def pack(self, values: Mapping[str, object]) -> np.ndarray:
        """A new array with the given fields filled (scalars or arrays of the field's size); the others 0.

        Raises
        ------
        InputError
            For an unknown field name; :class:`~plant.exceptions.ShapeError` for a value of the wrong size.
        """
        out = np.zeros(self.size, dtype=self.dtype)
        for name, value in values.items():
            array = np.ravel(np.asarray(value, dtype=self.dtype))
            if array.size != self.field_size(name):
                raise ShapeError(f"Layout field {name!r}", array.shape, (self._sizes[name],))
            out[self.slice(name)] = array
        return out
