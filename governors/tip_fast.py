"""Compiled (numba) twin of :mod:`governors.tip`: the TIP force split and the constraint rows, once.

Every compiled path that needs the TIP model calls this module: the ERG kernel
(:mod:`governors.erg_fast`), the ``gi_numba`` QP (:mod:`governors.qp.backends.gi_numba`), the MPC's
stage rows and predicted forces (:mod:`governors.mpc.stages`) and the harness's logged model
constraint values (:func:`constraint_values_batch`). The tests hold every function here equal to
:mod:`governors.tip` (1e-12).

Building blocks (``inline="always"``: numba pastes them into the compiled caller, so they cost no
call; they allocate nothing and write into the arrays they are given):

* :func:`support_line` -- ``(ok, L, s_x, s_y, d_1, d_2)`` of the stance pair;
* :func:`lever_shares` -- ``(d_2 / L, d_1 / L)``: each foot's share of the ``e`` and ``z`` force;
* :func:`split_matrix_into` -- the force split ``M`` (6, 3), ``[u_1; u_2] = M F``;
* :func:`apply_split_into` -- ``u = M F`` for a given ``M``;
* :func:`split_force_into` -- ``u`` (2, 3) for a net force ``F`` without forming ``M``;
* :func:`pyramid_rows_into` -- the constraint rows on ``a`` (or on ``F``) from ``M`` (10 for the paper's
  four-face pyramid; every row function takes the pyramid as a ``faces`` table, :func:`governors.tip.pyramid_faces`);
* :func:`pyramid_values_into` -- the constraint values from the forces ``u``;
* :func:`faces_ok` -- whether a ``faces`` table fits the kernels' buffers;

and their compositions, the twins of the functions of :mod:`governors.tip`:
:func:`acceleration_rows_into`, :func:`constraint_rows_into`, :func:`grf_from_acceleration_into`, and the
ones callable from Python: :func:`acceleration_rows`, :func:`constraint_rows`, :func:`grf_from_acceleration`,
:func:`constraint_values_batch`.

The contact frame: every row function takes the surface frame ``F`` (3, 3) (rows ``t_1, t_2, n``,
:func:`surface_frame_into`; the identity on level ground, where nothing is rotated); on a slope the split is
taken into that frame (:func:`surface_split_into`) before :func:`foot_rows_into` writes the pyramid.

The friction coefficient is per foot (``mu_1``, ``mu_2``) in every row function (docs/tip.md).

A singular support (feet closer than :data:`governors.tip.MIN_SUPPORT_LENGTH_M` horizontally) is
reported by ``ok = False`` / a ``False`` return, never by an exception (numba code cannot raise the
project's errors cheaply, and a control loop must not).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .tip import GRAVITY_Z_MPS2, MAX_FACES_PER_FOOT, MIN_LEG_LENGTH_M, MIN_SUPPORT_LENGTH_M

_G_Z = GRAVITY_Z_MPS2
_MIN_L = MIN_SUPPORT_LENGTH_M
_MIN_LEG = MIN_LEG_LENGTH_M
_MAX_FACES = MAX_FACES_PER_FOOT

_inline = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")
_jit = nb.njit(cache=True, nogil=True, boundscheck=False)


# ------------------------------------------------------------------------------------ building blocks


@_inline
def support_line(p_com, feet):
    """Support line of the stance pair: ``(ok, L, s_x, s_y, d_1, d_2)``.

    ``L`` = horizontal foot separation [m]; ``s`` = unit horizontal vector from foot 2 to foot 1;
    ``d_1``, ``d_2`` = signed distances along ``s`` from the CoM projection to foot 1 and from foot 2
    [m]. ``ok`` is False (and the other entries but ``L`` zero) when ``L`` is not above
    :data:`governors.tip.MIN_SUPPORT_LENGTH_M`. Twin of :func:`governors.tip.support_line`.
    """
    dx = feet[0, 0] - feet[1, 0]
    dy = feet[0, 1] - feet[1, 1]
    length = math.sqrt(dx * dx + dy * dy)
    if not length > _MIN_L:
        return False, length, 0.0, 0.0, 0.0, 0.0
    sx = dx / length
    sy = dy / length
    d1 = sx * (feet[0, 0] - p_com[0]) + sy * (feet[0, 1] - p_com[1])
    return True, length, sx, sy, d1, length - d1


@_inline
def lever_shares(length, d1, d2):
    """``(w_1, w_2) = (d_2 / L, d_1 / L)``: the lever-rule share of each foot [-]."""
    return d2 / length, d1 / length


@_inline
def split_matrix_into(sx, sy, w1, w2, M):
    """The force split ``M`` (6, 3) [-]: ``u_i = M_i F``, ``M_i = 0.5 s s^T + w_i (e e^T + z z^T)``.

    Twin of :func:`governors.tip.force_split`; ``e = (-s_y, s_x, 0)``.
    """
    ex = -sy
    ey = sx
    for i in range(2):
        w = w1 if i == 0 else w2
        b = 3 * i
        M[b + 0, 0] = 0.5 * sx * sx + w * ex * ex
        M[b + 0, 1] = 0.5 * sx * sy + w * ex * ey
        M[b + 0, 2] = 0.0
        M[b + 1, 0] = M[b + 0, 1]
        M[b + 1, 1] = 0.5 * sy * sy + w * ey * ey
        M[b + 1, 2] = 0.0
        M[b + 2, 0] = 0.0
        M[b + 2, 1] = 0.0
        M[b + 2, 2] = w


@_inline
def apply_split_into(M, f_x, f_y, f_z, u):
    """``u = M F`` (6,) [N] for the net contact force ``F = (f_x, f_y, f_z)`` [N]."""
    for r in range(6):
        u[r] = M[r, 0] * f_x + M[r, 1] * f_y + M[r, 2] * f_z


@_inline
def split_force_into(sx, sy, w1, w2, f_x, f_y, f_z, u):
    """The stance forces ``u`` (2, 3) [N] of the net contact force ``F`` [N], without forming ``M``:
    the component along ``s`` split evenly, those along ``e`` and ``z`` by the lever shares."""
    ex = -sy
    ey = sx
    f_s = sx * f_x + sy * f_y
    f_e = ex * f_x + ey * f_y
    for i in range(2):
        w = w1 if i == 0 else w2
        u[i, 0] = 0.5 * f_s * sx + w * f_e * ex
        u[i, 1] = 0.5 * f_s * sy + w * f_e * ey
        u[i, 2] = w * f_z


@_inline
def foot_rows_into(M, foot, mass, g_z, mu, u_min, faces, J, d, r_face, r_min):
    """One foot's rows ``h = J a + d`` from its split rows ``M[3 foot : 3 foot + 3]``.

    With ``u = mass M (a - g)``, ``g = (0, 0, g_z)``: the pyramid faces ``mu u_z - (c_k u_x + s_k u_y)``
    of the normals ``faces`` (F, 2) (rows ``[c_k, s_k]``, :func:`governors.tip.pyramid_faces`; ``mu`` the face
    coefficient; the default gives ``[mu u_z - u_x, mu u_z + u_x, mu u_z - u_y, mu u_z + u_y]``) go to rows
    ``r_face .. r_face + F - 1``
    of ``J`` (., 3) and ``d``, ``u_z - u_min`` to row ``r_min``. ``mass = 1``, ``g_z = 0`` give the rows
    on the net contact force ``F`` instead of ``a``. Flat ground: the contact frame is the world basis; a
    slope would project ``u`` on its ``(t_1, t_2, n)`` here (docs/tip.md).
    """
    b = 3 * foot
    n_faces = faces.shape[0]
    mu_mass = mass * mu
    for c in range(3):
        mx = mass * M[b + 0, c]
        my = mass * M[b + 1, c]
        friction = mu_mass * M[b + 2, c]
        for k in range(n_faces):
            J[r_face + k, c] = friction - (faces[k, 0] * mx + faces[k, 1] * my)
        J[r_min, c] = mass * M[b + 2, c]
    for k in range(n_faces):
        d[r_face + k] = -J[r_face + k, 2] * g_z
    d[r_min] = -J[r_min, 2] * g_z
    d[r_min] -= u_min


@_inline
def pyramid_rows_into(M, mass, g_z, mu_1, mu_2, u_min, faces, J, d):
    """The ``R = 2 (F + 1)`` rows ``h = J a + d`` (``J`` (R, 3), ``d`` (R,)) from the split ``M``: foot 1's
    faces then ``u_z - u_min``, then foot 2's (:func:`foot_rows_into`); R = 10 for the default pyramid."""
    per_foot = faces.shape[0] + 1
    foot_rows_into(M, 0, mass, g_z, mu_1, u_min, faces, J, d, 0, per_foot - 1)
    foot_rows_into(M, 1, mass, g_z, mu_2, u_min, faces, J, d, per_foot, 2 * per_foot - 1)


