"""Compiled ERG with extra acceleration rows appended to the TIP rows (``[model] constraints`` with
``"workspace"``; docs/erg.md "Extra rows").

:func:`erg_command_rows` is :func:`governors.erg_fast.erg_command_bound` with ``n_x`` more rows ``J_x a + d_x >= 0``
(``J_x`` (n_x, 3), ``d_x`` (n_x,) [N], precomputed by the caller: today the workspace rows of
:func:`governors.tip_fast.workspace_rows`) stacked after the force rows, through ``a = K (x_r - x_p)``:
``J_r = J_x K``, ``d_r = d_x - J_r x_p``. Algorithm 1, the ``erg_recover`` correction (its min-norm passes and the
ray toward the TIP interior point, which must then keep every row, the extra ones too, or the call reports
``model_infeasible``) and the predictions run on all ``R = 2 (F + 1 + n_bound) + n_x`` rows.

A kernel of its own, compiled only for a run that uses extra rows (:func:`rows_command_kernel`), so that the paper's
kernel (:func:`governors.erg_fast.erg_command`) neither grows nor recompiles: its body is the paper kernel's
(the same building blocks of :mod:`governors.erg_fast`, the steps written out again here), not a branch inlined
into it. Allocates nothing; layouts of ``work`` and ``out`` are :mod:`governors.erg_constants`' (sized for
:data:`governors.tip.MAX_ROWS` rows, the workspace block included).
"""

from __future__ import annotations

import math

import numba as nb

from . import tip_fast
from .compile_once import compile_once
from .erg_constants import (
    OUT_SIZE,
    STATUS_INFEASIBLE_ROWS,
    STATUS_INVALID_INPUT,
    STATUS_NON_FINITE_INPUT,
    STATUS_NON_FINITE_RESULT,
    STATUS_OK,
    STATUS_SINGULAR_SUPPORT,
    WORK_SHAPE,
)
from .erg_fast import (
    _G_Z,
    _O_A,
    _O_ACTIVE,
    _O_D_A,
    _O_D_R,
    _O_GRF,
    _O_GRF_END,
    _O_H,
    _O_H_R,
    _O_H_W,
    _O_RECOVER_PASSES,
    _O_X_W,
    _W_FRAME,
    _W_FRAME_END,
    _W_GAINS,
    _W_J_A,
    _W_J_R,
    _W_LAST_A,
    _W_M,
    _W_M_END,
    _W_Q,
    _W_Q_END,
    _W_R,
    _W_R_END,
    _W_TARGETS,
    _W_V,
    _W_X_C,
    _W_X_NEXT,
    _W_X_W,
    _W_Y,
    _eval_rows,
    _hold_last,
    _hold_reference,
    bound_signature,
    erg_step_into,
    recover_bound_into,
)
from .tip import MAX_ROWS
from .tip_fast import apply_split_into
from .validate import INVALID as _VALID_INVALID
from .validate import OK as _VALID_OK
from .validate import obs_code

__all__ = ["erg_command_rows", "rows_signature", "rows_command_kernel", "append_rows_into"]

_MAX_ROWS = MAX_ROWS
_jit = nb.njit(cache=True, nogil=True, boundscheck=False)
_jit_inline = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")


@_jit_inline
def rows_ok(J_x, d_x, n_force):
    """True if the extra rows are usable: ``J_x`` (n, 3) finite, ``d_x`` (n,) not NaN (``+inf``: a row that never
    binds), and the ``n_force + n`` rows fit :data:`governors.tip.MAX_ROWS`."""
    n = J_x.shape[0]
    if J_x.shape[1] != 3 or d_x.shape[0] != n or n_force + n > _MAX_ROWS:
        return False
    for k in range(n):
        if d_x[k] != d_x[k]:
            return False
        for i in range(3):
            if not math.isfinite(J_x[k, i]):
                return False
    return True


@_jit_inline
def append_rows_into(x_p, K, J_x, d_x, r0, J_a, d_a, J_r, d_r):
    """The acceleration rows ``J_x a + d_x`` as rows ``r0 ...`` of ``J_a``, ``d_a`` and, through ``a = K (x_r -
    x_p)``, of ``J_r = J_x K``, ``d_r = d_x - J_r x_p`` (as :func:`governors.tip_fast.constraint_rows_into` does
    for the force rows)."""
    for k in range(J_x.shape[0]):
        r = r0 + k
        acc = d_x[k]
        for i in range(3):
            J_a[r, i] = J_x[k, i]
        d_a[r] = d_x[k]
        for j in range(6):
            v = J_x[k, 0] * K[0, j] + J_x[k, 1] * K[1, j] + J_x[k, 2] * K[2, j]
            J_r[r, j] = v
            acc -= v * x_p[j]
        d_r[r] = acc


