"""Compiled (numba) ERG: the TIP rows, Algorithm 1 and the ``erg_recover`` correction in one call.

The readable reference is :mod:`governors.erg` (update law) and :mod:`governors.tip` (rows); the
tests compare every function here with it. The design is driven by the per-call budget (3 us for a
whole ``command``, including the rows): Python-side overhead of a numba call grows with the number
of array arguments (about 80 ns each here) and with arrays it allocates and returns, so the enforcer
makes **one** call per step, passes one ``work`` array (gains, mode, ``x_w``, scratch) and one fresh
output array, and the kernel allocates nothing.

Layouts
-------
``work`` (float64, shape :data:`WORK_SHAPE` = (38, 6), kept by the enforcer)
    row ``0``: ``alpha_r, alpha_t, alpha_n`` [1/s], recover flag (0/1); row ``1``: ``x_w`` (in/out);
    rows ``2:12`` ``J_r``, ``12:22`` ``J_a`` (columns 0-2), ``22:28`` force split ``M`` (columns 0-2),
    ``28:34`` Gram-Schmidt basis ``Q``, ``34`` ``v``, ``35`` ``x_c``, ``36`` ``x_next``, ``37:43`` the
    triangular factor ``R`` of the recovery's min-norm step, ``43`` its targets, ``44`` its solution.
    Two-dimensional so that every block is a plain slice: a ``reshape`` inside the kernel costs
    about 30 ns each.
``out`` (float64, :data:`OUT_SIZE`, fresh every call)
    ``[0:3] a [m/s^2], [3:9] x_w [m, m/s], [9:15] TIP GRF (2, 3) [N], [15:25] h_r [N], [25:35] h_w [N]``,
    then scratch ``[35:45] d_r, [45:55] d_a, [55:65] h, [65:75]`` active-row flags of the recovery.
``work`` row ``45``
    the last good ``a`` (columns 0-2) [m/s^2]: the fallback of a call whose inputs are invalid
    (:func:`governors.validate.obs_code`, inlined: checked before any element is read) or whose
    result is not finite.

The null-space projector ``sum_k n_k n_k^T`` over an orthonormal basis of ``null(C_r)`` equals
``I - Q^T Q`` for an orthonormal basis ``Q`` of the row space of ``C_r``; the kernel builds ``Q`` by
modified Gram-Schmidt with one re-orthogonalisation pass and the rank tolerance
:data:`governors.erg.RANK_RTOL` (a residual ``<= RANK_RTOL * max row norm`` is dependent), instead of
the reference's SVD.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from plant.params import GRAVITY_MPS2

from .erg import RANK_RTOL, RECOVER_MARGIN_N, RECOVER_PASSES
from .tip import MIN_SUPPORT_LENGTH_M
from .validate import OK as _VALID_OK, INVALID as _VALID_INVALID, obs_code

OUT_SIZE = 75
WORK_SHAPE = (46, 6)
_J_R, _J_A, _M, _Q, _V, _XC, _XN, _R, _T, _Y, _LAST = 2, 12, 22, 28, 34, 35, 36, 37, 43, 44, 45  # rows of ``work``

CODE_INVALID = 4
CODE_NON_FINITE = 5
CODE_NON_FINITE_RESULT = 6

_G_Z = float(GRAVITY_MPS2[2])
_RANK_RTOL = RANK_RTOL
_MARGIN = RECOVER_MARGIN_N
_PASSES = RECOVER_PASSES
_MIN_L = MIN_SUPPORT_LENGTH_M

_jit = nb.njit(cache=True, nogil=True, boundscheck=False)
_jit_inline = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")
"""For the helpers ``erg_command`` calls: a numba-level call passes every array as a struct with a
reference-count increment/decrement, about 0.2 us for a dozen arrays; inlining removes it."""


def new_work(alpha_r: float, alpha_t: float, alpha_n: float, recover: bool) -> np.ndarray:
    """A zeroed ``work`` array with the gains and mode set (``x_w`` = 0)."""
    work = np.zeros(WORK_SHAPE)
    work[0, 0:4] = (alpha_r, alpha_t, alpha_n, 1.0 if recover else 0.0)
    return work


@_jit_inline
def tip_rows_into(p_com, feet, mass, mu_s, u_min, M, J_a, d_a):
    """Force split ``M`` (6, 3), rows ``J_a`` (10, 3), ``d_a`` (10,) into the given arrays.

    Same as :func:`governors.tip.force_split` and :func:`governors.tip.acceleration_rows`.
    Returns ``False`` (arrays untouched) if the support is singular.
    """
    dx = feet[0, 0] - feet[1, 0]
    dy = feet[0, 1] - feet[1, 1]
    length = math.sqrt(dx * dx + dy * dy)
    if not length > _MIN_L:
        return False
    sx = dx / length
    sy = dy / length
    ex = -sy
    ey = sx
    d1 = sx * (feet[0, 0] - p_com[0]) + sy * (feet[0, 1] - p_com[1])
    d2 = length - d1
    for i in range(2):
        w = (d2 if i == 0 else d1) / length
        b = 3 * i
        # 0.5 s s^T + w (e e^T + z z^T)
        M[b + 0, 0] = 0.5 * sx * sx + w * ex * ex
        M[b + 0, 1] = 0.5 * sx * sy + w * ex * ey
        M[b + 0, 2] = 0.0
        M[b + 1, 0] = M[b + 0, 1]
        M[b + 1, 1] = 0.5 * sy * sy + w * ey * ey
        M[b + 1, 2] = 0.0
        M[b + 2, 0] = 0.0
        M[b + 2, 1] = 0.0
        M[b + 2, 2] = w
        r = 5 * i
        for c in range(3):
            mx = mass * M[b + 0, c]
            my = mass * M[b + 1, c]
            mz = mass * M[b + 2, c]
            J_a[r + 0, c] = mu_s * mz - mx
            J_a[r + 1, c] = mu_s * mz + mx
            J_a[r + 2, c] = mu_s * mz - my
            J_a[r + 3, c] = mu_s * mz + my
            J_a[r + 4, c] = mz
        for k in range(5):
            d_a[r + k] = -J_a[r + k, 2] * _G_Z
        d_a[r + 4] -= u_min
    return True


@_jit_inline
def constraint_rows_into(x_p, feet, K, mass, mu_s, u_min, M, J_a, d_a, J_r, d_r):
    """``J_r`` (10, 6) and ``d_r`` (10,) of :func:`governors.tip.constraint_rows`, into the given arrays.

    Returns ``False`` if the support is singular.
    """
    if not tip_rows_into(x_p[0:3], feet, mass, mu_s, u_min, M, J_a, d_a):
        return False
    for k in range(10):
        acc = d_a[k]
        for j in range(6):
            v = J_a[k, 0] * K[0, j] + J_a[k, 1] * K[1, j] + J_a[k, 2] * K[2, j]
            J_r[k, j] = v
            acc -= v * x_p[j]
        d_r[k] = acc
    return True


@_jit_inline
def _orthogonalise_row(Q, nq, R):
    """Modified Gram-Schmidt with one re-orthogonalisation pass: subtract from ``Q[nq]`` its
    projections on the orthonormal rows ``Q[0:nq]`` (twice) and return the norm of what is left.

    With ``R`` (not None), the projection coefficients are added to ``R[nq, 0:nq]``
    (which the caller zeroes). ``R = None`` compiles the version without them.
    """
    for _ in range(2):
        for q in range(nq):
            dot = 0.0
            for j in range(6):
                dot += Q[q, j] * Q[nq, j]
            for j in range(6):
                Q[nq, j] -= dot * Q[q, j]
            if R is not None:
                R[nq, q] += dot
    nrm2 = 0.0
    for j in range(6):
        nrm2 += Q[nq, j] * Q[nq, j]
    return math.sqrt(nrm2)


@_jit_inline
def erg_step_into(x_r, x_w, J_r, d_r, dt, alpha_r, alpha_t, alpha_n, Q, v, x_next, h_r):
    """Algorithm 1 (same as :func:`governors.erg.erg_update`) writing ``x_next``.

    ``Q`` (6, 6), ``v`` (6,) are scratch; ``h_r`` (10,) receives ``J_r x_r + d_r``.
    """
    min_hr = np.inf
    min_hw = np.inf
    k_min = 0
    for k in range(10):
        hr = d_r[k]
        hw = d_r[k]
        for j in range(6):
            hr += J_r[k, j] * x_r[j]
            hw += J_r[k, j] * x_w[j]
        h_r[k] = hr
        if hr < min_hr:
            min_hr = hr
        if hw < min_hw:
            min_hw = hw
            k_min = k
    e0 = x_r[0] - x_w[0]
    e1 = x_r[1] - x_w[1]
    e2 = x_r[2] - x_w[2]
    e3 = x_r[3] - x_w[3]
    e4 = x_r[4] - x_w[4]
    e5 = x_r[5] - x_w[5]
    for j in range(6):
        v[j] = 0.0
    feasible_w = min_hw >= 0.0
    feasible_r = min_hr >= 0.0
    if feasible_w or feasible_r:
        v[0] = alpha_r * e0
        v[1] = alpha_r * e1
        v[2] = alpha_r * e2
        v[3] = alpha_r * e3
        v[4] = alpha_r * e4
        v[5] = alpha_r * e5
    if feasible_w and not feasible_r:
        # orthonormal basis Q of the violated rows (modified Gram-Schmidt, re-orthogonalised)
        max_norm2 = 0.0
        for k in range(10):
            if h_r[k] < 0.0:
                nrm2 = 0.0
                for j in range(6):
                    nrm2 += J_r[k, j] * J_r[k, j]
                if nrm2 > max_norm2:
                    max_norm2 = nrm2
        tol = _RANK_RTOL * math.sqrt(max_norm2)
        nq = 0
        for k in range(10):
            if nq == 6:
                break
            if not h_r[k] < 0.0:
                continue
            for j in range(6):
                Q[nq, j] = J_r[k, j]
            nrm = _orthogonalise_row(Q, nq, None)
            if nrm > tol and nrm > 0.0:
                for j in range(6):
                    Q[nq, j] /= nrm
                nq += 1
        # v_t = alpha_t (I - Q^T Q) e
        p0, p1, p2, p3, p4, p5 = e0, e1, e2, e3, e4, e5
        for q in range(nq):
            dot = Q[q, 0] * e0 + Q[q, 1] * e1 + Q[q, 2] * e2 + Q[q, 3] * e3 + Q[q, 4] * e4 + Q[q, 5] * e5
            p0 -= dot * Q[q, 0]
            p1 -= dot * Q[q, 1]
            p2 -= dot * Q[q, 2]
            p3 -= dot * Q[q, 3]
            p4 -= dot * Q[q, 4]
            p5 -= dot * Q[q, 5]
        v[0] += alpha_t * p0
        v[1] += alpha_t * p1
        v[2] += alpha_t * p2
        v[3] += alpha_t * p3
        v[4] += alpha_t * p4
        v[5] += alpha_t * p5
    if not feasible_w and not feasible_r:
        nrm2 = 0.0
        for j in range(6):
            nrm2 += J_r[k_min, j] * J_r[k_min, j]
        if nrm2 > 0.0:
            dot = (J_r[k_min, 0] * e0 + J_r[k_min, 1] * e1 + J_r[k_min, 2] * e2
                   + J_r[k_min, 3] * e3 + J_r[k_min, 4] * e4 + J_r[k_min, 5] * e5)
            gain = alpha_n if h_r[k_min] >= min_hw else -alpha_n
            for j in range(6):
                v[j] += gain * J_r[k_min, j] * dot / nrm2
    for j in range(6):
        x_next[j] = x_w[j] + dt * v[j]


@_jit
def erg_update_fast(x_r, x_w, J_r, d_r, dt, alpha_r, alpha_t, alpha_n):
    """Compiled :func:`governors.erg.erg_update`: returns a new ``x_w`` (6,) (allocates; for tests/timing)."""
    Q = np.empty((6, 6))
    v = np.empty(6)
    x_next = np.empty(6)
    h_r = np.empty(10)
    erg_step_into(x_r, x_w, J_r, d_r, dt, alpha_r, alpha_t, alpha_n, Q, v, x_next, h_r)
    return x_next


@_jit_inline
def _eval_rows(J_r, d_r, x, h):
    """``h = J_r x + d_r``; returns ``(min h, argmin h)``."""
    best = np.inf
    arg = 0
    for k in range(10):
        acc = d_r[k]
        for j in range(6):
            acc += J_r[k, j] * x[j]
        h[k] = acc
        if acc < best:
            best = acc
            arg = k
    return best, arg


@_jit_inline
def min_norm_step_into(J_r, select, target, Q, R, t, y, delta):
    """Compiled :func:`governors.erg.min_norm_step` on the rows ``k`` with ``select[k] != 0``.

    ``target`` (10,) holds the wanted change of every row; ``Q``, ``R`` (6, 6), ``t``, ``y`` (6,) are
    scratch; the step is written to ``delta`` (6,).
    """
    nq = 0
    for k in range(10):
        if select[k] == 0.0 or nq == 6:
            continue
        row_norm2 = 0.0
        for j in range(6):
            Q[nq, j] = J_r[k, j]
            row_norm2 += J_r[k, j] * J_r[k, j]
        for q in range(nq):
            R[nq, q] = 0.0
        nrm = _orthogonalise_row(Q, nq, R)
        if nrm > _RANK_RTOL * math.sqrt(row_norm2) and nrm > 0.0:
            for j in range(6):
                Q[nq, j] /= nrm
            R[nq, nq] = nrm
            t[nq] = target[k]
            nq += 1
    for m in range(nq):
        acc = t[m]
        for q in range(m):
            acc -= R[m, q] * y[q]
        y[m] = acc / R[m, m]
    for j in range(6):
        acc = 0.0
        for q in range(nq):
            acc += Q[q, j] * y[q]
        delta[j] = acc


@_jit_inline
def recover_into(x, J_r, d_r, x_p, K, feet, mass, u_min, h, x_c, active, Q, R, t, y, delta):
    """Compiled :func:`governors.erg.recover_feasibility` (in place on ``x``); returns the status code.

    ``h``, ``active`` (10,) and ``Q``, ``R``, ``t``, ``y``, ``delta``, ``x_c`` are scratch. The interior
    point is :func:`governors.erg.interior_acceleration` mapped through ``x_c = x_p + K^T (K K^T)^{-1} a_c``
    (the pseudo-inverse of a full-row-rank ``K``).
    """
    min_h, _ = _eval_rows(J_r, d_r, x, h)
    if min_h >= 0.0:
        return 0
    for _ in range(_PASSES):
        for k in range(10):
            active[k] = 1.0 if h[k] < 0.0 else 0.0  # the rows violated now
            h[k] = _MARGIN - h[k]  # wanted change of each row
        min_norm_step_into(J_r, active, h, Q, R, t, y, delta)
        for j in range(6):
            x[j] += delta[j]
        min_h, _ = _eval_rows(J_r, d_r, x, h)
        if min_h >= 0.0:
            return 1
    # interior acceleration a_c = [0, 0, a_z]
    dx = feet[0, 0] - feet[1, 0]
    dy = feet[0, 1] - feet[1, 1]
    length = math.sqrt(dx * dx + dy * dy)
    d1 = (dx * (feet[0, 0] - x_p[0]) + dy * (feet[0, 1] - x_p[1])) / length
    d2 = length - d1
    d_min = min(d1, d2)
    if not d_min > 1e-9 * length:
        return 2
    force_z = max(-mass * _G_Z, 2.0 * u_min * length / d_min)
    a_z = force_z / mass + _G_Z
    # y = (K K^T)^{-1} [0, 0, a_z]: third column of the inverse times a_z (cofactors)
    g00 = g01 = g02 = g11 = g12 = g22 = 0.0
    for j in range(6):
        g00 += K[0, j] * K[0, j]
        g01 += K[0, j] * K[1, j]
        g02 += K[0, j] * K[2, j]
        g11 += K[1, j] * K[1, j]
        g12 += K[1, j] * K[2, j]
        g22 += K[2, j] * K[2, j]
    c02 = g01 * g12 - g02 * g11
    c12 = -(g00 * g12 - g02 * g01)
    c22 = g00 * g11 - g01 * g01
    det = g00 * (g11 * g22 - g12 * g12) - g01 * (g01 * g22 - g12 * g02) + g02 * c02
    scale = max(g00, g11, g22)
    if not abs(det) > 1e-12 * scale * scale * scale:
        return 2
    y0 = c02 * a_z / det
    y1 = c12 * a_z / det
    y2 = c22 * a_z / det
    for j in range(6):
        x_c[j] = x_p[j] + K[0, j] * y0 + K[1, j] * y1 + K[2, j] * y2
    # h at x_c and the largest lam keeping every row >= margin
    lam = 1.0
    for r in range(10):
        hc = d_r[r]
        for j in range(6):
            hc += J_r[r, j] * x_c[j]
        if not hc > _MARGIN:
            return 2
        if h[r] < _MARGIN:
            cand = (hc - _MARGIN) / (hc - h[r])
            if cand < lam:
                lam = cand
    for j in range(6):
        x[j] = x_c[j] + lam * (x[j] - x_c[j])
    return 1


@_jit_inline
def _hold_last(work, out, grf):
    """Fallback outputs: ``a`` = the last good ``a``, ``x_w`` held, everything else NaN."""
    for i in range(3):
        out[i] = work[_LAST, i]
    for j in range(6):
        out[3 + j] = work[1, j]
    for i in range(9, 35):
        out[i] = np.nan
    for i in range(2):
        for j in range(3):
            grf[i, j] = np.nan


def _signatures() -> list:
    """Explicit signatures of :func:`erg_command`: numba then never compiles a new version for other
    argument types (a wrong ``ndim``, a list, ``None``): it raises ``TypeError`` at once, which the
    enforcer turns into a flagged fallback. Two exact matches (the harness's read-only ``K``, and a
    writable one: no conversion cost) and a read-only any-layout catch-all for the four inputs."""
    f8 = nb.types.float64
    c1, c2 = nb.types.Array(f8, 1, "C"), nb.types.Array(f8, 2, "C")
    c2_ro = nb.types.Array(f8, 2, "C", readonly=True)
    a1_ro, a2_ro = nb.types.Array(f8, 1, "A", readonly=True), nb.types.Array(f8, 2, "A", readonly=True)
    outputs = (c2, c1, c2, f8, f8, f8, f8)
    return [nb.types.int64(*inputs, *outputs) for inputs in ((c1, c1, c2, c2_ro), (c1, c1, c2, c2),
                                                              (a1_ro, a1_ro, a2_ro, a2_ro))]


@nb.njit(_signatures(), cache=True, nogil=True, boundscheck=False)
def erg_command(x_p, x_r, feet, K, work, out, grf, mass, mu_s, u_min, dt):
    """One enforcer step: rows, Algorithm 1, optional recovery, ``a``, TIP GRF, ``h_r``, ``h_w``.

    Updates ``work[1]`` (``x_w``), fills ``out`` and ``grf`` (2, 3) (the same forces as ``out[9:15]``; a
    separate array because a ``reshape`` view costs 0.1-0.2 us in Python) (layout in the module docstring) and returns the
    status code of :data:`governors.erg.STATUS_NAMES`. Allocates nothing. Invalid or non-finite
    inputs (checked first, before any element is read) and a non-finite result return
    :data:`CODE_INVALID`, :data:`CODE_NON_FINITE` or :data:`CODE_NON_FINITE_RESULT` with ``x_w`` held
    and ``a`` the last good one (zero before the first).

    Raises ``ValueError`` if ``work`` or ``out`` is smaller than its layout (the kernel runs without
    bounds checks, so this is checked once here).
    """
    if out.shape[0] < OUT_SIZE or work.shape[0] < WORK_SHAPE[0] or work.shape[1] != WORK_SHAPE[1]:
        raise ValueError("erg_command: work must have shape WORK_SHAPE and out at least OUT_SIZE entries")
    x_w = work[1]
    valid = obs_code(x_p, x_r, feet, K, mass, mu_s, u_min, dt)
    if valid != _VALID_OK:
        _hold_last(work, out, grf)
        return CODE_INVALID if valid == _VALID_INVALID else CODE_NON_FINITE
    J_r = work[_J_R:_J_A]
    J_a = work[_J_A:_M, 0:3]
    M = work[_M:_Q, 0:3]
    Q = work[_Q:_V]
    v = work[_V]
    x_c = work[_XC]
    x_n = work[_XN]
    d_r = out[35:45]
    d_a = out[45:55]
    h = out[55:65]
    if not constraint_rows_into(x_p, feet, K, mass, mu_s, u_min, M, J_a, d_a, J_r, d_r):
        for i in range(3):
            acc = 0.0
            for j in range(6):
                acc += K[i, j] * (x_w[j] - x_p[j])
            out[i] = acc
        for j in range(6):
            out[3 + j] = x_w[j]
        for i in range(9, 35):
            out[i] = np.nan
        for i in range(2):
            for j in range(3):
                grf[i, j] = np.nan
        return 3
    h_r = out[15:25]
    erg_step_into(x_r, x_w, J_r, d_r, dt, work[0, 0], work[0, 1], work[0, 2], Q, v, x_n, h_r)
    status = 0
    if work[0, 3] != 0.0:
        min_h, _ = _eval_rows(J_r, d_r, x_n, h)
        if min_h < 0.0:  # only then pay for the call (16 array arguments cost ~0.2 us even when it returns at once)
            status = recover_into(x_n, J_r, d_r, x_p, K, feet, mass, u_min, h, x_c, out[65:75], Q,
                                  work[_R:_T], work[_T], work[_Y], v)
    check = 0.0
    for j in range(6):
        check += x_n[j] * 0.0
    for i in range(3):
        acc = 0.0
        for j in range(6):
            acc += K[i, j] * (x_n[j] - x_p[j])
        out[i] = acc
        check += acc * 0.0
    if check != 0.0:  # finite inputs can still overflow (e.g. 1e300 gains): keep x_w, fall back
        _hold_last(work, out, grf)
        return CODE_NON_FINITE_RESULT
    for j in range(6):
        x_w[j] = x_n[j]
        out[3 + j] = x_n[j]
    for i in range(3):
        work[_LAST, i] = out[i]
    # TIP GRF at the applied reference: u_i = M_i m (a - g)
    f0 = mass * out[0]
    f1 = mass * out[1]
    f2 = mass * (out[2] - _G_Z)
    for r in range(6):
        u = M[r, 0] * f0 + M[r, 1] * f1 + M[r, 2] * f2
        out[9 + r] = u
        grf[r // 3, r % 3] = u
    for k in range(10):
        hw = d_r[k]
        for j in range(6):
            hw += J_r[k, j] * x_n[j]
        out[25 + k] = hw
    return status