@_inline
def pyramid_values_into(u, mu_1, mu_2, u_min, faces, h):
    """The ``R`` constraint values ``h`` [N] of the stance forces ``u`` (2, 3) [N] (same rows and order
    as :func:`pyramid_rows_into`)."""
    pyramid_values_stride_into(u, mu_1, mu_2, u_min, faces, h, faces.shape[0] + 1)


@_inline
def pyramid_values_stride_into(u, mu_1, mu_2, u_min, faces, h, stride):
    """:func:`pyramid_values_into` with foot ``i``'s rows from ``stride * i`` on (``stride = F + 1 + n_bound``:
    room left after each foot's ``u_n - u_min`` for its force-bound row)."""
    n_faces = faces.shape[0]
    for i in range(2):
        mu = mu_1 if i == 0 else mu_2
        r = stride * i
        for k in range(n_faces):
            h[r + k] = mu * u[i, 2] - (faces[k, 0] * u[i, 0] + faces[k, 1] * u[i, 1])
        h[r + n_faces] = u[i, 2] - u_min


@_inline
def leg_axis(feet, hips, i):
    """The unit axis ``(n_x, n_y, n_z)`` of stance leg ``i`` from its foot ``feet[i]`` to its hip ``hips[i]``
    (world; world z for a leg shorter than :data:`governors.tip.MIN_LEG_LENGTH_M`). Twin of
    :func:`governors.tip.leg_axes`."""
    vx = hips[i, 0] - feet[i, 0]
    vy = hips[i, 1] - feet[i, 1]
    vz = hips[i, 2] - feet[i, 2]
    length = math.sqrt(vx * vx + vy * vy + vz * vz)
    if not length > _MIN_LEG:
        return 0.0, 0.0, 1.0
    return vx / length, vy / length, vz / length


