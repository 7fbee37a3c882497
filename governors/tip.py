"""Triangular-inverted-pendulum (TIP) GRF model and the constraint rows (paper IV; docs/tip.md).

The readable reference; :mod:`governors.tip_fast` is its compiled twin, the one that every compiled
path calls (the ERG kernel, the ``gi_numba`` QP and MPC, the MPC's stage rows, the harness's logged
constraint values). The tests hold the two equal (1e-12).

Reading used here (docs/design.md section 5, docs/tip.md):

* force balance ``u_1 + u_2 = m (a - g)`` with the body PD ``a = K (x_r - x_p)``;
* distribution, with ``s`` the unit horizontal vector from foot 2 to foot 1,
  ``e = z x s`` and ``d_i`` the signed distance along the support line from the
  CoM's ground projection to foot i (``d_1 = s.(f_1 - p)``, ``d_2 = s.(p - f_2)``,
  both > 0 when the CoM projects between the feet, where they equal the paper's ``|d_i|``):
  ``s.u_1 = s.u_2``, ``d_1 u_1z = d_2 u_2z``, ``d_1 e.u_1 = d_2 e.u_2``.

Because these rows are written in the (s, e, z) basis the system ``A u = b``
has a closed-form solution: the net force ``F`` is split evenly along ``s`` and
by the lever rule (``d_2 / L`` to foot 1, ``d_1 / L`` to foot 2, ``L = d_1 + d_2``)
along ``e`` and ``z``. :func:`distribution_matrix` builds ``A`` itself, for tests
and for the QP's equality rows.

The GRF are affine in the reference, ``u = G x_r + g_0``; stacking the four-face
friction pyramid and the minimum normal force of both feet gives
``h = J_r x_r + d_r >= 0`` (10 rows: foot 1 rows 0-4, foot 2 rows 5-9, each
``[mu u_z - u_x, mu u_z + u_x, mu u_z - u_y, mu u_z + u_y, u_z - u_min]``).

Slopes: each foot's pyramid is written in the contact frame ``(t_1, t_2, n)`` of the ground plane whose
normal the observation carries (:func:`surface_frame`, :func:`foot_pyramid`; the world basis on level
ground, the default): the faces ``mu u_n -+ u_1``, ``mu u_n -+ u_2`` and ``u_n - u_min`` of the force's
surface-frame components. The TIP split of the net force (above) is the paper's either way: a slope changes
only which directions the pyramid limits. The friction coefficient may differ per foot (``mu_s`` a pair).
"""

from __future__ import annotations

import math

import numpy as np

from plant.exceptions import InputError, SingularSupportError, UnknownNameError
from plant.params import GRAVITY_MPS2

MIN_SUPPORT_LENGTH_M = 1e-6
"""Horizontal foot separation below which the TIP support is singular [m]."""

ROWS_PER_FOOT = 5
"""Constraint rows per stance foot of the default pyramid: four faces and the minimum normal force."""
FACES_PER_FOOT = 4
"""Friction-pyramid faces per stance foot of the default pyramid (the first :data:`FACES_PER_FOOT` of its rows)."""
N_ROWS = 2 * ROWS_PER_FOOT
"""Constraint rows of one stance pair with the default pyramid."""

PYRAMID_FACE_COUNTS = (4, 8, 16)
"""Faces per foot a pyramid may have (:func:`pyramid_faces`): 4 (the paper's), 8 and 16."""
PYRAMID_KINDS = ("outer", "inner")
"""``outer``: the faces touch the cone ``|u_t| <= mu u_z`` (the polygon circumscribes its circle; the
paper's four faces); ``inner``: the polygon is inscribed in it (every admitted force is inside the cone)."""
MAX_FACES_PER_FOOT = max(PYRAMID_FACE_COUNTS)
"""The most faces per foot (the compiled kernels size their buffers for it)."""
MAX_BOUND_ROWS_PER_FOOT = 1
"""Force-bound rows per stance foot at most (``[model] constraints`` with ``"force_bound"``: one axial row)."""
WORKSPACE_ROWS_PER_FOOT = 6
"""Workspace rows per stance foot: ``r_max - r, r - r_min, phi_max - phi, phi - phi_min, gamma_max - gamma,
gamma - gamma_min`` (linearised, scaled to newtons; :func:`workspace_rows`)."""
WORKSPACE_ROWS = 2 * WORKSPACE_ROWS_PER_FOOT
"""Workspace rows of one stance pair (their own block after both feet's force rows; :func:`row_class_slices`)."""
MAX_ROWS = 2 * (MAX_FACES_PER_FOOT + 1 + MAX_BOUND_ROWS_PER_FOOT) + WORKSPACE_ROWS
"""Constraint rows of one stance pair with the most faces, the force bound and the workspace rows."""

