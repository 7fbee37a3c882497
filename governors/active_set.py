"""Compiled Goldfarb-Idnani dual active-set method shared by ``qp`` and ``mpc`` (``gi_numba`` backends).

Problem, for a positive definite ``H`` given by its inverse ``Hi = H^-1`` (n, n), ``n = 3 S``:

.. code-block:: text

    minimise    1/2 w'Hw + f'w
    subject to  J[k, r] . w[3k:3k+3] + d[k, r] >= 0,   k = 0..S-1 (blocks), r = 0..R-1 (rows per block)

Every row touches only the 3 variables of its block, so ``H^-1 n`` is a combination of 3 columns of
``Hi`` and ``n'w`` costs 3 flops. The MPC's condensed QP has one block per stage (3 inputs, 10 TIP
rows); the QP's 3-variable net-force problem is a single block (12 rows).

:func:`dual_active_set` starts at the unconstrained minimiser ``-Hi f``, adds the most violated row
(violation beyond ``tol``) and drops an active row whose multiplier would turn negative (Goldfarb and
Idnani 1983, the method quadprog implements); "no step possible" means infeasible. The small dense
system of every step (``q`` active rows, ``q <= n``) is solved by Gaussian elimination with partial
pivoting.

:func:`dual_active_set_core` is the method's loop; its steps are functions of their own
(:func:`unconstrained_minimiser`, :func:`most_violated_row`, :func:`active_system`, :func:`step_length`,
:func:`add_active_row`, :func:`drop_active_row`), inlined into it by numba (``inline="always"``) as it is into
its callers, so that the compiled code stays that of one function: an ordinary call per step would pass every
array with its reference counting (a QP solve of a few steps was measured 50 % slower that way). The
elimination of each step's small system stays in the loop (see the comment above the core).

Callers: :mod:`governors.mpc.backends.gi_numba` calls :func:`dual_active_set` from Python;
:func:`governors.qp.gi_solve` inlines :func:`dual_active_set_core` into its own compiled kernel. numba's
cache does not notice a change in a function of another file that a cached kernel calls (numba issue
1833): after editing this file, the cached ``qp.gi_solve`` may still run the old copy until
``governors/qp/backends/gi_numba.py`` changes or the cache is cleared. ``tests/governors/qp/backends/test_gi_numba.py``
compares the compiled ``qp.gi_solve`` bit for bit with its Python function (which calls this module's own,
correctly cached, dispatcher), so a stale copy fails there.
"""

from __future__ import annotations

import numpy as np

from plant.layout import Layout

try:  # numba is a dependency; keep the module importable without it
    import numba as _nb
except ImportError:  # pragma: no cover
    _nb = None

GI_OK, GI_MAX_ITER_REACHED, GI_INFEASIBLE = 0, 1, 2
"""Status codes of :func:`dual_active_set`."""

_ACTIVE_SET_ROWS = Layout([("active", 1), ("active_block", 1), ("active_row", 1), ("is_active", 1)], dtype=np.int64)
"""Rows of the integer scratch ``iw`` of :func:`_dual_active_set_core`: the active rows (flat index), their block
and their row (the first ``q`` entries each), and one flag per row of the problem (1 if it is active)."""
_ACT, _ACT_K = _ACTIVE_SET_ROWS.offset("active"), _ACTIVE_SET_ROWS.offset("active_block")
_ACT_R, _IN = _ACTIVE_SET_ROWS.offset("active_row"), _ACTIVE_SET_ROWS.offset("is_active")
_N_ACTIVE_SET_ROWS = _ACTIVE_SET_ROWS.size


