"""The whole ``qp:gi_numba`` control step as compiled code, allocation-free: one call from a compiled loop.

:class:`governors.qp.QpEnforcer` with ``solver="gi_numba"`` makes two compiled calls per step from Python
(the input check :func:`governors.validate.check_arrays`, then :func:`governors.qp.gi_solve`, which
allocates its scratch on every call). This module composes the same compiled pieces, in the same
order, on scratch arrays the caller keeps (:func:`new_scratch`), so that a compiled loop (the kernel
timing of bench/timing/kernel_layers.py) runs a QP step without a Python call or a heap allocation other than
the dual active set's own two. Twin of ``QpEnforcer.command`` on a valid observation (the tests hold
its forces and acceleration equal to ``gi_solve``'s bit for bit).

Split for the timing: :func:`gi_qp_assemble` (input check, the problem: split, linear term, Hessian
inverse, rows) and :func:`gi_qp_solve` (the dual active set and the outputs).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .. import step_codes as codes
from ..active_set import GI_MAX_ITER_REACHED, GI_OK, dual_active_set_core
from ..tip_fast import faces_ok
from ..validate import INVALID as _VALID_INVALID
from ..validate import OK as _VALID_OK
from ..validate import obs_code
from .backends.gi_numba import GI_MAX_ITER, GI_TOL_N, MAX_GI_ROWS, OUT_A, OUT_SIZE, gi_assemble_into, gi_outputs_into

_jit = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")
"""Every function here is inlined into its compiled caller: a numba-level call passes each array argument
with a reference-count increment and decrement (an atomic operation each: the pass-through step costs
about 26 ns more called than inlined, measured in docs/benchmark.md), a cost an embedded build does not have."""


def new_scratch() -> tuple[np.ndarray, ...]:
    """``(M, f, H, Hi, J, d, x, out)``: the arrays :func:`gi_qp_step` works in, the rows sized for the most
    faces (``out`` as :func:`governors.qp.gi_solve`'s: ``u`` (6) [N], ``F`` (3) [N], iterations, ``a`` (3) [m/s^2])."""
    return (np.zeros((6, 3)), np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((1, MAX_GI_ROWS, 3)),
            np.zeros((1, MAX_GI_ROWS)), np.zeros(3), np.zeros(OUT_SIZE))


_LEVEL_FRAME = np.eye(3)
"""The contact frame these steps assume: level ground (the kernel timing replays level scenarios; on a slope the
enforcer's :func:`governors.qp.gi_solve` takes the surface frame, one 6 x 3 rotation more per step)."""


@_jit
def gi_qp_assemble(x_p, x_r, feet, K, faces, mass, mu_s, u_min, u_max, eps, M, f, H, Hi, J,
                   d):  # pragma: no cover - compiled
    """Check the inputs and build the problem for the pyramid ``faces`` into the scratch (its first
    ``2 F + 4`` rows); returns :data:`~governors.step_codes.STEP_OK` or why not."""
    valid = obs_code(x_p, x_r, feet, K, mass, mu_s, u_min, 1.0)  # the QP does not read dt
    if valid == _VALID_OK and not faces_ok(faces):
        valid = _VALID_INVALID
    if valid != _VALID_OK:
        return codes.STEP_INVALID_INPUT if valid == _VALID_INVALID else codes.STEP_NON_FINITE_INPUT
    rows = 2 * faces.shape[0] + 4
    if not gi_assemble_into(x_p, x_r, K, feet, mass, mu_s, u_min, u_max, eps, faces, _LEVEL_FRAME, M, M, f, H, Hi,
                            J[:, 0:rows], d[:, 0:rows], feet, math.inf):  # level ground (the surface-frame scratch is
        # never written) and the paper's rows (no force bound)
        return codes.STEP_SINGULAR_SUPPORT
    return codes.STEP_OK


@_jit
def gi_qp_solve(faces, M, f, Hi, J, d, x, mass, out):  # pragma: no cover - compiled
    """Solve the assembled problem (net force ``x``) and write ``out``; returns
    :data:`~governors.step_codes.STEP_OK` or why not."""
    rows = 2 * faces.shape[0] + 4
    status, iters = dual_active_set_core(Hi, f, J[:, 0:rows], d[:, 0:rows], x, GI_TOL_N, GI_MAX_ITER)
    gi_outputs_into(M, x, iters, mass, out)
    if status != GI_OK:
        return codes.STEP_MAX_ITER if status == GI_MAX_ITER_REACHED else codes.STEP_INFEASIBLE
    if not math.isfinite(out[OUT_A] + out[OUT_A + 1] + out[OUT_A + 2] + out[0] + out[3]):
        return codes.STEP_NON_FINITE_SOLUTION
    return codes.STEP_OK


@_jit
def gi_qp_step(x_p, x_r, feet, K, faces, mass, mu_s, u_min, u_max, eps, M, f, H, Hi, J, d, x,
               out):  # pragma: no cover - compiled
    """One ``qp:gi_numba`` step (:func:`gi_qp_assemble`, then :func:`gi_qp_solve`); returns a code of
    :data:`governors.step_codes.STEP_NAMES`."""
    code = gi_qp_assemble(x_p, x_r, feet, K, faces, mass, mu_s, u_min, u_max, eps, M, f, H, Hi, J, d)
    if code != codes.STEP_OK:
        return code
    return gi_qp_solve(faces, M, f, Hi, J, d, x, mass, out)
