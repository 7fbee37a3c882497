"""governors/compile_once.py: one signature compiled at first use, no other version ever."""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest

from governors.compile_once import compile_once


def test_one_signature_then_no_other_compile():
    @nb.njit
    def total(x):
        return x.sum()

    ro = nb.types.Array(nb.types.float64, 1, "C", readonly=True)
    assert total.signatures == []  # lazy: nothing compiled before the first use
    kernel = compile_once(total, (ro,))
    assert kernel is total and len(total.signatures) == 1
    writable, readonly = np.arange(3.0), np.arange(3.0)
    readonly.setflags(write=False)
    assert kernel(writable) == kernel(readonly) == 3.0  # both take the one read-only version
    with pytest.raises(TypeError):
        kernel(np.arange(3))  # int64: would need another version
    with pytest.raises(TypeError):
        kernel(np.ones((2, 2)))
    assert compile_once(total, (ro,)) is total and len(total.signatures) == 1
