"""A compiled kernel with exactly one signature, compiled at its first use rather than at import.

``@njit([signature])`` compiles at the import of the module, which every command and the test collection pay
(docs/compile.md); a lazy ``@njit`` compiles one version per argument-type combination it meets (a read-only and
a writable array are two). :func:`compile_once` gives the first without the import cost and the second without
the extra versions: the kernel's one signature is compiled (or loaded from numba's cache) when a caller first
asks for it, and no other compile is allowed after that, so an argument of another type raises ``TypeError`` in
numba's dispatcher at once (nothing added to a call), for the caller to convert or to turn into a fallback.
"""

from __future__ import annotations

from typing import Any

_COMPILED: set[int] = set()
"""``id`` of every kernel :func:`compile_once` has compiled in this process."""


def compile_once(kernel: Any, signature: Any) -> Any:
    """``kernel`` (a numba dispatcher) with ``signature`` (argument types) compiled and further compiles disabled.

    Parameters
    ----------
    kernel : numba.core.registry.CPUDispatcher
        A lazily compiled ``@njit`` function.
    signature : tuple or numba signature
        Its one signature.

    Returns
    -------
    The same dispatcher (compiled at the first call for it; later calls return it at once).
    """
    if id(kernel) not in _COMPILED:
        kernel.compile(signature)
        kernel.disable_compile()
        _COMPILED.add(id(kernel))
    return kernel