# The core's scratch: two arrays, indexed directly by row (a view per vector would cost a reference-count
# increment and decrement each, more than a step of a small solve).
# iw rows: _ACT the active rows (flat index k * R + r), _ACT_K / _ACT_R their block k and row r (first q
#          entries each); _IN, one entry per row of the problem: 1 if it is active.
# W rows:  0..q-1 the q x q system S (N H^-1 N' over the active rows); hin + a: H^-1 n of active row a (first
#          n columns); lam: the multipliers; rhs: N H^-1 n_p; rd: the step r solving S r = rhs; zr: z = H^-1 n_p
#          - H^-1 N' r (primal direction); hp: H^-1 n_p.
# The core's steps are functions inlined into it (inline="always"), each given the row offsets and calling no
# other step; the elimination stays in the loop itself: as an inlined function, it was measured to keep a
# reference-count increment and decrement of W per step (3 % on a QP solve).
def _dual_active_set_core(Hi, f, J, d, x, tol, max_iter):  # pragma: no cover - compiled
    """Dual active-set solve of the block-row QP of the module docstring; returns ``(status, steps)``.

    ``Hi`` (n, n) = H^-1, ``f`` (n,), ``J`` (S, R, 3), ``d`` (S, R); a row counts as satisfied when
    its value is ``>= -tol``; at most ``max_iter`` steps. Writes the minimiser into ``x`` (n,);
    ``status`` is ``GI_OK``, ``GI_MAX_ITER_REACHED`` or ``GI_INFEASIBLE``.
    """
    n = Hi.shape[0]
    m = J.shape[0] * J.shape[1]
    unconstrained_minimiser(Hi, f, x)
    iw = np.zeros((_N_ACTIVE_SET_ROWS, max(n + 1, m)), dtype=np.int64)  # the scratch: see above
    W = np.empty((2 * (n + 1) + 5, n + 1))
    hin, lam = n + 1, 2 * (n + 1)
    rhs, rd, zr, hp = lam + 1, lam + 2, lam + 3, lam + 4
    q = 0
    iters = 0
    status = GI_OK
    while True:
        # step 1: the most violated row not in the active set (rows in flat order k * n_rows + r)
        p, kp, rp, s_p = most_violated_row(J, d, x, iw, tol)
        if p < 0:
            break
        c0 = 3 * kp
        for j in range(n):
            W[hp, j] = Hi[j, c0] * J[kp, rp, 0] + Hi[j, c0 + 1] * J[kp, rp, 1] + Hi[j, c0 + 2] * J[kp, rp, 2]
        scale = J[kp, rp, 0] * W[hp, c0] + J[kp, rp, 1] * W[hp, c0 + 1] + J[kp, rp, 2] * W[hp, c0 + 2]
        lam_p = 0.0
        while True:  # step 2: move until row p is satisfied (full step) or a row is dropped
            iters += 1
            if iters > max_iter:
                status = GI_MAX_ITER_REACHED
                break
            active_system(J, W, iw, q, hin, rhs, hp)
            # S r = rhs by Gaussian elimination with partial pivoting, then back substitution
            for col in range(q):
                piv = col
                for row in range(col + 1, q):
                    if abs(W[row, col]) > abs(W[piv, col]):
                        piv = row
                if piv != col:
                    for b in range(q):
                        tmp = W[col, b]
                        W[col, b] = W[piv, b]
                        W[piv, b] = tmp
                    tmp = W[rhs, col]
                    W[rhs, col] = W[rhs, piv]
                    W[rhs, piv] = tmp
                for row in range(col + 1, q):
                    fct = W[row, col] / W[col, col]
                    for b in range(col, q):
                        W[row, b] -= fct * W[col, b]
                    W[rhs, row] -= fct * W[rhs, col]
            for row in range(q - 1, -1, -1):
                acc = W[rhs, row]
                for b in range(row + 1, q):
                    acc -= W[row, b] * W[rd, b]
                W[rd, row] = acc / W[row, row]
            t, t1, t2, kd = step_length(J, W, q, kp, rp, s_p, scale, hin, lam, rd, zr, hp)
            if t == np.inf:
                status = GI_INFEASIBLE
                break
            for a in range(q):
                W[lam, a] -= t * W[rd, a]
            lam_p += t
            if t2 < np.inf:
                for j in range(n):
                    x[j] += t * W[zr, j]
            if t2 <= t1:  # full step: row p becomes active
                add_active_row(iw, W, q, p, kp, rp, lam_p, hin, lam, hp)
                q += 1
                break
            drop_active_row(iw, W, q, kd, hin, lam)  # and try again with the same p
            q -= 1
            s_p = J[kp, rp, 0] * x[c0] + J[kp, rp, 1] * x[c0 + 1] + J[kp, rp, 2] * x[c0 + 2] + d[kp, rp]
        if status != GI_OK:
            break
    return status, iters


def _unconstrained_minimiser(Hi, f, x):  # pragma: no cover - compiled
    """``x = -Hi f``, the start of the method (n,)."""
    n = Hi.shape[0]
    for j in range(n):
        acc = 0.0
        for c in range(n):
            acc -= Hi[j, c] * f[c]
        x[j] = acc


def _most_violated_row(J, d, x, iw, tol):  # pragma: no cover - compiled
    """The row not in the active set (``iw[_IN]``) with the smallest value below ``-tol`` at ``x``, first in flat
    order ``k * R + r``: ``(p, k, r, value)``, ``p = -1`` when every row is satisfied."""
    n_stage = J.shape[0]
    n_rows = J.shape[1]
    p = -1
    kp = 0
    rp = 0
    s_p = -tol
    for k in range(n_stage):
        c = 3 * k
        for r in range(n_rows):
            if iw[_IN, k * n_rows + r] != 0:
                continue
            v = J[k, r, 0] * x[c] + J[k, r, 1] * x[c + 1] + J[k, r, 2] * x[c + 2] + d[k, r]
            if v < s_p:
                s_p = v
                p = k * n_rows + r
                kp = k
                rp = r
    return p, kp, rp, s_p