@_inline
def bound_row_into(M, foot, mass, g_z, feet, hips, f_max, F, J, d, r):
    """Foot ``foot``'s force-bound row ``h = F_max - n_leg . u = J[r] a + d[r]`` from its split rows (``u = mass
    M (a - g)``; ``mass = 1``, ``g_z = 0``: the row on the net force). ``M`` is in the surface frame ``F`` when
    ``F`` is tilted (``F[2, 2] != 1``), so the leg's axis is taken into that frame. Twin of the bound row of
    :func:`governors.tip.friction_rows`."""
    nx, ny, nz = leg_axis(feet, hips, foot)
    if F[2, 2] != 1.0:
        nx, ny, nz = (F[0, 0] * nx + F[0, 1] * ny + F[0, 2] * nz, F[1, 0] * nx + F[1, 1] * ny + F[1, 2] * nz,
                      F[2, 0] * nx + F[2, 1] * ny + F[2, 2] * nz)
    b = 3 * foot
    for c in range(3):
        J[r, c] = -(mass * (nx * M[b, c] + ny * M[b + 1, c] + nz * M[b + 2, c]))
    d[r] = -J[r, 2] * g_z + f_max


@_inline
def pyramid_rows_bound_into(M, mass, g_z, mu_1, mu_2, u_min, faces, J, d, feet, hips, f_max, F):
    """:func:`pyramid_rows_into` with each foot's force-bound row after its ``u_n - u_min`` (``R = 2 (F + 2)``
    rows: faces, unilateral, bound; :func:`bound_row_into`)."""
    n_faces = faces.shape[0]
    per_foot = n_faces + 2
    foot_rows_into(M, 0, mass, g_z, mu_1, u_min, faces, J, d, 0, n_faces)
    bound_row_into(M, 0, mass, g_z, feet, hips, f_max, F, J, d, n_faces + 1)
    foot_rows_into(M, 1, mass, g_z, mu_2, u_min, faces, J, d, per_foot, per_foot + n_faces)
    bound_row_into(M, 1, mass, g_z, feet, hips, f_max, F, J, d, per_foot + n_faces + 1)