ROW_CLASSES = ("friction", "unilateral", "force_bound", "workspace")
"""The classes of constraint rows: within a foot's force rows the pyramid's faces (``friction``), the minimum normal
force (``unilateral``), the leg's axial force bound (``force_bound``, optional); then, after both feet's force rows,
the block of the stance legs' joint ranges (``workspace``, optional: foot 1's six rows, then foot 2's; docs/tip.md)."""
MIN_LEG_LENGTH_M = 1e-9
"""Foot-to-hip distance below which the leg's axis is taken as world z (a degenerate leg) [m]."""

GRAVITY_Z_MPS2 = float(GRAVITY_MPS2[2])
"""The vertical component of :data:`plant.params.GRAVITY_MPS2` [m/s^2] (negative: z is up)."""


def support_line(p_com: np.ndarray, feet: np.ndarray) -> tuple[float, float, float, float, float]:
    """The support line as plain numbers: ``(L, s_x, s_y, d_1, d_2)``.

    Parameters
    ----------
    p_com : ndarray (3,)
        CoM position, world frame [m] (only x, y are read).
    feet : ndarray (2, 3)
        Stance foot positions ``[f_1, f_2]``, world frame [m].

    Returns
    -------
    L : float
        Horizontal foot separation ``|f_1 - f_2|_xy`` [m].
    s_x, s_y : float
        The unit horizontal vector ``s`` from foot 2 to foot 1 [-].
    d_1, d_2 : float
        Signed distances along ``s`` from the CoM projection to foot 1 and from foot 2
        (``d_1 + d_2 = L``) [m].

    Raises
    ------
    SingularSupportError
        If the feet are closer than :data:`MIN_SUPPORT_LENGTH_M` horizontally.
    """
    dx = float(feet[0, 0] - feet[1, 0])
    dy = float(feet[0, 1] - feet[1, 1])
    length = math.hypot(dx, dy)
    if not length > MIN_SUPPORT_LENGTH_M:
        raise SingularSupportError(
            f"TIP support is singular: stance feet {feet[0].tolist()} and {feet[1].tolist()} are "
            f"{length:.3g} m apart horizontally (need > {MIN_SUPPORT_LENGTH_M} m)"
        )
    sx = dx / length
    sy = dy / length
    d1 = sx * (float(feet[0, 0]) - float(p_com[0])) + sy * (float(feet[0, 1]) - float(p_com[1]))
    return length, sx, sy, d1, length - d1