def _active_system(J, W, iw, q, hin, rhs, hp):  # pragma: no cover - compiled
    """The q x q system ``S = N H^-1 N'`` (rows 0..q-1 of ``W``) and its right-hand side ``N H^-1 n_p``
    (row ``rhs``) over the active rows, from their ``H^-1 n`` (rows ``hin + a``) and ``H^-1 n_p`` (row ``hp``)."""
    for a in range(q):
        ka = iw[_ACT_K, a]
        ra = iw[_ACT_R, a]
        ca = 3 * ka
        W[rhs, a] = J[ka, ra, 0] * W[hp, ca] + J[ka, ra, 1] * W[hp, ca + 1] + J[ka, ra, 2] * W[hp, ca + 2]
        for b in range(q):
            W[a, b] = (J[ka, ra, 0] * W[hin + b, ca] + J[ka, ra, 1] * W[hin + b, ca + 1]
                       + J[ka, ra, 2] * W[hin + b, ca + 2])


def _step_length(J, W, q, kp, rp, s_p, scale, hin, lam, rd, zr, hp):  # pragma: no cover - compiled
    """The step towards satisfying row ``p = (kp, rp)`` (value ``s_p``), given ``r`` (row ``rd`` of ``W``):
    ``(t, t1, t2, kd)``.

    Writes the primal direction ``z = H^-1 n_p - H^-1 N' r`` into row ``zr``; ``t1`` is the partial (dual) step at
    which active row ``kd`` leaves (its multiplier, row ``lam``, reaches zero; ``inf`` and ``kd = -1`` if none),
    ``t2`` the full step that satisfies row ``p`` (``inf`` if ``z`` does not move it), ``t`` the smaller.
    """
    n = W.shape[1] - 1
    for j in range(n):
        acc = W[hp, j]
        for a in range(q):
            acc -= W[rd, a] * W[hin + a, j]
        W[zr, j] = acc
    # partial (dual) step: the first active multiplier to reach zero
    t1 = np.inf
    kd = -1
    for a in range(q):
        if W[rd, a] > 1e-12:
            ratio = W[lam, a] / W[rd, a]
            if ratio < t1:
                t1 = ratio
                kd = a
    c0 = 3 * kp
    zn = J[kp, rp, 0] * W[zr, c0] + J[kp, rp, 1] * W[zr, c0 + 1] + J[kp, rp, 2] * W[zr, c0 + 2]
    t2 = -s_p / zn if zn > 1e-12 * scale else np.inf
    t = t1 if t1 < t2 else t2
    return t, t1, t2, kd


def _add_active_row(iw, W, q, p, kp, rp, lam_p, hin, lam, hp):  # pragma: no cover - compiled
    """Row ``p = (kp, rp)`` joins the ``q`` active rows with multiplier ``lam_p`` and its ``H^-1 n`` (row ``hp``)."""
    n = W.shape[1] - 1
    iw[_ACT, q] = p
    iw[_ACT_K, q] = kp
    iw[_ACT_R, q] = rp
    W[lam, q] = lam_p
    for j in range(n):
        W[hin + q, j] = W[hp, j]
    iw[_IN, p] = 1


def _drop_active_row(iw, W, q, kd, hin, lam):  # pragma: no cover - compiled
    """Active row ``kd`` of the ``q`` leaves the active set (the later ones move up one place)."""
    n = W.shape[1] - 1
    iw[_IN, iw[_ACT, kd]] = 0
    for a in range(kd, q - 1):
        iw[_ACT, a] = iw[_ACT, a + 1]
        iw[_ACT_K, a] = iw[_ACT_K, a + 1]
        iw[_ACT_R, a] = iw[_ACT_R, a + 1]
        W[lam, a] = W[lam, a + 1]
        for j in range(n):
            W[hin + a, j] = W[hin + a + 1, j]


def _dual_active_set(Hi, f, J, d, x, tol, max_iter, out_iters):  # pragma: no cover - compiled
    """:func:`dual_active_set_core` for callers in Python: the number of steps goes to ``out_iters[0]``
    (an int64 array), the status code is returned."""
    status, iters = dual_active_set_core(Hi, f, J, d, x, tol, max_iter)
    out_iters[0] = iters
    return status


if _nb is not None:
    # inlined (numba IR) into its callers: a numba-level call would pass every array with a
    # reference-count increment and decrement
    dual_active_set_core = _nb.njit(cache=True, nogil=True, inline="always")(_dual_active_set_core)
    dual_active_set = _nb.njit(cache=True, nogil=True)(_dual_active_set)
    # the core's steps: inlined into it like the core into its callers (a call would cost more than a small step)
    _step = _nb.njit(cache=True, nogil=True, inline="always")
    unconstrained_minimiser = _step(_unconstrained_minimiser)
    most_violated_row = _step(_most_violated_row)
    step_length = _step(_step_length)
    active_system = _step(_active_system)
    add_active_row = _step(_add_active_row)
    drop_active_row = _step(_drop_active_row)
else:  # pragma: no cover
    dual_active_set_core = dual_active_set = None
