"""Compiled (numba) ERG: the TIP rows, Algorithm 1 and the ``erg_recover`` correction in one call.

The readable reference is :mod:`governors.erg` (update law) and :mod:`governors.tip` (rows); the
TIP rows come from :mod:`governors.tip_fast` (the one compiled TIP kernel, inlined here), the
tolerances, status codes and buffer layout from :mod:`governors.erg_constants`; the tests compare
every function here with its reference. The design is driven by the per-call budget (3 us for a
whole ``command``, including the rows): Python-side overhead of a numba call grows with the number
of array arguments (about 80 ns each here) and with arrays it allocates and returns, so the enforcer
makes **one** call per step, passes one ``work`` array (gains, mode, ``x_w``, scratch) and one fresh
output array, and the kernel allocates nothing.

Layouts (declared once, as :class:`plant.layout.Layout` s, in :mod:`governors.erg_constants`; every offset here
is bound from that declaration)
-------
``work`` (float64, shape :data:`WORK_SHAPE` = (125, 6), kept by the enforcer): the rows of
:data:`~governors.erg_constants.ERG_WORK`: ``gains`` (``alpha_r, alpha_t, alpha_n`` [1/s],
recover flag 0/1), ``x_w`` (in/out), ``J_r`` (48 rows: room for the 16-face pyramid, the force bound and the
workspace block, :mod:`governors.erg_rows_fast`; the first ``R = 2 (F + 1 + n_bound)`` are used here, 10 for
the paper's four faces), ``J_a`` (48, columns 0-2), the force split
``M`` (6, columns 0-2), the Gram-Schmidt basis ``Q`` (6), ``v``, ``x_c``, ``x_next``, the
triangular factor ``R`` (6) of the recovery's min-norm step, its ``targets`` and solution ``y``, and
``last_a`` (columns 0-2): the last good ``a`` [m/s^2], the fallback of a call whose inputs are
invalid (:func:`governors.validate.obs_code`, inlined: checked before any element is read) or whose
result is not finite, and ``frame`` (3, columns 0-2): the ground plane's contact frame the pyramids are
aligned with (:func:`set_surface`, the identity on level ground). Two-dimensional so that every block is a plain
slice: a ``reshape`` inside the kernel costs about 30 ns each.
``out`` (float64, :data:`OUT_SIZE` = 304, fresh every call): the entries of
:data:`~governors.erg_constants.ERG_OUT`: ``a`` (3) [m/s^2], ``x_w`` (6) [m, m/s], the TIP
``grf`` (2, 3) [N], ``h_r`` (48) [N], ``h_w`` (48) [N] (the first ``R`` entries used), then scratch:
``d_r``, ``d_a``, ``h`` and the recovery's active-row flags (48 each), and last the number of min-norm passes the
recovery used (0 when it was not needed, ``RECOVER_PASSES + 1`` when it took the ray step).

The null-space projector ``sum_k n_k n_k^T`` over an orthonormal basis of ``null(C_r)`` equals
``I - Q^T Q`` for an orthonormal basis ``Q`` of the row space of ``C_r``; the kernel builds ``Q`` by
modified Gram-Schmidt with one re-orthogonalisation pass and the rank tolerance
:data:`governors.erg_constants.RANK_RTOL` (a residual ``<= RANK_RTOL * max row norm`` is dependent),
instead of the reference's SVD.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import tip_fast
from .compile_once import compile_once
from .erg_constants import (
    ERG_OUT,
    ERG_WORK,
    INTERIOR_RTOL,
    OUT_SIZE,
    RANK_RTOL,
    RECOVER_MARGIN_N,
    RECOVER_PASSES,
    STATUS_INFEASIBLE_ROWS,
    STATUS_INVALID_INPUT,
    STATUS_MODEL_INFEASIBLE,
    STATUS_NON_FINITE_INPUT,
    STATUS_NON_FINITE_RESULT,
    STATUS_OK,
    STATUS_RECOVERED,
    STATUS_SINGULAR_SUPPORT,
    WORK_SHAPE,
)
from .tip import GRAVITY_Z_MPS2
from .tip_fast import apply_split_into, support_line
from .validate import INVALID as _VALID_INVALID
from .validate import OK as _VALID_OK
from .validate import obs_code

__all__ = ["OUT_SIZE", "WORK_SHAPE", "new_work", "signature", "command_kernel", "erg_command", "erg_command_inline",
           "erg_command_bound", "bound_signature", "bound_command_kernel", "erg_update_fast", "erg_step_into",
           "min_norm_step_into", "recover_into", "recover_bound_into"]

# The first row (and one past the last) of the blocks of work, the first entry (and one past the last) of those
# of out: ints bound from the declarations, which numba freezes into compile-time constants.
_W_GAINS, _W_X_W, _W_J_R, _W_J_A = (ERG_WORK.offset(name) for name in ("gains", "x_w", "J_r", "J_a"))
_W_M, _W_M_END, _W_Q, _W_Q_END = ERG_WORK.offset("M"), ERG_WORK.end("M"), ERG_WORK.offset("Q"), ERG_WORK.end("Q")
_W_V, _W_X_C, _W_X_NEXT = (ERG_WORK.offset(name) for name in ("v", "x_c", "x_next"))
_W_R, _W_R_END = ERG_WORK.offset("R"), ERG_WORK.end("R")
_W_TARGETS, _W_Y, _W_LAST_A = (ERG_WORK.offset(name) for name in ("targets", "y", "last_a"))
_W_FRAME, _W_FRAME_END = ERG_WORK.offset("frame"), ERG_WORK.end("frame")
_O_A, _O_X_W, _O_GRF, _O_GRF_END = ERG_OUT.offset("a"), ERG_OUT.offset("x_w"), ERG_OUT.offset("grf"), ERG_OUT.end("grf")
_O_H_R, _O_H_R_END = ERG_OUT.offset("h_r"), ERG_OUT.end("h_r")
_O_H_W, _O_H_W_END = ERG_OUT.offset("h_w"), ERG_OUT.end("h_w")
_O_D_R, _O_D_A, _O_H, _O_ACTIVE = (ERG_OUT.offset(name) for name in ("d_r", "d_a", "h", "active"))
_O_RECOVER_PASSES = ERG_OUT.offset("recover_passes")

_G_Z = GRAVITY_Z_MPS2
_RANK_RTOL = RANK_RTOL
_MARGIN = RECOVER_MARGIN_N
_PASSES = RECOVER_PASSES

_jit = nb.njit(cache=True, nogil=True, boundscheck=False)
_jit_inline = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")
"""For the helpers of ``erg_command``'s common path (Algorithm 1 and its rows): a numba-level call passes every
array as a struct with a reference-count increment/decrement, about 0.2 us for a dozen arrays; inlining removes it.
The fallbacks (holding the last command, the recovery's least-norm steps, NaN predictions) are calls (``_jit``):
they run only on a bad or infeasible step, and inlining them (each at every place it is taken) doubled the kernel's
compile time (39 s instead of 23 s on an AMD EPYC core, paid by every fresh machine)."""


def new_work(alpha_r: float, alpha_t: float, alpha_n: float, recover: bool) -> np.ndarray:
    """A zeroed ``work`` array with the gains and mode set (``x_w`` = 0)."""
    work = np.zeros(WORK_SHAPE)
    work[_W_GAINS, 0:4] = (alpha_r, alpha_t, alpha_n, 1.0 if recover else 0.0)
    work[_W_FRAME:_W_FRAME_END, 0:3] = np.eye(3)  # level ground until set_surface says otherwise
    return work


def set_surface(work: np.ndarray, normal: np.ndarray) -> None:
    """Align the pyramids of ``work``'s kernel with the ground plane of unit ``normal`` (3,) (its contact frame,
    :func:`governors.tip.surface_frame`; exactly the identity for level ground)."""
    from . import tip

    work[_W_FRAME:_W_FRAME_END, 0:3] = tip.surface_frame(normal)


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
def _violated_basis_into(J_r, h_r, Q):
    """An orthonormal basis of the violated rows (``h_r < 0``) of ``J_r`` into the first rows of ``Q`` (modified
    Gram-Schmidt, re-orthogonalised, rank tolerance :data:`~governors.erg_constants.RANK_RTOL` relative to the
    largest violated row); returns its size ``nq`` (<= 6)."""
    max_norm2 = 0.0
    for k in range(J_r.shape[0]):
        if h_r[k] < 0.0:
            nrm2 = 0.0
            for j in range(6):
                nrm2 += J_r[k, j] * J_r[k, j]
            if nrm2 > max_norm2:
                max_norm2 = nrm2
    tol = _RANK_RTOL * math.sqrt(max_norm2)
    nq = 0
    for k in range(J_r.shape[0]):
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
    return nq


@_jit_inline
def _add_tangential(Q, nq, e0, e1, e2, e3, e4, e5, alpha_t, v):
    """``v += alpha_t (I - Q^T Q) e``: the error ``e`` projected on the null space of the first ``nq`` rows of
    ``Q`` (sliding along the boundary)."""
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


@_jit_inline
def _add_normal(J_r, h_r, k_min, min_hw, e0, e1, e2, e3, e4, e5, alpha_n, v):
    """``v += +-alpha_n n (n . e) / |n|^2`` along the row ``n = J_r[k_min]`` most violated at ``x_w`` (toward the
    boundary when the target is no worse on that row, back otherwise)."""
    nrm2 = 0.0
    for j in range(6):
        nrm2 += J_r[k_min, j] * J_r[k_min, j]
    if nrm2 > 0.0:
        dot = (J_r[k_min, 0] * e0 + J_r[k_min, 1] * e1 + J_r[k_min, 2] * e2
               + J_r[k_min, 3] * e3 + J_r[k_min, 4] * e4 + J_r[k_min, 5] * e5)
        gain = alpha_n if h_r[k_min] >= min_hw else -alpha_n
        for j in range(6):
            v[j] += gain * J_r[k_min, j] * dot / nrm2


@_jit_inline
def erg_step_into(x_r, x_w, J_r, d_r, dt, alpha_r, alpha_t, alpha_n, Q, v, x_next, h_r):
    """Algorithm 1 (same as :func:`governors.erg.erg_update`) writing ``x_next``.

    ``Q`` (6, 6), ``v`` (6,) are scratch; ``h_r`` (10,) receives ``J_r x_r + d_r``. The rate ``v`` is
    ``alpha_r e`` (``e = x_r - x_w``) when ``x_w`` or ``x_r`` is feasible, plus the tangential term
    (:func:`_add_tangential`) when only ``x_w`` is, and the normal term alone (:func:`_add_normal`) when
    neither is. Those branches are the named steps; the common path (the row values) is written out here, as in
    :func:`erg_command`'s body, because an inlined step costs a reference-count increment and decrement per array
    it takes.
    """
    min_hr = np.inf  # the row values at x_r and x_w, their minima, the row of the least at x_w
    min_hw = np.inf
    k_min = 0
    for k in range(J_r.shape[0]):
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
        nq = _violated_basis_into(J_r, h_r, Q)
        _add_tangential(Q, nq, e0, e1, e2, e3, e4, e5, alpha_t, v)
    if not feasible_w and not feasible_r:
        _add_normal(J_r, h_r, k_min, min_hw, e0, e1, e2, e3, e4, e5, alpha_n, v)
    for j in range(6):
        x_next[j] = x_w[j] + dt * v[j]


@_jit
def erg_update_fast(x_r, x_w, J_r, d_r, dt, alpha_r, alpha_t, alpha_n):
    """Compiled :func:`governors.erg.erg_update`: returns a new ``x_w`` (6,) (allocates; for tests/timing)."""
    Q = np.empty((6, 6))
    v = np.empty(6)
    x_next = np.empty(6)
    h_r = np.empty(J_r.shape[0])
    erg_step_into(x_r, x_w, J_r, d_r, dt, alpha_r, alpha_t, alpha_n, Q, v, x_next, h_r)
    return x_next


@_jit_inline
def _eval_rows(J_r, d_r, x, h):
    """``h = J_r x + d_r``; returns ``(min h, argmin h)``."""
    best = np.inf
    arg = 0
    for k in range(J_r.shape[0]):
        acc = d_r[k]
        for j in range(6):
            acc += J_r[k, j] * x[j]
        h[k] = acc
        if acc < best:
            best = acc
            arg = k
    return best, arg


@_jit
def min_norm_step_into(J_r, select, target, Q, R, t, y, delta):
    """Compiled :func:`governors.erg.min_norm_step` on the rows ``k`` with ``select[k] != 0``.

    ``target`` (10,) holds the wanted change of every row; ``Q``, ``R`` (6, 6), ``t``, ``y`` (6,) are
    scratch; the step is written to ``delta`` (6,).
    """
    nq = 0
    for k in range(J_r.shape[0]):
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


@_jit
def recover_into(x, J_r, d_r, x_p, K, feet, mass, u_min, h, x_c, active, Q, R, t, y, delta):
    """:func:`recover_bound_into` without the force bound (the rows of the paper)."""
    return recover_bound_into(x, J_r, d_r, x_p, K, feet, mass, u_min, h, x_c, active, Q, R, t, y, delta, feet,
                              math.inf)


@_jit
def _interior_force_z(force_z, u_min, length, d1, d2, feet, hips, f_max):
    """The net vertical force of the recovery's interior point with the force bound ``f_max`` [N] (twin of the
    bound branch of :func:`governors.erg.interior_acceleration`): ``force_z`` if it keeps every leg's axial force
    below ``f_max``, else the middle of the open interval the unilateral and bound rows leave; NaN if empty."""
    cap = math.inf
    for i in range(2):
        share = d2 / length if i == 0 else d1 / length
        _, _, nz = tip_fast.leg_axis(feet, hips, i)
        if share * nz > 0.0:
            cap = min(cap, f_max / (share * nz))
    if force_z < cap:
        return force_z
    low = u_min * length / min(d1, d2)
    return 0.5 * (low + cap) if low < cap else math.nan


@_jit
def recover_bound_into(x, J_r, d_r, x_p, K, feet, mass, u_min, h, x_c, active, Q, R, t, y, delta, hips, f_max):
    """Compiled :func:`governors.erg.recover_feasibility` (in place on ``x``); returns ``(status code, passes)``.
    ``hips`` (2, 3), ``f_max`` [N]: the force bound (off with ``f_max = inf``), which caps the interior point's
    vertical load (:func:`_interior_force_z`).

    ``passes`` counts the min-norm passes made (0 if ``x`` was feasible); ``RECOVER_PASSES + 1`` means the
    ray step toward the interior point was tried as well. ``h``, ``active`` (10,) and ``Q``, ``R``, ``t``,
    ``y``, ``delta``, ``x_c`` are scratch. The interior point is :func:`governors.erg.interior_acceleration`
    mapped through ``x_c = x_p + K^T (K K^T)^{-1} a_c`` (the pseudo-inverse of a full-row-rank ``K``).
    """
    min_h, _ = _eval_rows(J_r, d_r, x, h)
    if min_h >= 0.0:
        return STATUS_OK, 0
    for p in range(_PASSES):
        for k in range(J_r.shape[0]):
            active[k] = 1.0 if h[k] < 0.0 else 0.0  # the rows violated now
            h[k] = _MARGIN - h[k]  # wanted change of each row
        min_norm_step_into(J_r, active, h, Q, R, t, y, delta)
        for j in range(6):
            x[j] += delta[j]
        min_h, _ = _eval_rows(J_r, d_r, x, h)
        if min_h >= 0.0:
            return STATUS_RECOVERED, p + 1
    ray = _PASSES + 1
    # interior acceleration a_c = [0, 0, a_z] (the rows were built, so the support is not singular)
    _, length, _, _, d1, d2 = support_line(x_p, feet)
    d_min = min(d1, d2)
    if not d_min > INTERIOR_RTOL * length:
        return STATUS_MODEL_INFEASIBLE, ray
    force_z = max(-mass * _G_Z, 2.0 * u_min * length / d_min)
    if math.isfinite(f_max):
        force_z = _interior_force_z(force_z, u_min, length, d1, d2, feet, hips, f_max)
        if not math.isfinite(force_z):
            return STATUS_MODEL_INFEASIBLE, ray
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
        return STATUS_MODEL_INFEASIBLE, ray
    y0 = c02 * a_z / det
    y1 = c12 * a_z / det
    y2 = c22 * a_z / det
    for j in range(6):
        x_c[j] = x_p[j] + K[0, j] * y0 + K[1, j] * y1 + K[2, j] * y2
    # h at x_c and the largest lam keeping every row >= margin
    lam = 1.0
    for r in range(J_r.shape[0]):
        hc = d_r[r]
        for j in range(6):
            hc += J_r[r, j] * x_c[j]
        if not hc > _MARGIN:
            return STATUS_MODEL_INFEASIBLE, ray
        if h[r] < _MARGIN:
            cand = (hc - _MARGIN) / (hc - h[r])
            if cand < lam:
                lam = cand
    for j in range(6):
        x[j] = x_c[j] + lam * (x[j] - x_c[j])
    return STATUS_RECOVERED, ray


@_jit
def _nan_predictions(out, grf):
    """The predicted outputs (``grf``, ``h_r``, ``h_w`` of ``out``, and ``grf``) set to NaN."""
    for i in range(_O_GRF, _O_GRF_END):
        out[i] = np.nan
    for i in range(_O_H_R, _O_H_R_END):
        out[i] = np.nan
    for i in range(_O_H_W, _O_H_W_END):
        out[i] = np.nan
    for i in range(2):
        for j in range(3):
            grf[i, j] = np.nan


@_jit
def _hold_last(work, out, grf):
    """Fallback outputs: ``a`` = the last good ``a``, ``x_w`` held, the predictions NaN."""
    for i in range(3):
        out[_O_A + i] = work[_W_LAST_A, i]
    for j in range(6):
        out[_O_X_W + j] = work[_W_X_W, j]
    _nan_predictions(out, grf)


def signature() -> nb.core.typing.Signature:
    """The one signature of :func:`erg_command` (what :func:`command_kernel` compiles): the five inputs
    ``x_p``, ``x_r``, ``feet``, ``K``, ``faces`` read-only C-contiguous float64 (a writable C array converts to
    it at no compile: the harness's writable buffer views, its read-only ``K`` and face table, a caller's own
    arrays all take this one version), ``work``, ``out``, ``grf`` writable C-contiguous float64, the four
    scalars float64. One signature is ~30 CPU s of compile on a fresh machine; three (the exact matches of a
    writable and a read-only ``K`` and an any-layout catch-all) were compiled at every import before."""
    f8 = nb.types.float64
    c1, c2 = nb.types.Array(f8, 1, "C"), nb.types.Array(f8, 2, "C")
    c1_ro, c2_ro = nb.types.Array(f8, 1, "C", readonly=True), nb.types.Array(f8, 2, "C", readonly=True)
    return nb.types.int64(c1_ro, c1_ro, c2_ro, c2_ro, c2_ro, c2, c1, c2, f8, f8, f8, f8)


def command_kernel():
    """:func:`erg_command` with its one :func:`signature` compiled (or loaded from the numba cache) and no other
    compile allowed: numba then never compiles a new version for other argument types (a wrong ``ndim``, a
    non-contiguous view, a list, ``None``): it raises ``TypeError`` at once (type checks in numba's C
    dispatcher, nothing added to the call), which the enforcer turns into a converted retry or a flagged
    fallback. Compiled at the first call of this function (the ERG enforcer's construction), not at the
    import of this module, which every command and the test collection pay."""
    return compile_once(erg_command, signature())


@_jit
def _hold_reference(K, x_w, x_p, out, grf):
    """Singular-support outputs: ``x_w`` held, ``a = K (x_w - x_p)``, the predictions NaN."""
    for i in range(3):
        acc = 0.0
        for j in range(6):
            acc += K[i, j] * (x_w[j] - x_p[j])
        out[_O_A + i] = acc
    for j in range(6):
        out[_O_X_W + j] = x_w[j]
    _nan_predictions(out, grf)


# The steps of the common path are written out in _erg_command_body, in commented blocks, and only the fallbacks
# (taken on a bad call) are functions of their own: an inlined step on the common path costs the kernel a
# reference-count increment and decrement per array it takes, and the common path split into six named steps made
# it about 60 ns (15 %) slower (medians of `grfbench time --kernel`, interleaved). One body serves every face
# table: a second copy specialised to the paper's four faces as a compiled constant was tried (0.45 instead of
# 0.59 us) and removed, because it doubled the kernel's compile time, which a fresh machine pays on the first
# import (docs/embedded.md).
@_jit_inline
def _erg_command_body(x_p, x_r, feet, K, faces, work, out, grf, mass, mu_s, u_min, dt, hips, f_max):
    """The body of :func:`erg_command` (after its size check), inlined there: the observation checked, the TIP
    rows, Algorithm 1, the optional recovery, ``a``, and the predictions at the accepted ``x_w``. ``hips`` (2, 3)
    and ``f_max`` [N]: the force bound (:func:`erg_command_bound`; off, ``hips`` not read, with ``f_max = inf``)."""
    x_w = work[_W_X_W]
    out[_O_RECOVER_PASSES] = 0.0
    valid = obs_code(x_p, x_r, feet, K, mass, mu_s, u_min, dt)
    if valid == _VALID_OK and not (tip_fast.faces_ok(faces) and tip_fast.bound_ok(hips, f_max)):
        valid = _VALID_INVALID
    if valid != _VALID_OK:
        _hold_last(work, out, grf)
        return STATUS_INVALID_INPUT if valid == _VALID_INVALID else STATUS_NON_FINITE_INPUT
    F = work[_W_FRAME:_W_FRAME_END, 0:3]
    if math.isfinite(f_max) and tip_fast.bound_conflict_into(feet, hips, mu_s, mu_s, u_min, f_max, faces, F):
        _hold_last(work, out, grf)  # the rows admit no force at a foot
        return STATUS_INFEASIBLE_ROWS
    n_rows = 2 * (faces.shape[0] + 1 + (1 if math.isfinite(f_max) else 0))  # the TIP rows (into work and out)
    J_r = work[_W_J_R:_W_J_R + n_rows]
    J_a = work[_W_J_A:_W_J_A + n_rows, 0:3]
    M = work[_W_M:_W_M_END, 0:3]
    Q = work[_W_Q:_W_Q_END]
    v = work[_W_V]
    x_c = work[_W_X_C]
    x_n = work[_W_X_NEXT]
    d_r = out[_O_D_R:_O_D_R + n_rows]
    d_a = out[_O_D_A:_O_D_A + n_rows]
    h = out[_O_H:_O_H + n_rows]
    if not tip_fast.constraint_rows_bound_into(x_p, feet, hips, K, mass, mu_s, mu_s, u_min, f_max, faces, M, J_a, d_a,
                                               J_r, d_r, F):
        _hold_reference(K, x_w, x_p, out, grf)
        return STATUS_SINGULAR_SUPPORT
    # Algorithm 1, then the recovery (erg_recover) when the new x_w violates a row
    h_r = out[_O_H_R:_O_H_R + n_rows]
    g = _W_GAINS
    erg_step_into(x_r, x_w, J_r, d_r, dt, work[g, 0], work[g, 1], work[g, 2], Q, v, x_n, h_r)
    status = STATUS_OK
    passes = 0
    if work[g, 3] != 0.0:
        min_h, _ = _eval_rows(J_r, d_r, x_n, h)
        if min_h < 0.0:  # only then pay for the call (16 array arguments cost ~0.2 us even when it returns at once)
            status, passes = recover_bound_into(x_n, J_r, d_r, x_p, K, feet, mass, u_min, h, x_c,
                                                out[_O_ACTIVE:_O_ACTIVE + n_rows], Q, work[_W_R:_W_R_END],
                                                work[_W_TARGETS], work[_W_Y], v, hips, f_max)
    out[_O_RECOVER_PASSES] = passes
    # a = K (x_n - x_p), and the finiteness of x_n and a
    check = 0.0
    for j in range(6):
        check += x_n[j] * 0.0
    for i in range(3):
        acc = 0.0
        for j in range(6):
            acc += K[i, j] * (x_n[j] - x_p[j])
        out[_O_A + i] = acc
        check += acc * 0.0
    if check != 0.0:  # finite inputs can still overflow (e.g. 1e300 gains): keep x_w, fall back
        _hold_last(work, out, grf)
        return STATUS_NON_FINITE_RESULT
    # accepted: x_w = x_n, the last good a; then the TIP GRF at x_w, u = M m (a - g), and the row values there
    for j in range(6):
        x_w[j] = x_n[j]
        out[_O_X_W + j] = x_n[j]
    for i in range(3):
        work[_W_LAST_A, i] = out[_O_A + i]
    u = out[_O_GRF:_O_GRF_END]
    a0 = _O_A
    apply_split_into(M, mass * out[a0], mass * out[a0 + 1], mass * (out[a0 + 2] - _G_Z), u)
    if F[2, 2] != 1.0:  # on a slope M is in the surface frame: the forces back to the world, F^T u_i
        for i in range(2):
            b = 3 * i
            s0, s1, s2 = u[b], u[b + 1], u[b + 2]
            for c in range(3):
                u[b + c] = F[0, c] * s0 + F[1, c] * s1 + F[2, c] * s2
    for r in range(6):
        grf[r // 3, r % 3] = u[r]
    for k in range(n_rows):
        hw = d_r[k]
        for j in range(6):
            hw += J_r[k, j] * x_n[j]
        out[_O_H_W + k] = hw
    return status


@_jit
def erg_command(x_p, x_r, feet, K, faces, work, out, grf, mass, mu_s, u_min, dt):
    """One enforcer step: rows, Algorithm 1, optional recovery, ``a``, TIP GRF, ``h_r``, ``h_w``.

    ``faces`` (F, 3) is the friction pyramid (:func:`governors.tip.pyramid_faces`; the rows are
    ``R = 2 (F + 1)``, 10 for the paper's four faces, and fill the first ``R`` entries of each row block).

    Updates the ``x_w`` row of ``work``, fills ``out`` and ``grf`` (2, 3) (the same forces as the
    ``grf`` block of ``out``; a separate array because a ``reshape`` view costs 0.1-0.2 us in Python)
    (layout in the module docstring) and returns the status code of
    :data:`governors.erg_constants.STATUS_NAMES`. Allocates nothing. Invalid or non-finite inputs
    (checked first, before any element is read) and a non-finite result return
    :data:`~governors.erg_constants.STATUS_INVALID_INPUT`,
    :data:`~governors.erg_constants.STATUS_NON_FINITE_INPUT` or
    :data:`~governors.erg_constants.STATUS_NON_FINITE_RESULT` with ``x_w`` held and ``a`` the last
    good one (zero before the first); a singular support returns
    :data:`~governors.erg_constants.STATUS_SINGULAR_SUPPORT` with ``x_w`` held and ``a = K (x_w - x_p)``.

    Raises ``ValueError`` if ``work`` or ``out`` is smaller than its layout (the kernel runs without
    bounds checks, so this is checked once here). Compiled lazily: call it as :func:`command_kernel` ``()``, which
    compiles its one :func:`signature` and refuses other argument types with ``TypeError``.
    """
    if out.shape[0] < OUT_SIZE or work.shape[0] < WORK_SHAPE[0] or work.shape[1] != WORK_SHAPE[1]:
        raise ValueError("erg_command: work must have shape WORK_SHAPE and out at least OUT_SIZE entries")
    return _erg_command_body(x_p, x_r, feet, K, faces, work, out, grf, mass, mu_s, u_min, dt, feet, math.inf)


@_jit
def erg_command_bound(x_p, x_r, feet, K, faces, work, out, grf, mass, mu_s, u_min, dt, hips, f_max):
    """:func:`erg_command` with the force-bound rows (``[model] constraints`` with ``"force_bound"``): ``hips``
    (2, 3) the stance legs' hips [m], ``f_max`` the bound [N]; ``R = 2 (F + 2)`` rows (faces, unilateral, bound per
    foot). A kernel of its own (:func:`bound_command_kernel`), compiled only for a run with the bound, so that the
    paper's rows keep their one compiled version."""
    if out.shape[0] < OUT_SIZE or work.shape[0] < WORK_SHAPE[0] or work.shape[1] != WORK_SHAPE[1]:
        raise ValueError("erg_command: work must have shape WORK_SHAPE and out at least OUT_SIZE entries")
    return _erg_command_body(x_p, x_r, feet, K, faces, work, out, grf, mass, mu_s, u_min, dt, hips, f_max)


def bound_signature() -> nb.core.typing.Signature:
    """The one signature of :func:`erg_command_bound`: :func:`signature`'s, then ``hips`` (read-only C float64,
    2-D) and ``f_max`` (float64)."""
    f8 = nb.types.float64
    base = signature().args
    return nb.types.int64(*base, nb.types.Array(f8, 2, "C", readonly=True), f8)


def bound_command_kernel():
    """:func:`erg_command_bound` with its one :func:`bound_signature` compiled (or loaded from the cache)."""
    return compile_once(erg_command_bound, bound_signature())


erg_command_inline = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")(erg_command.py_func)
"""The same function as :func:`erg_command`, inlined into a compiled caller (the kernel timing's loop,
bench/timing/kernel_loops.py) instead of called: a numba-level call passes each of its seven arrays with a
reference-count increment and decrement, a cost an embedded build of the step does not have. Without
:func:`command_kernel`'s one signature (the compiled caller's types are fixed)."""