@_inline
def bound_values_into(u, feet, hips, f_max, stride, n_faces, h):
    """The force-bound values ``F_max - n_leg . u_i`` [N] of the world stance forces ``u`` (2, 3) into
    ``h[stride i + n_faces + 1]``."""
    for i in range(2):
        nx, ny, nz = leg_axis(feet, hips, i)
        h[stride * i + n_faces + 1] = f_max - (nx * u[i, 0] + ny * u[i, 1] + nz * u[i, 2])


@_inline
def faces_ok(faces):
    """True if ``faces`` is a usable table of face normals: 1 to :data:`governors.tip.MAX_FACES_PER_FOOT`
    rows of 2 finite entries (the compiled kernels size their buffers for that many)."""
    if faces.ndim != 2 or faces.shape[1] != 2 or faces.shape[0] < 1 or faces.shape[0] > _MAX_FACES:
        return False
    for k in range(faces.shape[0]):
        if not (math.isfinite(faces[k, 0]) and math.isfinite(faces[k, 1])):
            return False
    return True


# ------------------------------------------------------------------------------------ compositions


@_inline
def surface_split_into(F, M):
    """The split ``M`` (6, 3) in place in the surface frame ``F`` (3, 3), rows ``t_1, t_2, n``: each foot's block
    ``F M_i``, so that :func:`foot_rows_into` writes the pyramid aligned with the surface. Call only for a
    tilted surface (``F[2, 2] != 1``); on level ground the split stays the world's (the same arithmetic)."""
    for i in range(2):
        b = 3 * i
        for c in range(3):
            m0, m1, m2 = M[b, c], M[b + 1, c], M[b + 2, c]
            for r in range(3):
                M[b + r, c] = F[r, 0] * m0 + F[r, 1] * m1 + F[r, 2] * m2


@_inline
def surface_frame_into(normal, F):
    """The contact frame ``F`` (3, 3) of the unit ``normal`` (3,): rows ``t_1 = y x n / |y x n|``, ``t_2 = n x t_1``,
    ``n``; exactly the identity for ``(0, 0, 1)``. Twin of :func:`governors.tip.surface_frame` (unchecked)."""
    nx, ny, nz = normal[0], normal[1], normal[2]
    if nx == 0.0 and ny == 0.0 and nz == 1.0:
        for r in range(3):
            for c in range(3):
                F[r, c] = 1.0 if r == c else 0.0
        return
    ax, ay, az = nz, 0.0, -nx  # y x n
    length = math.sqrt(ax * ax + az * az)
    ax /= length
    az /= length
    F[0, 0], F[0, 1], F[0, 2] = ax, ay, az
    F[1, 0], F[1, 1], F[1, 2] = ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax
    F[2, 0], F[2, 1], F[2, 2] = nx, ny, nz


@_inline
def acceleration_rows_into(p_com, feet, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, F):
    """Force split ``M`` (6, 3) and rows ``J_a`` (R, 3), ``d_a`` (R,) on the body acceleration (R = 10 for
    the default pyramid ``faces``; the faces lie in the surface's tangent plane).

    Twin of :func:`governors.tip.force_split` and :func:`governors.tip.acceleration_rows`. ``F`` (3, 3): the
    surface frame the pyramids are aligned with (:func:`surface_frame_into`; the identity on level ground); on a
    slope ``M`` comes back in that frame (:func:`surface_split_into`).
    Returns ``False`` (arrays untouched) if the support is singular.
    """
    ok, length, sx, sy, d1, d2 = support_line(p_com, feet)
    if not ok:
        return False
    w1, w2 = lever_shares(length, d1, d2)
    split_matrix_into(sx, sy, w1, w2, M)
    if F[2, 2] != 1.0:
        surface_split_into(F, M)
    pyramid_rows_into(M, mass, _G_Z, mu_1, mu_2, u_min, faces, J_a, d_a)
    return True


@_inline
def constraint_rows_into(x_p, feet, K, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, J_r, d_r, F):
    """``J_r`` (R, 6) and ``d_r`` (R,) of :func:`governors.tip.constraint_rows`, into the given arrays
    (``M``, ``J_a``, ``d_a``, ``F`` as :func:`acceleration_rows_into`; at least R rows each, R = 2 (F + 1)).
    Returns ``False`` if the support is singular.
    """
    if not acceleration_rows_into(x_p[0:3], feet, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, F):
        return False
    for k in range(2 * (faces.shape[0] + 1)):
        acc = d_a[k]
        for j in range(6):
            v = J_a[k, 0] * K[0, j] + J_a[k, 1] * K[1, j] + J_a[k, 2] * K[2, j]
            J_r[k, j] = v
            acc -= v * x_p[j]
        d_r[k] = acc
    return True


