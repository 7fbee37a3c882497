"""``gi_numba``: the hard-row QP in its 3 net-force variables, rows, solve and split in one compiled call.

The hard-distribution QP has only 3 degrees of freedom: ``D u = 0`` <=> ``u = M F`` with ``M`` the TIP
force split (6, 3) and ``F = u_1 + u_2`` the net force. In ``F`` the problem is

.. code-block:: text

    minimise 1/2 F' H F - F_des' F,  H = I + eps M'M      subject to  n_i' F >= b_i,  i = 0..2F+3

(2F pyramid faces, F per foot: 8 for the paper's pyramid; 2 rows ``u_iz >= u_min``, 2 rows
``-u_iz >= -u_max``), the same minimiser as the 6-variable problem. :func:`gi_kernel` builds the split and the
rows with :mod:`governors.tip_fast`
and calls the Goldfarb-Idnani dual active-set method of :mod:`governors.active_set` (the method
quadprog implements; here a single block of 12 rows on 3 variables), all in one numba call.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from plant.exceptions import InputError
from plant.layout import Layout

from ... import fallback
from ...active_set import GI_OK, dual_active_set_core
from ...base import Observation
from ...compile_once import compile_once
from ...solution import Solution
from ...tip import DEFAULT_FACES, GRAVITY_Z_MPS2, MAX_FACES_PER_FOOT
from ...tip_fast import (
    apply_split_into,
    bound_row_into,
    foot_rows_into,
    lever_shares,
    split_matrix_into,
    support_line,
    surface_split_into,
)
from ..problem import N_FACES, QpSettings
from .base import QpBackend

GI_MAX_ITER = 50
"""Iteration limit of the dual active set."""
GI_TOL_N = 1e-10
"""Constraint violation below which a row counts as satisfied [N]."""
GI_SINGULAR = 3
"""Status code of a singular support, beside the codes of :mod:`governors.active_set`."""
N_GI_ROWS = N_FACES + 4
"""Rows of the 3-variable problem with the default pyramid: the faces, then ``u_z >= u_min`` of both feet,
then ``-u_z >= -u_max``."""
MAX_GI_ROWS = 2 * MAX_FACES_PER_FOOT + 6
"""Rows of the 3-variable problem with the most faces and the force bound."""


def gi_rows(n_faces: int) -> int:
    """Rows of the 3-variable problem for ``n_faces`` faces per foot."""
    return 2 * n_faces + 4

GI_OUT = Layout([("u_N", 6), ("F_N", 3), ("iterations", 1), ("a_mps2", 3)])
"""The kernel's ``out`` (13,): the two feet's forces ``u`` (6) [N], the net force ``F`` (3) [N], the step count of
the dual active set, the acceleration ``a`` (3) [m/s^2]."""
OUT_U, OUT_F = GI_OUT.offset("u_N"), GI_OUT.offset("F_N")
OUT_ITER, OUT_A = GI_OUT.offset("iterations"), GI_OUT.offset("a_mps2")
"""Offsets in the kernel's ``out``."""
OUT_SIZE = GI_OUT.size
_U = GI_OUT.slice("u_N")
_A = GI_OUT.slice("a_mps2")

_G_Z = GRAVITY_Z_MPS2
_SOLVED = fallback.SOLVED


_inline = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")