@_jit_inline
def _accept(x_p, K, work, out, grf, mass, n_rows, x_n, M, F):
    """``a = K (x_n - x_p)``; if finite, ``x_w = x_n``, the last good ``a``, the TIP GRF at ``x_w`` and ``h_w`` of
    the ``n_rows`` rows; returns False (nothing accepted) if ``x_n`` or ``a`` is not finite."""
    check = 0.0
    for j in range(6):
        check += x_n[j] * 0.0
    for i in range(3):
        acc = 0.0
        for j in range(6):
            acc += K[i, j] * (x_n[j] - x_p[j])
        out[_O_A + i] = acc
        check += acc * 0.0
    if check != 0.0:
        return False
    x_w = work[_W_X_W]
    for j in range(6):
        x_w[j] = x_n[j]
        out[_O_X_W + j] = x_n[j]
    for i in range(3):
        work[_W_LAST_A, i] = out[_O_A + i]
    u = out[_O_GRF:_O_GRF_END]
    apply_split_into(M, mass * out[_O_A], mass * out[_O_A + 1], mass * (out[_O_A + 2] - _G_Z), u)
    if F[2, 2] != 1.0:  # on a slope M is in the surface frame: the forces back to the world, F^T u_i
        for i in range(2):
            b = 3 * i
            s0, s1, s2 = u[b], u[b + 1], u[b + 2]
            for c in range(3):
                u[b + c] = F[0, c] * s0 + F[1, c] * s1 + F[2, c] * s2
    for r in range(6):
        grf[r // 3, r % 3] = u[r]
    J_r = work[_W_J_R:_W_J_R + n_rows]
    d_r = out[_O_D_R:_O_D_R + n_rows]
    for k in range(n_rows):
        hw = d_r[k]
        for j in range(6):
            hw += J_r[k, j] * x_n[j]
        out[_O_H_W + k] = hw
    return True


@_jit
def erg_command_rows(x_p, x_r, feet, K, faces, work, out, grf, mass, mu_s, u_min, dt, hips, f_max, J_x, d_x):
    """:func:`governors.erg_fast.erg_command_bound` with the extra acceleration rows ``J_x a + d_x >= 0`` (n_x, 3),
    (n_x,) [N] after the force rows (module docstring); the same outputs and status codes, ``h_r`` and ``h_w`` of
    all ``R`` rows. Bad extra rows (:func:`rows_ok`) give ``STATUS_INVALID_INPUT`` with ``x_w`` held."""
    if out.shape[0] < OUT_SIZE or work.shape[0] < WORK_SHAPE[0] or work.shape[1] != WORK_SHAPE[1]:
        raise ValueError("erg_command_rows: work must have shape WORK_SHAPE and out at least OUT_SIZE entries")
    x_w = work[_W_X_W]
    out[_O_RECOVER_PASSES] = 0.0
    n_force = 2 * (faces.shape[0] + 1 + (1 if math.isfinite(f_max) else 0))
    valid = obs_code(x_p, x_r, feet, K, mass, mu_s, u_min, dt)
    if valid == _VALID_OK and not (tip_fast.faces_ok(faces) and tip_fast.bound_ok(hips, f_max)
                                   and rows_ok(J_x, d_x, n_force)):
        valid = _VALID_INVALID
    if valid != _VALID_OK:
        _hold_last(work, out, grf)
        return STATUS_INVALID_INPUT if valid == _VALID_INVALID else STATUS_NON_FINITE_INPUT
    F = work[_W_FRAME:_W_FRAME_END, 0:3]
    if math.isfinite(f_max) and tip_fast.bound_conflict_into(feet, hips, mu_s, mu_s, u_min, f_max, faces, F):
        _hold_last(work, out, grf)
        return STATUS_INFEASIBLE_ROWS
    n_rows = n_force + J_x.shape[0]
    J_r = work[_W_J_R:_W_J_R + n_rows]
    J_a = work[_W_J_A:_W_J_A + n_rows, 0:3]
    M = work[_W_M:_W_M_END, 0:3]
    d_r = out[_O_D_R:_O_D_R + n_rows]
    d_a = out[_O_D_A:_O_D_A + n_rows]
    if not tip_fast.constraint_rows_bound_into(x_p, feet, hips, K, mass, mu_s, mu_s, u_min, f_max, faces, M, J_a, d_a,
                                               J_r, d_r, F):
        _hold_reference(K, x_w, x_p, out, grf)
        return STATUS_SINGULAR_SUPPORT
    append_rows_into(x_p, K, J_x, d_x, n_force, J_a, d_a, J_r, d_r)
    Q = work[_W_Q:_W_Q_END]
    v = work[_W_V]
    x_n = work[_W_X_NEXT]
    h = out[_O_H:_O_H + n_rows]
    g = _W_GAINS
    erg_step_into(x_r, x_w, J_r, d_r, dt, work[g, 0], work[g, 1], work[g, 2], Q, v, x_n, out[_O_H_R:_O_H_R + n_rows])
    status = STATUS_OK
    passes = 0
    if work[g, 3] != 0.0:
        min_h, _ = _eval_rows(J_r, d_r, x_n, h)
        if min_h < 0.0:
            status, passes = recover_bound_into(x_n, J_r, d_r, x_p, K, feet, mass, u_min, h, work[_W_X_C],
                                                out[_O_ACTIVE:_O_ACTIVE + n_rows], Q, work[_W_R:_W_R_END],
                                                work[_W_TARGETS], work[_W_Y], v, hips, f_max)
    out[_O_RECOVER_PASSES] = passes
    if not _accept(x_p, K, work, out, grf, mass, n_rows, x_n, M, F):
        _hold_last(work, out, grf)
        return STATUS_NON_FINITE_RESULT
    return status


def rows_signature() -> nb.core.typing.Signature:
    """The one signature of :func:`erg_command_rows`: :func:`governors.erg_fast.bound_signature`'s, then ``J_x``
    (2-D) and ``d_x`` (1-D), read-only C-contiguous float64."""
    f8 = nb.types.float64
    base = bound_signature().args
    return nb.types.int64(*base, nb.types.Array(f8, 2, "C", readonly=True), nb.types.Array(f8, 1, "C", readonly=True))


def rows_command_kernel():
    """:func:`erg_command_rows` with its one :func:`rows_signature` compiled (or loaded from the cache)."""
    return compile_once(erg_command_rows, rows_signature())