@_inline
def acceleration_rows_bound_into(p_com, feet, hips, mass, mu_1, mu_2, u_min, f_max, faces, M, J_a, d_a, F):
    """:func:`acceleration_rows_into` with the force bound ``f_max`` [N] of each leg's axis, foot to hip ``hips``
    (2, 3) (world [m]): ``R = 2 (F + 2)`` rows (:func:`pyramid_rows_bound_into`); exactly
    :func:`acceleration_rows_into` (``hips`` not read) when ``f_max`` is not finite (the bound off). Twin of
    :func:`governors.tip.acceleration_rows` with ``hips`` and ``force_max_N``."""
    if not math.isfinite(f_max):
        return acceleration_rows_into(p_com, feet, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, F)
    ok, length, sx, sy, d1, d2 = support_line(p_com, feet)
    if not ok:
        return False
    w1, w2 = lever_shares(length, d1, d2)
    split_matrix_into(sx, sy, w1, w2, M)
    if F[2, 2] != 1.0:
        surface_split_into(F, M)
    pyramid_rows_bound_into(M, mass, _G_Z, mu_1, mu_2, u_min, faces, J_a, d_a, feet, hips, f_max, F)
    return True


@_inline
def constraint_rows_bound_into(x_p, feet, hips, K, mass, mu_1, mu_2, u_min, f_max, faces, M, J_a, d_a, J_r, d_r, F):
    """:func:`constraint_rows_into` with the force bound (:func:`acceleration_rows_bound_into`; ``R = 2 (F + 1 +
    n_bound)`` rows, at least that many in each array). Returns ``False`` if the support is singular."""
    if not acceleration_rows_bound_into(x_p[0:3], feet, hips, mass, mu_1, mu_2, u_min, f_max, faces, M, J_a, d_a, F):
        return False
    for k in range(2 * (faces.shape[0] + 1 + (1 if math.isfinite(f_max) else 0))):
        acc = d_a[k]
        for j in range(6):
            v = J_a[k, 0] * K[0, j] + J_a[k, 1] * K[1, j] + J_a[k, 2] * K[2, j]
            J_r[k, j] = v
            acc -= v * x_p[j]
        d_r[k] = acc
    return True


@_inline
def grf_from_acceleration_into(p_com, feet, a, mass, u):
    """TIP stance forces ``u`` (2, 3) [N] for the body acceleration ``a`` (3,) [m/s^2]; False if singular.

    Twin of :func:`governors.tip.grf_from_acceleration`.
    """
    ok, length, sx, sy, d1, d2 = support_line(p_com, feet)
    if not ok:
        return False
    w1, w2 = lever_shares(length, d1, d2)
    split_force_into(sx, sy, w1, w2, mass * a[0], mass * a[1], mass * (a[2] - _G_Z), u)
    return True


# ------------------------------------------------------------------------------------ Python entry points


_LEVEL_FRAME = np.eye(3)
"""The contact frame of level ground (the Python entry points' default)."""


@_jit
def acceleration_rows(p_com, feet, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a):
    """Compiled :func:`governors.tip.acceleration_rows` (and ``force_split`` into ``M``) on level ground; False if
    singular (:func:`acceleration_rows_surface` on a slope)."""
    return acceleration_rows_into(p_com, feet, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, _LEVEL_FRAME)


@_jit
def acceleration_rows_surface(p_com, feet, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, F):
    """:func:`acceleration_rows` with the pyramids aligned with the surface frame ``F`` (3, 3)."""
    return acceleration_rows_into(p_com, feet, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, F)


@_jit
def constraint_rows(x_p, feet, K, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, J_r, d_r):
    """Compiled :func:`governors.tip.constraint_rows` into ``J_r``, ``d_r`` on level ground; False if singular."""
    return constraint_rows_into(x_p, feet, K, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, J_r, d_r, _LEVEL_FRAME)


@_jit
def constraint_rows_surface(x_p, feet, K, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, J_r, d_r, F):
    """:func:`constraint_rows` with the pyramids aligned with the surface frame ``F`` (3, 3)."""
    return constraint_rows_into(x_p, feet, K, mass, mu_1, mu_2, u_min, faces, M, J_a, d_a, J_r, d_r, F)