@_inline
def gi_assemble_into(x_p, x_r, K, feet, mass, mu_s, u_min, u_max, eps, faces, T, M, MS, f, H, Hi, J,
                     d, hips, f_max):  # pragma: no cover - compiled
    """The problem of one step, into the given arrays: the split ``M`` (6, 3), the linear term ``f`` (3,)
    [N], ``H`` and ``Hi = H^-1`` (3, 3), the rows ``J`` (1, :func:`gi_rows` (F), 3) and ``d`` (1, ...) [N]
    for the pyramid ``faces`` (F, 3) aligned with the surface frame ``T`` (3, 3) (rows ``t_1, t_2, n``; the
    identity on level ground; on a slope ``MS`` (6, 3) receives the split in that frame, the rows' source,
    while ``M`` stays the world's). With a finite ``f_max`` [N] two rows more, ``F_max - n_leg . u_i >= 0``
    (the legs' axes foot to ``hips`` (2, 3), :func:`governors.tip_fast.bound_row_into`), after the ``u_max``
    rows; ``hips`` is not read otherwise. Returns False (arrays untouched) if the support is singular.

    The assembly half of :func:`gi_kernel` (the kernel timing of bench/timing/kernel_layers.py times the two
    halves apart).
    """
    ok, length, sx, sy, d1, d2 = support_line(x_p, feet)
    if not ok:
        return False
    w1, w2 = lever_shares(length, d1, d2)
    split_matrix_into(sx, sy, w1, w2, M)
    # linear term f = -F_des, F_des = m (K (x_r - x_p) - g) the desired net force
    for i in range(3):
        acc = 0.0
        for j in range(6):
            acc += K[i, j] * (x_r[j] - x_p[j])
        f[i] = -(mass * acc)
    f[2] += mass * _G_Z
    # H = I + eps M'M and its inverse (3 x 3, by cofactors)
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(6):
                acc += M[k, i] * M[k, j]
            H[i, j] = eps * acc + (1.0 if i == j else 0.0)
    c00 = H[1, 1] * H[2, 2] - H[1, 2] * H[2, 1]
    c01 = H[1, 2] * H[2, 0] - H[1, 0] * H[2, 2]
    c02 = H[1, 0] * H[2, 1] - H[1, 1] * H[2, 0]
    det = H[0, 0] * c00 + H[0, 1] * c01 + H[0, 2] * c02
    Hi[0, 0] = c00 / det
    Hi[1, 0] = c01 / det
    Hi[2, 0] = c02 / det
    Hi[0, 1] = (H[0, 2] * H[2, 1] - H[0, 1] * H[2, 2]) / det
    Hi[1, 1] = (H[0, 0] * H[2, 2] - H[0, 2] * H[2, 0]) / det
    Hi[2, 1] = (H[0, 1] * H[2, 0] - H[0, 0] * H[2, 1]) / det
    Hi[0, 2] = (H[0, 1] * H[1, 2] - H[0, 2] * H[1, 1]) / det
    Hi[1, 2] = (H[0, 2] * H[1, 0] - H[0, 0] * H[1, 2]) / det
    Hi[2, 2] = (H[0, 0] * H[1, 1] - H[0, 1] * H[1, 0]) / det
    # rows n_i' F - b_i >= 0 as one block J[0] F + d[0] >= 0: the TIP rows on the net force
    # (tip_fast with mass 1, no gravity), faces first, then the normal-force bounds of u_i = M_i F
    # (on a slope from the split in the surface frame; H is the same: T'T = I)
    R = M
    if T[2, 2] != 1.0:
        for r in range(6):
            for c in range(3):
                MS[r, c] = M[r, c]
        surface_split_into(T, MS)
        R = MS
    n_faces = faces.shape[0]
    for i in range(2):
        foot_rows_into(R, i, 1.0, 0.0, mu_s, u_min, faces, J[0], d[0], n_faces * i, 2 * n_faces + i)
        for j in range(3):
            J[0, 2 * n_faces + 2 + i, j] = -R[3 * i + 2, j]
        d[0, 2 * n_faces + 2 + i] = u_max
    if math.isfinite(f_max):
        for i in range(2):
            bound_row_into(R, i, 1.0, 0.0, feet, hips, f_max, T, J[0], d[0], 2 * n_faces + 4 + i)
    return True


@_inline
def gi_outputs_into(M, x, iters, mass, out):  # pragma: no cover - compiled
    """``out`` of :func:`gi_kernel` from the solved net force ``x`` (3,) [N] and the step count."""
    apply_split_into(M, x[0], x[1], x[2], out[OUT_U:OUT_U + 6])
    for i in range(3):
        out[OUT_F + i] = x[i]
    out[OUT_ITER] = iters
    out[OUT_A] = x[0] / mass
    out[OUT_A + 1] = x[1] / mass
    out[OUT_A + 2] = x[2] / mass + _G_Z  # a = F/m + g


def gi_kernel(x_p, x_r, K, feet, mass, mu_s, u_min, u_max, eps, faces, T, out, hips,
              f_max):  # pragma: no cover - compiled
    """Solve the hard-distribution QP for the pyramid ``faces`` (F, 3) into ``out`` (:data:`GI_OUT`: u, F,
    iterations, a). ``T`` (3, 3): the surface frame the pyramids and the
    normal-force bounds are aligned with (rows ``t_1, t_2, n``; the identity on level ground). ``hips`` (2, 3),
    ``f_max`` [N]: the model's force bound along each leg's axis (two rows more; off with ``f_max = inf``).

    Returns a status code (``GI_OK``, ``GI_MAX_ITER_REACHED``, ``GI_INFEASIBLE``, :data:`GI_SINGULAR`).
    Assembly (:func:`gi_assemble_into`), the dual active set, the outputs (:func:`gi_outputs_into`).
    """
    M = np.empty((6, 3))
    MS = np.empty((6, 3))
    f = np.empty(3)
    H = np.empty((3, 3))
    Hi = np.empty((3, 3))
    rows = 2 * faces.shape[0] + 4 + (2 if math.isfinite(f_max) else 0)
    J = np.empty((1, rows, 3))
    d = np.empty((1, rows))
    if not gi_assemble_into(x_p, x_r, K, feet, mass, mu_s, u_min, u_max, eps, faces, T, M, MS, f, H, Hi, J, d, hips,
                            f_max):
        return GI_SINGULAR
    # min 1/2 F'HF + f'F subject to the rows
    x = np.empty(3)
    status, iters = dual_active_set_core(Hi, f, J, d, x, GI_TOL_N, GI_MAX_ITER)
    gi_outputs_into(M, x, iters, mass, out)
    return status


