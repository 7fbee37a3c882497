"""Small input checks shared by every public entry point.

Each raises a project :class:`~plant.exceptions.InputError` naming the field,
the value and what is allowed, never an ``assert`` or a NumPy traceback.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .exceptions import InputError, ShapeError


def positive(field: str, value: Any, unit: str = "") -> float:
    """Return ``value`` as a float after checking it is finite and > 0."""
    number = finite(field, value, unit)
    if number <= 0.0:
        raise InputError(field, value, f"a finite number > 0{(' ' + unit) if unit else ''}")
    return number


def non_negative(field: str, value: Any, unit: str = "") -> float:
    """Return ``value`` as a float after checking it is finite and >= 0."""
    number = finite(field, value, unit)
    if number < 0.0:
        raise InputError(field, value, f"a finite number >= 0{(' ' + unit) if unit else ''}")
    return number


def finite(field: str, value: Any, unit: str = "") -> float:
    """Return ``value`` as a float after checking it is a finite real number."""
    suffix = f" {unit}" if unit else ""
    if isinstance(value, bool):
        raise InputError(field, value, f"a finite real number{suffix}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(field, value, f"a finite real number{suffix}") from None
    if not math.isfinite(number):
        raise InputError(field, value, f"a finite real number{suffix}")
    return number


def array(field: str, value: Any, shape: tuple[int, ...], *, copy: bool = False) -> np.ndarray:
    """Return ``value`` as a finite float64 array of exactly ``shape``."""
    try:
        arr = np.array(value, dtype=np.float64, copy=copy) if copy else np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(field, value, f"a finite real array of shape {shape}") from None
    if arr.shape != shape:
        raise ShapeError(field, arr.shape, shape)
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InputError(f"{field}[{', '.join(map(str, bad))}]", arr[tuple(bad)], "a finite real number")
    return arr