@_jit
def surface_frame(normal, F):
    """Compiled :func:`governors.tip.surface_frame` into ``F`` (3, 3) (unchecked)."""
    surface_frame_into(normal, F)


@_jit
def grf_from_acceleration(p_com, feet, a, mass, u):
    """Compiled :func:`governors.tip.grf_from_acceleration` into ``u`` (2, 3) [N]; False if singular."""
    return grf_from_acceleration_into(p_com, feet, a, mass, u)


@_jit
def constraint_values_batch(p_com, feet, a, mass, mu_1, mu_2, u_min, faces, h):
    """``h[n]`` (R,) [N]: the model constraint values of the acceleration ``a[n]`` for the CoM
    ``p_com[n]`` over ``feet[n]`` (the TIP forces of ``a[n]`` through :func:`pyramid_values_into`, for the
    pyramid ``faces``; R = 10 for the default); a singular support gives a row of NaN. Twin of
    :func:`governors.tip.acceleration_rows` applied to ``a``; the harness logs these as ``h_r`` / ``h_w``."""
    u = np.empty((2, 3))
    rows = 2 * (faces.shape[0] + 1)
    for n in range(p_com.shape[0]):
        if not grf_from_acceleration_into(p_com[n], feet[n], a[n], mass, u):
            for k in range(rows):
                h[n, k] = np.nan
            continue
        pyramid_values_into(u, mu_1, mu_2, u_min, faces, h[n])


@_inline
def to_surface_into(F, u):
    """The stance forces ``u`` (2, 3) [N] in place in the surface frame ``F`` (3, 3), rows ``t_1, t_2, n``."""
    for i in range(2):
        a, b, c = u[i, 0], u[i, 1], u[i, 2]
        for r in range(3):
            u[i, r] = F[r, 0] * a + F[r, 1] * b + F[r, 2] * c


@_jit
def constraint_values_rows(p_com, feet, a, mass, mu, u_min, faces, F, h):
    """:func:`constraint_values_batch` with one coefficient per row ``mu`` (n,) (both feet; what the enforcer was
    given at that step) and each foot's pyramid in the surface frame ``F`` (3, 3), rows ``t_1, t_2, n`` (level
    ground, ``F[2, 2] == 1``: the world components, the same arithmetic as :func:`constraint_values_batch`); R rows
    for the pyramid ``faces``."""
    u = np.empty((2, 3))
    rows = 2 * (faces.shape[0] + 1)
    tilted = F[2, 2] != 1.0
    for n in range(p_com.shape[0]):
        if not grf_from_acceleration_into(p_com[n], feet[n], a[n], mass, u):
            for k in range(rows):
                h[n, k] = np.nan
            continue
        if tilted:
            to_surface_into(F, u)
        pyramid_values_into(u, mu[n], mu[n], u_min, faces, h[n])


@_jit
def acceleration_rows_bound(p_com, feet, hips, mass, mu_1, mu_2, u_min, f_max, faces, M, J_a, d_a, F):
    """Compiled :func:`governors.tip.acceleration_rows` with the force bound (:func:`acceleration_rows_bound_into`)
    in the surface frame ``F`` (3, 3); False if singular."""
    return acceleration_rows_bound_into(p_com, feet, hips, mass, mu_1, mu_2, u_min, f_max, faces, M, J_a, d_a, F)


@_jit
def constraint_rows_bound(x_p, feet, hips, K, mass, mu_1, mu_2, u_min, f_max, faces, M, J_a, d_a, J_r, d_r, F):
    """Compiled :func:`governors.tip.constraint_rows` with the force bound (:func:`constraint_rows_bound_into`);
    False if singular."""
    return constraint_rows_bound_into(x_p, feet, hips, K, mass, mu_1, mu_2, u_min, f_max, faces, M, J_a, d_a, J_r,
                                      d_r, F)