def gi_kernel_rows(x_p, x_r, K, feet, mass, mu_s, u_min, u_max, eps, faces, T, out, hips, f_max, J_x,
                   d_x):  # pragma: no cover - compiled
    """:func:`gi_kernel` with the extra acceleration rows ``J_x a + d_x >= 0`` (n_x, 3), (n_x,) [N] (the workspace
    rows) after the force rows, on the net force through ``a = F / m + g``: ``(J_x / m) F + d_x + J_x g >= 0``. A
    kernel of its own (:func:`rows_kernel`), compiled only for a run with extra rows."""
    M = np.empty((6, 3))
    MS = np.empty((6, 3))
    f = np.empty(3)
    H = np.empty((3, 3))
    Hi = np.empty((3, 3))
    base = 2 * faces.shape[0] + 4 + (2 if math.isfinite(f_max) else 0)
    J = np.empty((1, base + J_x.shape[0], 3))
    d = np.empty((1, base + J_x.shape[0]))
    if not gi_assemble_into(x_p, x_r, K, feet, mass, mu_s, u_min, u_max, eps, faces, T, M, MS, f, H, Hi, J, d, hips,
                            f_max):
        return GI_SINGULAR
    for k in range(J_x.shape[0]):
        for j in range(3):
            J[0, base + k, j] = J_x[k, j] / mass
        d[0, base + k] = d_x[k] + J_x[k, 2] * _G_Z
    x = np.empty(3)
    status, iters = dual_active_set_core(Hi, f, J, d, x, GI_TOL_N, GI_MAX_ITER)
    gi_outputs_into(M, x, iters, mass, out)
    return status


gi_solve_rows = nb.njit(cache=True, nogil=True)(gi_kernel_rows)
"""The compiled :func:`gi_kernel_rows`."""


def rows_kernel():
    """:func:`gi_solve_rows` with its one signature (:func:`solve_signature`'s, then ``J_x`` (2-D) and ``d_x``
    (1-D), read-only C float64) compiled (or loaded from the cache), at the first run with extra rows."""
    f8 = nb.types.float64
    extra = (nb.types.Array(f8, 2, "C", readonly=True), nb.types.Array(f8, 1, "C", readonly=True))
    return compile_once(gi_solve_rows, (*solve_signature(), *extra))


gi_solve = nb.njit(cache=True, nogil=True)(gi_kernel)
"""The compiled :func:`gi_kernel` (its Python function stays callable: the tests compare the two)."""


def solve_signature() -> tuple:
    """The one argument signature :func:`solve_kernel` compiles: the inputs ``x_p``, ``x_r``, ``K``, ``feet``,
    ``faces``, ``T`` read-only C-contiguous float64 (a writable C array converts to it without a compile: the
    harness's read-only ``K`` and a replayed observation's writable one take the same version), the five scalars
    float64, ``out`` writable, then ``hips`` (read-only C) and ``f_max`` (float64). Each version is ~9 CPU s of
    compile on a fresh machine; two were compiled before."""
    f8 = nb.types.float64
    c1_ro, c2_ro = nb.types.Array(f8, 1, "C", readonly=True), nb.types.Array(f8, 2, "C", readonly=True)
    return (c1_ro, c1_ro, c2_ro, c2_ro, f8, f8, f8, f8, f8, c2_ro, c2_ro, nb.types.Array(f8, 1, "C"), c2_ro, f8)


def solve_kernel():
    """:func:`gi_solve` with its one :func:`solve_signature` compiled (or loaded from the numba cache) and no
    other compile allowed: other argument types raise ``TypeError`` at once (numba's dispatcher), which the QP
    enforcer turns into a flagged fallback. Compiled at the first call (a backend's construction), not at import."""
    return compile_once(gi_solve, solve_signature())