def support_geometry(p_com: np.ndarray, feet: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Support-line basis and lever arms.

    Parameters
    ----------
    p_com : ndarray (3,)
        CoM position, world frame [m].
    feet : ndarray (2, 3)
        Stance foot positions ``[f_1, f_2]``, world frame [m].

    Returns
    -------
    s : ndarray (3,)
        Unit horizontal vector from foot 2 to foot 1 [-].
    e : ndarray (3,)
        ``z x s``, the horizontal normal of the support line [-].
    d1, d2 : float
        Signed distances along ``s`` from the CoM projection to foot 1 and from foot 2 [m].

    Raises
    ------
    SingularSupportError
        If the feet are closer than :data:`MIN_SUPPORT_LENGTH_M` horizontally.
    """
    _, sx, sy, d1, d2 = support_line(p_com, feet)
    return np.array([sx, sy, 0.0]), np.array([-sy, sx, 0.0]), d1, d2


def force_split(p_com: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """Matrix ``M`` (6, 3) with ``[u_1; u_2] = M F`` for a net contact force ``F`` [-]."""
    s, e, d1, d2 = support_geometry(p_com, feet)
    length = d1 + d2
    z = np.array([0.0, 0.0, 1.0])
    even = 0.5 * np.outer(s, s)
    lever = np.outer(e, e) + np.outer(z, z)
    return np.vstack((even + (d2 / length) * lever, even + (d1 / length) * lever))


def distribution_matrix(p_com: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """The paper's ``A`` (6, 6): ``A [u_1; u_2] = [F; 0]`` (force balance + eq. 10 as read here)."""
    s, e, d1, d2 = support_geometry(p_com, feet)
    z = np.array([0.0, 0.0, 1.0])
    A = np.zeros((6, 6))
    A[0:3, 0:3] = np.eye(3)
    A[0:3, 3:6] = np.eye(3)
    A[3, 0:3], A[3, 3:6] = s, -s
    A[4, 0:3], A[4, 3:6] = d1 * z, -d2 * z
    A[5, 0:3], A[5, 3:6] = d1 * e, -d2 * e
    return A


def grf_from_acceleration(p_com: np.ndarray, feet: np.ndarray, a: np.ndarray, mass: float) -> np.ndarray:
    """TIP stance forces (2, 3) [N] that produce the body acceleration ``a`` (3,) [m/s^2]."""
    return (force_split(p_com, feet) @ (mass * (np.asarray(a, dtype=float) - GRAVITY_MPS2))).reshape(2, 3)


def grf(x_p: np.ndarray, x_r: np.ndarray, feet: np.ndarray, K: np.ndarray, mass: float) -> np.ndarray:
    """TIP estimate of the two stance GRF (2, 3) [N] under the body PD ``a = K (x_r - x_p)``.

    Parameters
    ----------
    x_p : ndarray (6,)
        Plant ``[p_B, v_B]`` [m, m/s].
    x_r : ndarray (6,)
        Reference ``[p_ref, v_ref]`` [m, m/s].
    feet : ndarray (2, 3)
        Stance foot positions [m].
    K : ndarray (3, 6)
        PD gains ``[K_p, K_d]`` [1/s^2, 1/s].
    mass : float
        Body mass [kg].
    """
    return grf_from_acceleration(x_p[0:3], feet, K @ (x_r - x_p), mass)


def _exact(value: float) -> float:
    """``value`` with the rounding of ``cos``/``sin`` at multiples of 90 degrees removed (0, +-1 exactly)."""
    for exact in (0.0, 1.0, -1.0):
        if abs(value - exact) < 1e-15:
            return exact
    return value


def _check_pyramid(n_faces: int, pyramid: str) -> int:
    if isinstance(n_faces, bool) or n_faces not in PYRAMID_FACE_COUNTS:
        raise InputError("pyramid_faces", n_faces, f"one of {list(PYRAMID_FACE_COUNTS)}")
    if pyramid not in PYRAMID_KINDS:
        raise UnknownNameError("pyramid", pyramid, list(PYRAMID_KINDS))
    return int(n_faces)


def pyramid_faces(n_faces: int = FACES_PER_FOOT, pyramid: str = "outer") -> np.ndarray:
    """The faces of a foot's friction pyramid: ``(n_faces, 2)`` rows ``[c_k, s_k]`` [-], face ``k`` being
    ``mu u_z - (c_k u_x + s_k u_y) >= 0`` with ``mu`` the face coefficient (:func:`face_coefficient`), read-only.

    ``(c_k, s_k) = (cos theta_k, sin theta_k)`` is the face's outward horizontal normal. ``outer``:
    ``theta_k = 2 pi k / n`` (with ``mu = mu_s`` each face touches the cone ``|u_t| <= mu_s u_z``); ``inner``:
    ``theta_k = pi/4 + pi/n + 2 pi k / n`` (with ``mu = mu_s cos(pi / n)`` the polygon's corners are on the
    cone, at ``pi/4 + 2 pi j / n``). The angles make the sets nested: every outer polygon holds the normals of
    the fewer-faced ones (more faces: a tighter set, toward the cone from outside), every inner polygon the
    corners of the fewer-faced ones (more faces: a larger set, toward the cone from inside), and every inner
    set lies inside every outer one. Four faces, outer or inner, are the paper's normals in the row order of
    :func:`foot_pyramid`: ``mu u_z - u_x, mu u_z + u_x, mu u_z - u_y, mu u_z + u_y``.

    Raises
    ------
    InputError
        If ``n_faces`` is not one of :data:`PYRAMID_FACE_COUNTS` or ``pyramid`` not one of :data:`PYRAMID_KINDS`.
    """
    n = _check_pyramid(n_faces, pyramid)
    if n == FACES_PER_FOOT:  # outer or inner: the same four normals (inner differs in its coefficient)
        table = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    else:
        offset = 0.0 if pyramid == "outer" else math.pi / 4 + math.pi / n
        angles = offset + 2.0 * math.pi * np.arange(n) / n
        table = np.array([[_exact(math.cos(t)), _exact(math.sin(t))] for t in angles])
    table.setflags(write=False)
    return table


def face_coefficient(mu_s: float, n_faces: int = FACES_PER_FOOT, pyramid: str = "outer") -> float:
    """The coefficient ``mu`` of a pyramid's faces ``mu u_z - (c_k u_x + s_k u_y) >= 0`` for the friction
    coefficient ``mu_s`` [-]: ``mu_s`` (outer), ``mu_s cos(pi / n)`` (inner; four faces: ``mu_s / sqrt(2)``,
    computed so, as the scenario's ``[model] pyramid = "inner"`` always has). What the enforcers get as
    ``Observation.mu_s`` (:func:`pyramid_faces` gives the normals, ``Observation.friction_faces``)."""
    n = _check_pyramid(n_faces, pyramid)
    if pyramid == "outer":
        return float(mu_s)
    if n == FACES_PER_FOOT:
        return float(mu_s) / math.sqrt(2.0)
    return float(mu_s) * math.cos(math.pi / n)


DEFAULT_FACES = pyramid_faces()
"""The paper's four-face pyramid's normals (``pyramid_faces(4, "outer")``)."""


def rows_per_foot(faces: np.ndarray = DEFAULT_FACES, n_bound: int = 0) -> int:
    """Constraint rows per stance foot for the pyramid ``faces``: one per face, the minimum normal force, and
    ``n_bound`` (0 or 1) force-bound rows."""
    return int(np.shape(faces)[0]) + 1 + int(n_bound)


def n_rows(faces: np.ndarray = DEFAULT_FACES, n_bound: int = 0, workspace: bool = False) -> int:
    """Constraint rows of one stance pair for the pyramid ``faces`` (and ``n_bound`` force-bound rows per foot, and
    with ``workspace`` the :data:`WORKSPACE_ROWS` block after them)."""
    return 2 * rows_per_foot(faces, n_bound) + (WORKSPACE_ROWS if workspace else 0)


def bound_count(force_max_N: float) -> int:
    """Force-bound rows per foot for the bound ``force_max_N`` [N]: 1 if finite, 0 if ``inf`` (the bound off)."""
    return 1 if math.isfinite(force_max_N) else 0


def workspace_on(preview_s: float) -> bool:
    """True with the workspace rows on: a finite preview time ``preview_s`` [s] (NaN, the observation's default,
    or ``inf``: off)."""
    return math.isfinite(preview_s)


def row_class_slices(faces: np.ndarray = DEFAULT_FACES, n_bound: int = 0,
                     workspace: bool = False) -> dict[str, np.ndarray]:
    """The row indices (of the ``n_rows(faces, n_bound, workspace)`` rows of a stance pair) of each class of
    :data:`ROW_CLASSES`, both feet: ``{"friction": ..., "unilateral": ..., "force_bound": ..., "workspace": ...}``
    (``force_bound`` empty when ``n_bound`` is 0, ``workspace`` empty without ``workspace``; the workspace rows are
    the block after both feet's force rows, foot 1's six first)."""
    n_faces = int(np.shape(faces)[0])
    per_foot = rows_per_foot(faces, n_bound)
    feet = per_foot * np.arange(2)
    return {
        "friction": (feet[:, None] + np.arange(n_faces)[None, :]).ravel(),
        "unilateral": feet + n_faces,
        "force_bound": (feet[:, None] + n_faces + 1 + np.arange(int(n_bound))[None, :]).ravel(),
        "workspace": 2 * per_foot + np.arange(WORKSPACE_ROWS if workspace else 0),
    }


def leg_axes(feet: np.ndarray, hips: np.ndarray) -> np.ndarray:
    """The unit vectors ``n_leg`` (2, 3) from each stance foot to its hip, world frame [-]: the axis of a massless
    prismatic leg, along which it carries its axial (compressive) force ``n_leg . u``. A leg shorter than
    :data:`MIN_LEG_LENGTH_M` gets world z."""
    out = np.empty((2, 3))
    for i in range(2):
        v = np.asarray(hips[i], dtype=float) - np.asarray(feet[i], dtype=float)
        length = math.sqrt(float(v @ v))
        out[i] = v / length if length > MIN_LEG_LENGTH_M else (0.0, 0.0, 1.0)
    return out


LEVEL_NORMAL = np.array([0.0, 0.0, 1.0])
"""The surface normal of level ground (world z)."""


def surface_frame(normal: np.ndarray | None = None) -> np.ndarray:
    """The contact frame (3, 3) of a ground plane with unit ``normal`` (world): rows ``t_1, t_2, n`` [-].

    ``t_1 = (y x n) / |y x n|`` (for a plane tilted about world y, the uphill in-plane axis ``(cos, 0, sin)``,
    as the plant's friction axes, docs/plant.md 2c), ``t_2 = n x t_1``. ``None`` or ``(0, 0, 1)``: the identity
    (level ground; the world's axes).

    Raises
    ------
    InputError
        If ``normal`` is not a finite unit vector (to 1e-9) or is parallel to world y.
    """
    if normal is None:
        return np.eye(3)
    n = np.asarray(normal, dtype=float)
    if n.shape != (3,) or not np.all(np.isfinite(n)) or abs(float(n @ n) - 1.0) > 1e-9:
        raise InputError("surface_normal", n.tolist() if n.ndim else n, "a finite unit vector (3,), world frame")
    if n[0] == 0.0 and n[1] == 0.0 and n[2] == 1.0:
        return np.eye(3)
    t1 = np.cross([0.0, 1.0, 0.0], n)
    length = float(np.linalg.norm(t1))
    if not length > 1e-9:
        raise InputError("surface_normal", n.tolist(), "a normal not parallel to world y")
    t1 /= length
    return np.array([t1, np.cross(n, t1), n])


def foot_pyramid(mu: float, faces: np.ndarray = DEFAULT_FACES, normal: np.ndarray | None = None) -> np.ndarray:
    """One foot's rows ``C_f`` (F + 1, 3) on its force ``u`` (world) [-]: ``C_f u + [0, ..., 0, -u_min] >= 0`` is
    ``mu u_n - (c_k u_1 + s_k u_2) >= 0`` for each face normal of ``faces`` (:func:`pyramid_faces`; ``mu`` the
    face coefficient, :func:`face_coefficient`), then ``u_n - u_min >= 0``, with ``(u_1, u_2, u_n)`` the force in
    the surface frame (:func:`surface_frame`; the faces lie in the surface's tangent plane). The default is
    ``[mu u_n - u_1, mu u_n + u_1, mu u_n - u_2, mu u_n + u_2, u_n - u_min] >= 0``; on level ground (``normal``
    ``None``, the default) ``(u_1, u_2, u_n) = (u_x, u_y, u_z)``."""
    faces = np.asarray(faces, dtype=float)
    local = np.empty((faces.shape[0] + 1, 3))
    local[:-1, 0] = 0.0 - faces[:, 0]  # no -0.0 entries
    local[:-1, 1] = 0.0 - faces[:, 1]
    local[:-1, 2] = mu
    local[-1] = (0.0, 0.0, 1.0)
    if normal is None:
        return local
    frame = surface_frame(normal)
    return local if frame[2, 2] == 1.0 else local @ frame


def foot_coefficients(mu_s: float | tuple[float, float]) -> tuple[float, float]:
    """``(mu_1, mu_2)`` from one friction coefficient for both feet or a pair, one per foot [-]."""
    if np.ndim(mu_s) == 0:
        return float(mu_s), float(mu_s)
    mu_1, mu_2 = mu_s
    return float(mu_1), float(mu_2)


def friction_rows(mu_s: float | tuple[float, float], u_min: float, faces: np.ndarray = DEFAULT_FACES,
                  normal: np.ndarray | None = None, axes: np.ndarray | None = None,
                  force_max_N: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """Constraint rows on the stacked forces: ``h = C u + c >= 0`` with ``C`` (R, 6), ``c`` (R,),
    ``R = n_rows(faces, n_bound)`` (10 for the default pyramid): foot 1's rows first, each foot its faces, then
    ``u_n - u_min``, then (with a finite ``force_max_N``) the force bound ``F_max - n_leg . u >= 0``.

    ``mu_s`` is one friction coefficient for both feet, or a pair ``(mu_1, mu_2)`` [-]; ``normal``: the ground
    plane's normal, each foot's pyramid aligned with it (default level, :func:`foot_pyramid`); ``axes`` (2, 3): each
    stance leg's unit axis foot to hip (:func:`leg_axes`), read only with a finite ``force_max_N`` [N].
    """
    n_bound = bound_count(force_max_N)
    per_foot = rows_per_foot(faces, n_bound)
    n_faces = int(np.shape(faces)[0])
    C = np.zeros((2 * per_foot, 6))
    c = np.zeros(2 * per_foot)
    for foot, mu in enumerate(foot_coefficients(mu_s)):
        r = per_foot * foot
        C[r : r + n_faces + 1, 3 * foot : 3 * foot + 3] = foot_pyramid(mu, faces, normal)
        c[r + n_faces] = -u_min
        if n_bound:
            C[r + n_faces + 1, 3 * foot : 3 * foot + 3] = -np.asarray(axes[foot], dtype=float)
            c[r + n_faces + 1] = force_max_N
    return C, c


def acceleration_rows(
    p_com: np.ndarray, feet: np.ndarray, mass: float, mu_s: float | tuple[float, float], u_min: float,
    faces: np.ndarray = DEFAULT_FACES, normal: np.ndarray | None = None, hips: np.ndarray | None = None,
    force_max_N: float = math.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """Constraint rows on the body acceleration: ``h = J_a a + d_a >= 0`` (R, 3), (R,) (R = 10 by default).

    ``mu_s``: one friction coefficient, or a pair (one per foot) [-]; ``faces``: the pyramid
    (:func:`pyramid_faces`); ``normal``: the ground plane's normal (default level): the TIP split of the net
    force is unchanged, each foot's pyramid is aligned with the surface (:func:`friction_rows`); ``hips`` (2, 3):
    the stance legs' hips, world [m], and ``force_max_N`` [N]: the force bound of each leg's axis from its foot to
    its hip (off, and ``hips`` not read, when ``force_max_N`` is ``inf``, the default).
    """
    axes = leg_axes(feet, hips) if bound_count(force_max_N) else None
    C, c = friction_rows(mu_s, u_min, faces, normal, axes, force_max_N)
    CM = C @ force_split(p_com, feet)
    return mass * CM, c - mass * (CM @ GRAVITY_MPS2)


def constraint_rows(
    x_p: np.ndarray, feet: np.ndarray, K: np.ndarray, mass: float, mu_s: float | tuple[float, float], u_min: float,
    faces: np.ndarray = DEFAULT_FACES, normal: np.ndarray | None = None, hips: np.ndarray | None = None,
    force_max_N: float = math.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's ``J_r`` (R, 6) and ``d_r`` (R,): ``h_r = J_r x_r + d_r >= 0`` (eq. 11-13; R = 10 by default);
    ``faces``, ``normal``, ``hips`` and ``force_max_N`` as :func:`acceleration_rows`."""
    J_a, d_a = acceleration_rows(x_p[0:3], feet, mass, mu_s, u_min, faces, normal, hips, force_max_N)
    J_r = J_a @ K
    return J_r, d_a - J_r @ x_p


def constraint_values(
    x_p: np.ndarray, x_ref: np.ndarray, feet: np.ndarray, K: np.ndarray, mass: float,
    mu_s: float | tuple[float, float], u_min: float, faces: np.ndarray = DEFAULT_FACES,
    normal: np.ndarray | None = None, hips: np.ndarray | None = None, force_max_N: float = math.inf,
) -> np.ndarray:
    """``h(x_p, x_ref)`` (R,) [N]: the model constraint values for an applied reference (arguments as
    :func:`constraint_rows`)."""
    J_r, d_r = constraint_rows(x_p, feet, K, mass, mu_s, u_min, faces, normal, hips, force_max_N)
    return J_r @ x_ref + d_r


def smallest_axial_force(mu: float, u_min: float, axis: np.ndarray, faces: np.ndarray = DEFAULT_FACES,
                         normal: np.ndarray | None = None) -> float:
    """The smallest axial force ``n_leg . u`` [N] of a foot force ``u`` that keeps the foot's friction and
    unilateral rows (``u`` in the pyramid of ``faces`` with face coefficient ``mu``, ``u_n >= u_min``), for the unit
    leg ``axis`` (3,) (world); ``-inf`` if unbounded below.

    Per unit normal force the pyramid's section is the polygon ``{t : c_k t_1 + s_k t_2 <= mu}``; the linear
    ``n_n + n_t . t`` takes its least value ``m`` at a vertex (consecutive faces meet there). With ``m > 0`` the
    least axial force is ``u_min m`` (at ``u_n = u_min``); otherwise the axial force can be made as small as wanted
    (``m = 0``: 0 at ``u_min``... and below by a larger ``u_n`` if ``m < 0``), so the value is ``u_min m`` or
    ``-inf``.
    """
    n = surface_frame(normal) @ np.asarray(axis, dtype=float)
    faces = np.asarray(faces, dtype=float)
    least = math.inf
    for k in range(faces.shape[0]):
        a = faces[k]
        b = faces[(k + 1) % faces.shape[0]]
        det = a[0] * b[1] - a[1] * b[0]
        if abs(det) < 1e-12:
            continue
        t1 = mu * (b[1] - a[1]) / det
        t2 = mu * (a[0] - b[0]) / det
        least = min(least, n[2] + n[0] * t1 + n[1] * t2)
    if least < 0.0:
        return -math.inf
    return u_min * least


def bound_conflict(feet: np.ndarray, hips: np.ndarray, mu_s: float | tuple[float, float], u_min: float,
                   force_max_N: float, faces: np.ndarray = DEFAULT_FACES, normal: np.ndarray | None = None) -> bool:
    """True if the force bound and the unilateral row cannot both hold at some stance foot: the foot's
    :func:`smallest_axial_force` exceeds ``force_max_N`` (e.g. ``u_min > F_max`` on a vertical leg). The row set is
    then empty whatever the acceleration (every enforcer reports ``"infeasible_rows"``); False with the bound off."""
    if not bound_count(force_max_N):
        return False
    axes = leg_axes(feet, hips)
    return any(smallest_axial_force(mu, u_min, axes[i], faces, normal) > force_max_N
               for i, mu in enumerate(foot_coefficients(mu_s)))


# --------------------------------------------------------------------------- the workspace rows (docs/tip.md)
DEFAULT_WORKSPACE_PREVIEW_S = 0.1
"""The preview time ``T`` of the workspace rows [s]: the CoM the command leads to is ``p + v T + a T^2 / 2``
(docs/tip.md "The workspace rows": 0.1 s, under half the paper's 0.25 s stance, where the linearisation's error
is measured)."""
WORKSPACE_JOINTS = ("leg_length", "hip_frontal", "hip_sagittal")
"""The joints of the workspace rows, in the order of a ``joint_ranges`` (3, 2) table's rows ``(min, max)``."""


def stance_joints(feet: np.ndarray, hips: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """``(r, phi, gamma)`` (2, 3) of the stance legs [m, rad, rad]: the inverse kinematics of the body-frame leg
    vector ``l_f = R_B^T (f - hip)`` (:func:`plant.kinematics.leg_ik`; ``phi = atan2(l_y, -l_z)``,
    ``gamma = atan2(-l_x, sqrt(l_y^2 + l_z^2))``, ``r = |l_f|``)."""
    out = np.empty((2, 3))
    R = np.asarray(rotation, dtype=float)
    for i in range(2):
        lx, ly, lz = R.T @ (np.asarray(feet[i], dtype=float) - np.asarray(hips[i], dtype=float))
        rho = math.hypot(ly, lz)
        out[i] = (math.sqrt(lx * lx + rho * rho), math.atan2(ly, -lz), math.atan2(-lx, rho))
    return out


def stance_joint_gradients(feet: np.ndarray, hips: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """``dq/dp_B`` (2, 3, 3) of the stance legs, rows ``(r, phi, gamma)``, columns the world CoM components [m/m,
    rad/m, rad/m]: the hip moves with the CoM, the attitude held and the foot fixed, so ``dl_f/dp_B = -R_B^T`` and
    ``dq/dp_B = J_leg^{-1} (-R_B^T)``. ``J_leg``'s columns are orthogonal (:mod:`plant.kinematics`), so the rows of
    ``J_leg^{-1}`` are its columns over their squared lengths: ``dr/dl = l/r``, ``dphi/dl = (0, -l_z, l_y)/rho^2``,
    ``dgamma/dl = (-rho, l_x l_y / rho, l_x l_z / rho) / r^2`` (``rho = sqrt(l_y^2 + l_z^2)``, both floored at
    :data:`MIN_LEG_LENGTH_M`)."""
    R = np.asarray(rotation, dtype=float)
    out = np.empty((2, 3, 3))
    for i in range(2):
        lx, ly, lz = R.T @ (np.asarray(feet[i], dtype=float) - np.asarray(hips[i], dtype=float))
        rho = max(math.hypot(ly, lz), MIN_LEG_LENGTH_M)
        r2 = max(lx * lx + ly * ly + lz * lz, MIN_LEG_LENGTH_M * MIN_LEG_LENGTH_M)
        r = math.sqrt(r2)
        d_l = np.array([[lx / r, ly / r, lz / r],
                        [0.0, -lz / (rho * rho), ly / (rho * rho)],
                        [-rho / r2, lx * ly / (rho * r2), lx * lz / (rho * r2)]])
        out[i] = -(d_l @ R.T)
    return out


def workspace_rows(v_com: np.ndarray, feet: np.ndarray, hips: np.ndarray, rotation: np.ndarray,
                   mass: float, joint_ranges: np.ndarray, preview_s: float = DEFAULT_WORKSPACE_PREVIEW_S,
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The workspace rows on the body acceleration: ``h = J_a a + d_a >= 0`` (12, 3), (12,) [N]: foot 1's six rows
    first, each foot ``r_max - r, r - r_min, phi_max - phi, phi - phi_min, gamma_max - gamma, gamma - gamma_min``.

    The joints are taken at the CoM the command leads to within the preview ``T = preview_s``,
    ``p_T = p + v T + a T^2 / 2`` (attitude held, hips moving with the CoM, stance feet fixed), linearised about the
    current CoM: ``q(p_T) ~= q(p) + G (p_T - p)``, ``G = dq/dp_B`` (:func:`stance_joint_gradients`). Each row is
    scaled to newtons with ``s = 2 m / T^2``, the net force that moves the CoM by one metre from rest within ``T``: a
    length margin ``dl`` is ``s dl``, an angle margin ``dq`` is ``s r dq`` (the arc of the current leg length). At
    ``v = 0, a = 0`` a row is ``s (bound - q)`` (``s r (bound - q)`` for the angles). ``joint_ranges`` (3, 2): the
    ``(min, max)`` of :data:`WORKSPACE_JOINTS`, as the plant's ``[actuators]`` ranges; an infinite bound gives an
    infinite ``d_a``. ``v_com`` (3,) the CoM velocity [m/s], ``hips`` (2, 3) the stance hips ``p_B + R_B l_h``,
    world [m] (they carry the CoM), ``rotation`` ``R_B`` (3, 3) body to world.
    """
    T = float(preview_s)
    s = 2.0 * mass / (T * T)
    q = stance_joints(feet, hips, rotation)
    G = stance_joint_gradients(feet, hips, rotation)
    ranges = np.asarray(joint_ranges, dtype=float)
    v = np.asarray(v_com, dtype=float)
    J_a = np.empty((2 * WORKSPACE_ROWS_PER_FOOT, 3))
    d_a = np.empty(2 * WORKSPACE_ROWS_PER_FOOT)
    for i in range(2):
        for k in range(3):
            w = 1.0 if k == 0 else q[i, 0]  # angle margins as arcs of the current leg length
            g = G[i, k]
            gv = T * float(g @ v)
            row = WORKSPACE_ROWS_PER_FOOT * i + 2 * k
            J_a[row] = -mass * w * g
            d_a[row] = s * w * (ranges[k, 1] - q[i, k] - gv)
            J_a[row + 1] = mass * w * g
            d_a[row + 1] = s * w * (q[i, k] - ranges[k, 0] + gv)
    return J_a, d_a


def workspace_reference_rows(x_p: np.ndarray, feet: np.ndarray, hips: np.ndarray, rotation: np.ndarray,
                             K: np.ndarray, mass: float, joint_ranges: np.ndarray,
                             preview_s: float = DEFAULT_WORKSPACE_PREVIEW_S) -> tuple[np.ndarray, np.ndarray]:
    """The workspace rows on the reference: ``h = J_r x_r + d_r >= 0`` (12, 6), (12,) [N], the acceleration rows of
    :func:`workspace_rows` (at the CoM velocity ``x_p[3:6]``) through the body PD ``a = K (x_r - x_p)``:
    ``J_r = J_a K``, ``d_r = d_a - J_r x_p`` (as :func:`constraint_rows` does for the force rows)."""
    J_a, d_a = workspace_rows(x_p[3:6], feet, hips, rotation, mass, joint_ranges, preview_s)
    J_r = J_a @ K
    return J_r, d_a - J_r @ x_p


def force_workspace_rows(J_a: np.ndarray, d_a: np.ndarray, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Acceleration rows ``J_a a + d_a >= 0`` (n, 3), (n,) as rows on the stacked foot forces ``u`` (6,) [N]:
    ``W u + w >= 0`` with ``a = (u_1 + u_2) / m + g``, so ``W = [J_a, J_a] / m`` (n, 6), ``w = d_a + J_a g`` (the
    QP's and the MPC's form of the workspace rows)."""
    W = np.hstack((J_a, J_a)) / mass
    return W, d_a + J_a @ GRAVITY_MPS2