@_jit
def constraint_values_rows_bound(p_com, feet, hips, a, mass, mu, u_min, f_max, faces, F, h):
    """:func:`constraint_values_rows` with each foot's force-bound row ``F_max - n_leg . u`` after its ``u_n -
    u_min`` (``hips[n]`` (2, 3) the stance legs' hips of row ``n``; ``R = 2 (F + 2)`` rows). The harness logs
    these with ``[model] constraints`` holding ``"force_bound"``."""
    u = np.empty((2, 3))
    n_faces = faces.shape[0]
    stride = n_faces + 2
    tilted = F[2, 2] != 1.0
    for n in range(p_com.shape[0]):
        if not grf_from_acceleration_into(p_com[n], feet[n], a[n], mass, u):
            for k in range(2 * stride):
                h[n, k] = np.nan
            continue
        bound_values_into(u, feet[n], hips[n], f_max, stride, n_faces, h[n])
        if tilted:
            to_surface_into(F, u)
        pyramid_values_stride_into(u, mu[n], mu[n], u_min, faces, h[n], stride)


@_inline
def smallest_axial_force_into(mu, u_min, nx, ny, nz, faces, F):
    """Twin of :func:`governors.tip.smallest_axial_force` for the unit leg axis ``(nx, ny, nz)`` (world) and the
    surface frame ``F`` (3, 3) (unchecked)."""
    a0 = F[0, 0] * nx + F[0, 1] * ny + F[0, 2] * nz
    a1 = F[1, 0] * nx + F[1, 1] * ny + F[1, 2] * nz
    a2 = F[2, 0] * nx + F[2, 1] * ny + F[2, 2] * nz
    n_faces = faces.shape[0]
    least = math.inf
    for k in range(n_faces):
        j = (k + 1) % n_faces
        det = faces[k, 0] * faces[j, 1] - faces[k, 1] * faces[j, 0]
        if abs(det) < 1e-12:
            continue
        t1 = mu * (faces[j, 1] - faces[k, 1]) / det
        t2 = mu * (faces[k, 0] - faces[j, 0]) / det
        value = a2 + a0 * t1 + a1 * t2
        if value < least:
            least = value
    if least < 0.0:
        return -math.inf
    return u_min * least


@_inline
def bound_conflict_into(feet, hips, mu_1, mu_2, u_min, f_max, faces, F):
    """Twin of :func:`governors.tip.bound_conflict` (``F``: the surface frame; False when ``f_max`` is not finite)."""
    if not math.isfinite(f_max):
        return False
    for i in range(2):
        nx, ny, nz = leg_axis(feet, hips, i)
        if smallest_axial_force_into(mu_1 if i == 0 else mu_2, u_min, nx, ny, nz, faces, F) > f_max:
            return True
    return False


@_jit
def bound_conflict(feet, hips, mu_1, mu_2, u_min, f_max, faces, F):
    """Compiled :func:`governors.tip.bound_conflict` (:func:`bound_conflict_into`)."""
    return bound_conflict_into(feet, hips, mu_1, mu_2, u_min, f_max, faces, F)


@_inline
def bound_ok(hips, f_max):
    """True if the force bound's inputs are usable: ``f_max`` not NaN and, when finite, ``hips`` (2, 3) finite
    (``f_max = inf``: the bound off, ``hips`` not read)."""
    if f_max != f_max:
        return False
    if math.isinf(f_max):
        return True
    for i in range(2):
        for k in range(3):
            if not math.isfinite(hips[i, k]):
                return False
    return True