class GiNumbaBackend(QpBackend):
    """The 3-variable hard-row QP by the compiled dual active set (no soft mode).

    Raises
    ------
    InputError
        If ``settings.soft`` (this backend solves the hard-row problem only).
    """

    name = "gi_numba"

    def __init__(self, settings: QpSettings) -> None:
        if settings.soft:
            raise InputError("QpEnforcer.soft_distribution", settings.soft,
                             "False with solver 'gi_numba' (it solves the 3-variable hard-row problem)")
        super().__init__(settings)
        self._out = np.zeros(OUT_SIZE)
        self._kernel = solve_kernel()
        self._rows_kernel = None  # with the workspace rows (rows_kernel), compiled at the first such solve
        self._J_x, self._d_x = np.zeros((12, 3)), np.zeros(12)

    def setup(self, mu_s, u_min, u_max, D, faces=DEFAULT_FACES, f_max=math.inf) -> None:
        super().setup(mu_s, u_min, u_max, D, faces, f_max)
        # compile (or load) now, not in the first timed call
        feet = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
        self._kernel(np.zeros(6), np.zeros(6), np.zeros((3, 6)), feet, 1.0, 0.5, 0.0, 100.0,
                     self.settings.regularization, self.faces, self.frame, self._out, feet, math.inf)

    def solve(self, obs: Observation) -> Solution:
        if self.n_extra:
            return self._solve_rows(obs)
        out = self._out
        try:
            code = self._kernel(obs.x_p, obs.x_r, obs.K, obs.stance_feet, obs.mass, obs.mu_s, obs.u_min, self.u_max,
                                self.settings.regularization, self.faces, self.frame, out, self._hips(obs), self.f_max)
        except TypeError:  # not the kernel's one signature (a strided view, an integer): convert, call again
            arrays = [np.ascontiguousarray(v, dtype=np.float64) for v in (obs.x_p, obs.x_r, obs.K, obs.stance_feet)]
            code = self._kernel(*arrays, float(obs.mass), float(obs.mu_s), float(obs.u_min), float(self.u_max),
                                float(self.settings.regularization), self.faces, self.frame, out,
                                np.ascontiguousarray(self._hips(obs), dtype=np.float64), self.f_max)
        return self._solution(code)

    def _solve_rows(self, obs: Observation) -> Solution:
        """:meth:`solve` with the workspace rows of ``obs`` (:func:`gi_kernel_rows`)."""
        from ... import validate
        from ...tip_fast import workspace_rows

        if self._rows_kernel is None:
            self._rows_kernel = rows_kernel()
        J_x, d_x = self._J_x, self._d_x
        try:
            workspace_rows(obs.x_p[3:6], obs.stance_feet, obs.stance_hips, obs.body_rotation, obs.mass,
                           obs.joint_ranges, obs.workspace_preview_s, J_x, d_x)
            code = self._rows_kernel(obs.x_p, obs.x_r, obs.K, obs.stance_feet, obs.mass, obs.mu_s, obs.u_min,
                                     self.u_max, self.settings.regularization, self.faces, self.frame, self._out,
                                     obs.stance_hips, self.f_max, J_x, d_x)
        except TypeError:  # not the kernel's one signature (a strided view, an integer): convert, call again
            validate.workspace_acceleration_rows(obs, J_x, d_x)
            f8 = np.float64
            arrays = [np.ascontiguousarray(v, dtype=f8) for v in (obs.x_p, obs.x_r, obs.K, obs.stance_feet)]
            code = self._rows_kernel(*arrays, float(obs.mass), float(obs.mu_s), float(obs.u_min), float(self.u_max),
                                     float(self.settings.regularization), self.faces, self.frame, self._out,
                                     np.ascontiguousarray(obs.stance_hips, dtype=f8), self.f_max, J_x, d_x)
        return self._solution(code)

    def _solution(self, code: int) -> Solution:
        """The :class:`~governors.solution.Solution` of the kernel's status ``code`` and ``out``."""
        out = self._out
        iters = int(out[OUT_ITER])
        if code != GI_OK:
            status = fallback.SINGULAR_SUPPORT if code == GI_SINGULAR else fallback.gi_status(code)
            return Solution(False, None, status, iters)
        # NaN input runs through as NaN
        if not math.isfinite(out[OUT_A] + out[OUT_A + 1] + out[OUT_A + 2] + out[OUT_U] + out[OUT_U + 3]):
            return Solution(False, None, fallback.NON_FINITE_INPUT, iters)
        return Solution(True, out[_U], _SOLVED, iters, a=out[_A].copy())

    def _hips(self, obs: Observation) -> np.ndarray:
        """The stance hips the kernel reads with the force bound on (the stance feet, never read, when off)."""
        return obs.stance_hips if self.n_bound else obs.stance_feet
