"""Compiled (numba) twin of :mod:`governors.none`: the pass-through step ``a = K (x_r - x_p)``.

The floor of the kernel timing (bench/timing/kernel_layers.py): the least a compiled enforcer step does
(read the observation, write ``a``), timed in the same compiled loop as the other kernels, so that the
loop's and the clock's own cost is measured rather than guessed. Inlined into its compiled caller (as
every kernel the timing loop calls: no numba call boundary in the timed step). Same result as
:meth:`governors.none.NoEnforcer.command` (tested bit for bit).
"""

from __future__ import annotations

import math

import numba as nb

STATUS_OK = 0
STATUS_NON_FINITE_RESULT = 1
"""Return codes of :func:`pass_through_command`."""


@nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")
def pass_through_command(x_p, x_r, K, a):  # pragma: no cover - compiled
    """``a = K (x_r - x_p)`` (3,) [m/s^2] for ``x_p``, ``x_r`` (6,) [m, m/s] and ``K`` (3, 6); returns
    :data:`STATUS_OK`, or :data:`STATUS_NON_FINITE_RESULT` (``a`` zeroed) if ``a`` is not finite (the
    pass-through's own check, as in :class:`governors.none.NoEnforcer`)."""
    for i in range(3):
        acc = 0.0
        for j in range(6):
            acc += K[i, j] * (x_r[j] - x_p[j])
        a[i] = acc
    if not math.isfinite(a[0] + a[1] + a[2]):
        for i in range(3):
            a[i] = 0.0
        return STATUS_NON_FINITE_RESULT
    return STATUS_OK