# ------------------------------------------------------------------------------------ the workspace rows
@_inline
def workspace_foot_rows_into(v_com, feet, hips, R, i, mass, ranges, preview_s, J, d, r):
    """Stance foot ``i``'s six workspace rows ``h = J[r:r+6] a + d[r:r+6]`` [N] (``r_max - r, r - r_min,
    phi_max - phi, ...``; joints at ``p + v T + a T^2 / 2`` linearised about the current CoM, scaled by
    ``2 m / T^2``, angles by the arc of the leg length). Twin of :func:`governors.tip.workspace_rows`."""
    ex = feet[i, 0] - hips[i, 0]
    ey = feet[i, 1] - hips[i, 1]
    ez = feet[i, 2] - hips[i, 2]
    lx = R[0, 0] * ex + R[1, 0] * ey + R[2, 0] * ez
    ly = R[0, 1] * ex + R[1, 1] * ey + R[2, 1] * ez
    lz = R[0, 2] * ex + R[1, 2] * ey + R[2, 2] * ez
    rho_true = math.sqrt(ly * ly + lz * lz)
    length = math.sqrt(lx * lx + rho_true * rho_true)
    rho = max(rho_true, _MIN_LEG)
    r2 = max(lx * lx + ly * ly + lz * lz, _MIN_LEG * _MIN_LEG)
    rr = math.sqrt(r2)
    T = preview_s
    s = 2.0 * mass / (T * T)
    for k in range(3):
        if k == 0:
            q = length
            w = 1.0
            a0, a1, a2 = lx / rr, ly / rr, lz / rr
        elif k == 1:
            q = math.atan2(ly, -lz)
            w = length
            a0, a1, a2 = 0.0, -lz / (rho * rho), ly / (rho * rho)
        else:
            q = math.atan2(-lx, rho_true)
            w = length
            a0, a1, a2 = -rho / r2, lx * ly / (rho * r2), lx * lz / (rho * r2)
        # G = -(dq/dl) R^T: world gradient of the joint in the CoM
        g0 = -(a0 * R[0, 0] + a1 * R[0, 1] + a2 * R[0, 2])
        g1 = -(a0 * R[1, 0] + a1 * R[1, 1] + a2 * R[1, 2])
        g2 = -(a0 * R[2, 0] + a1 * R[2, 1] + a2 * R[2, 2])
        gv = T * (g0 * v_com[0] + g1 * v_com[1] + g2 * v_com[2])
        row = r + 2 * k
        J[row, 0] = -mass * w * g0
        J[row, 1] = -mass * w * g1
        J[row, 2] = -mass * w * g2
        d[row] = s * w * (ranges[k, 1] - q - gv)
        J[row + 1, 0] = mass * w * g0
        J[row + 1, 1] = mass * w * g1
        J[row + 1, 2] = mass * w * g2
        d[row + 1] = s * w * (q - ranges[k, 0] + gv)


@_jit
def workspace_rows(v_com, feet, hips, R, mass, ranges, preview_s, J_a, d_a):
    """The twelve workspace rows of a stance pair into ``J_a`` (>= 12, 3), ``d_a`` (>= 12,): foot 1's six first
    (:func:`workspace_foot_rows_into`; twin of :func:`governors.tip.workspace_rows`)."""
    workspace_foot_rows_into(v_com, feet, hips, R, 0, mass, ranges, preview_s, J_a, d_a, 0)
    workspace_foot_rows_into(v_com, feet, hips, R, 1, mass, ranges, preview_s, J_a, d_a, 6)


@_jit
def workspace_values_batch(v_com, feet, hips, R, a, mass, ranges, preview_s, J, d, h, col):
    """``h[n, col:col + 12]`` [N]: the workspace rows of row ``n`` at the acceleration ``a[n]`` (3,), for the CoM
    velocity ``v_com[n]``, ``feet[n]``, ``hips[n]`` (2, 3) and ``R[n]`` (3, 3) (:func:`workspace_rows`); ``J``
    (>= 12, 3), ``d`` (>= 12,) scratch. The harness logs these with ``[model] constraints`` holding
    ``"workspace"``."""
    for n in range(a.shape[0]):
        workspace_foot_rows_into(v_com[n], feet[n], hips[n], R[n], 0, mass, ranges, preview_s, J, d, 0)
        workspace_foot_rows_into(v_com[n], feet[n], hips[n], R[n], 1, mass, ranges, preview_s, J, d, 6)
        for k in range(12):
            h[n, col + k] = J[k, 0] * a[n, 0] + J[k, 1] * a[n, 1] + J[k, 2] * a[n, 2] + d[k]


@_inline
def workspace_ok(hips, R, ranges, preview_s):
    """True if the workspace rows' inputs are usable: ``preview_s`` NaN (the rows off: nothing else read) or finite
    and > 0, with ``hips`` (2, 3), ``R`` (3, 3) finite and ``ranges`` (3, 2) not NaN (an infinite bound gives an
    infinite, never violated, row)."""
    if preview_s != preview_s:
        return True
    if not (math.isfinite(preview_s) and preview_s > 0.0):
        return False
    for i in range(2):
        for k in range(3):
            if not math.isfinite(hips[i, k]):
                return False
    for i in range(3):
        for k in range(3):
            if not math.isfinite(R[i, k]):
                return False
        if ranges[i, 0] != ranges[i, 0] or ranges[i, 1] != ranges[i, 1]:
            return False
    return True


@_jit
def workspace_inputs_ok(hips, R, ranges, preview_s):
    """Compiled :func:`workspace_ok` (callable from Python; shapes (2, 3), (3, 3), (3, 2) checked by the caller)."""
    return workspace_ok(hips, R, ranges, preview_s)
