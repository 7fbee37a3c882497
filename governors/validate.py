"""Per-call validation of an :class:`~governors.base.Observation` (shapes, types, finiteness, ranges).

``reset`` checks the first observation of a run and raises :class:`~plant.exceptions.InputError`;
``command`` is documented never to raise, and the compiled enforcers read their arrays without
bounds checks. So every ``command`` validates its observation here before anything reads it, and a
bad observation gives a *finite, flagged fallback* (``fallback=True``, a status that starts with
``invalid_input`` or ``non_finite_input`` and names the field), never a crash, an out-of-bounds read
or a NaN reported as ``ok``.

Two layers:

* :func:`obs_code` (numba, ``inline="always"``): the cheap check the compiled kernels run first
  (the ERG kernel inlines it, so it costs no extra call; measured cost in docs/benchmark.md).
  A wrongly typed argument (wrong ``ndim``, a list, ``None``, a complex array) either fails numba's
  typing (the caller catches that and asks :func:`problem`) or makes the compiled type guard
  return :data:`INVALID` before any element is read;
* :func:`problem` (Python): the full diagnosis, naming the field, the value and what is allowed;
  called only on the failure path, and by the enforcers whose solve dwarfs its cost.
"""

from __future__ import annotations

import math
from typing import Any

import numba as nb
import numpy as np
from numba import types
from numba.extending import overload

from plant.exceptions import InputError

OK = 0
INVALID = 1
NON_FINITE = 2

_ND = np.ndarray

INVALID_STATUS = "invalid_input"
NON_FINITE_STATUS = "non_finite_input"

_ARRAYS = (("x_p", (6,)), ("x_r", (6,)), ("stance_feet", (2, 3)), ("K", (3, 6)))
_SCALARS = (("mass", "> 0 kg"), ("mu_s", "> 0"), ("u_min", ">= 0 N"), ("dt", "> 0 s"))


def _types_ok(x_p, x_r, feet, K):  # pragma: no cover - replaced by the overload in compiled code
    """Compile-time guard: True if the four arrays have the dimensions and a real dtype."""
    return True


def _is_real_array(t, ndim: int) -> bool:
    return isinstance(t, types.Array) and t.ndim == ndim and isinstance(t.dtype, (types.Float, types.Integer))


@overload(_types_ok, inline="always")
def _types_ok_overload(x_p, x_r, feet, K):
    ok = _is_real_array(x_p, 1) and _is_real_array(x_r, 1) and _is_real_array(feet, 2) and _is_real_array(K, 2)
    if ok:
        return lambda x_p, x_r, feet, K: True
    return lambda x_p, x_r, feet, K: False


@nb.njit(cache=True, nogil=True, inline="always")
def obs_code(x_p, x_r, feet, K, mass, mu_s, u_min, dt):  # pragma: no cover - compiled
    """:data:`OK`, :data:`INVALID` (type, shape or range) or :data:`NON_FINITE` for the inputs the
    compiled enforcers read: ``x_p`` (6,), ``x_r`` (6,), ``feet`` (2, 3), ``K`` (3, 6), ``mass > 0``,
    ``mu_s > 0``, ``u_min >= 0``, ``dt > 0``. Reads no element before the shapes are checked."""
    if not _types_ok(x_p, x_r, feet, K):
        return INVALID
    if x_p.shape[0] != 6 or x_r.shape[0] != 6 or feet.shape[0] != 2 or feet.shape[1] != 3:
        return INVALID
    if K.shape[0] != 3 or K.shape[1] != 6:
        return INVALID
    m = float(mass)
    mu = float(mu_s)
    um = float(u_min)
    h = float(dt)
    if not (math.isfinite(m) and math.isfinite(mu) and math.isfinite(um) and math.isfinite(h)):
        return NON_FINITE
    if not (m > 0.0 and mu > 0.0 and um >= 0.0 and h > 0.0):
        return INVALID
    acc = 0.0
    for j in range(6):
        acc += x_p[j] * 0.0 + x_r[j] * 0.0
        for i in range(3):
            acc += K[i, j] * 0.0
    for i in range(2):
        for j in range(3):
            acc += feet[i, j] * 0.0
    if acc != 0.0:  # 0 * x is NaN exactly when x is NaN or inf: one branch for 42 values
        return NON_FINITE
    return OK


@nb.njit(cache=True, nogil=True)
def check_arrays(x_p, x_r, feet, K, mass, mu_s, u_min, dt):  # pragma: no cover - compiled
    """Callable (not inlined) :func:`obs_code`, for the enforcers written in Python."""
    return obs_code(x_p, x_r, feet, K, mass, mu_s, u_min, dt)


def fast_code(obs: Any, dt: Any = None) -> int:
    """:func:`obs_code` of ``obs`` from Python (one compiled call; never raises).

    ``dt`` overrides ``obs.dt`` (the QP does not read the control period: it passes 1.0).
    """
    try:
        x_p, x_r, feet, K = obs.x_p, obs.x_r, obs.stance_feet, obs.K
        if not (type(x_p) is _ND and type(x_r) is _ND and type(feet) is _ND and type(K) is _ND
                and x_p.ndim == 1 and x_r.ndim == 1 and feet.ndim == 2 and K.ndim == 2):
            return INVALID  # before numba sees them: a wrong ndim would make it compile a new version
        return int(check_arrays(x_p, x_r, feet, K, obs.mass, obs.mu_s, obs.u_min, obs.dt if dt is None else dt))
    except Exception:  # numba typing/dispatch refused the types, or a missing attribute
        return INVALID


def problem(obs: Any, *, dt: bool = True, x_r_rate: bool = False, schedule: bool = False) -> str:
    """The first problem of ``obs`` as a status string, ``""`` if none (the slow, descriptive check).

    The string is ``"invalid_input: <field> = <value> (expected <allowed>)"`` or
    ``"non_finite_input: <field>"``.
    """
    arrays = list(_ARRAYS)
    if x_r_rate:
        arrays.append(("x_r_rate", (6,)))
    for name, shape in arrays:
        msg = _array_problem(obs, name, shape)
        if msg:
            return msg
    for name, allowed in _SCALARS:
        if name == "dt" and not dt:
            continue
        msg = _scalar_problem(obs, name, allowed)
        if msg:
            return msg
    if schedule:
        msg = _schedule_problem(obs)
        if msg:
            return msg
    return faces_problem(getattr(obs, "friction_faces", None))


def faces_problem(faces: Any) -> str:
    """The problem of a table of friction-pyramid face normals (``Observation.friction_faces``) as a status
    string, ``""`` if none: a real array (F, 2), 1 <= F <= :data:`governors.tip.MAX_FACES_PER_FOOT`, finite
    (what :func:`governors.tip_fast.faces_ok` accepts)."""
    from .tip import MAX_FACES_PER_FOOT

    field = "Observation.friction_faces"
    if not isinstance(faces, np.ndarray) or faces.dtype.kind not in "fiu":
        return (f"{INVALID_STATUS}: {field} = {_short(faces)} "
                "(expected a real ndarray (F, 2), governors.tip.pyramid_faces)")
    if faces.ndim != 2 or faces.shape[1] != 2 or not 1 <= faces.shape[0] <= MAX_FACES_PER_FOOT:
        return f"{INVALID_STATUS}: {field} has shape {faces.shape} (expected (F, 2), 1 <= F <= {MAX_FACES_PER_FOOT})"
    if not np.isfinite(faces).all():
        return f"{NON_FINITE_STATUS}: {field}"
    return ""


def _array_problem(obs: Any, name: str, shape: tuple[int, ...]) -> str:
    field = f"Observation.{name}"
    value = getattr(obs, name, None)
    if not isinstance(value, np.ndarray):
        return f"{INVALID_STATUS}: {field} = {_short(value)} (expected a float ndarray of shape {shape})"
    if value.dtype.kind not in "fiu":
        return f"{INVALID_STATUS}: {field} has dtype {value.dtype} (expected a real float ndarray of shape {shape})"
    if value.shape != shape:
        return f"{INVALID_STATUS}: {field} has shape {value.shape} (expected {shape})"
    if value.dtype.kind == "f" and not np.isfinite(value).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(value))[0])
        return f"{NON_FINITE_STATUS}: {field}[{', '.join(map(str, bad))}] = {value[bad]}"
    return ""


def _scalar_problem(obs: Any, name: str, allowed: str) -> str:
    field = f"Observation.{name}"
    value = getattr(obs, name, None)
    try:
        if isinstance(value, (bool, np.bool_)):
            raise TypeError
        number = float(value)
    except (TypeError, ValueError):
        return f"{INVALID_STATUS}: {field} = {_short(value)} (expected a finite number {allowed})"
    if not math.isfinite(number):
        return f"{NON_FINITE_STATUS}: {field} = {number}"
    ok = number >= 0.0 if allowed.startswith(">=") else number > 0.0
    if not ok:
        return f"{INVALID_STATUS}: {field} = {number} (expected a finite number {allowed})"
    return ""


def _schedule_problem(obs: Any) -> str:
    times = getattr(obs, "schedule_times_s", None)
    feet = getattr(obs, "schedule_feet", None)
    t = getattr(obs, "time_s", None)
    try:
        t_ok = not isinstance(t, (bool, np.bool_)) and math.isfinite(float(t))
    except (TypeError, ValueError):
        t_ok = False
    if not t_ok:
        return f"{NON_FINITE_STATUS if isinstance(t, float) else INVALID_STATUS}: Observation.time_s = {_short(t)}"
    if not isinstance(times, np.ndarray) or times.ndim != 1 or times.dtype.kind not in "fiu":
        return f"{INVALID_STATUS}: Observation.schedule_times_s = {_short(times)} (expected a 1-D real array)"
    n = times.shape[0]
    if not isinstance(feet, np.ndarray) or feet.shape != (n, 2, 3) or feet.dtype.kind not in "fiu":
        shape = getattr(feet, "shape", None)
        return f"{INVALID_STATUS}: Observation.schedule_feet has shape {shape} (expected ({n}, 2, 3))"
    if not (np.isfinite(times).all() and np.isfinite(feet).all()):
        return f"{NON_FINITE_STATUS}: Observation.schedule_times_s / schedule_feet"
    return ""


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def bound_problem(obs: Any) -> str:
    """What is wrong with the force bound of ``obs`` (``force_max_N``, and ``stance_hips`` with a finite bound), or
    ``""``: the per-call check of the enforcers' ``command`` (never raises; :func:`check_bound` raises at
    ``reset``)."""
    try:
        check_bound(obs)
    except InputError as err:
        return f"{INVALID_STATUS}: {err}"
    except Exception:  # noqa: BLE001 - any other failure of a hostile value: reported, never raised
        return f"{INVALID_STATUS}: Observation.force_max_N / stance_hips"
    return ""


def check_bound(obs: Any) -> float:
    """The force bound of ``obs`` [N] (``inf``: off), checked: with a finite bound it must be > 0 and
    ``obs.stance_hips`` finite (2, 3). Shared by the QP and the MPC at ``reset``.

    Raises
    ------
    InputError
        Naming ``Observation.force_max_N`` or ``Observation.stance_hips``.
    """
    f_max = getattr(obs, "force_max_N", math.inf)
    if isinstance(f_max, bool) or not isinstance(f_max, (int, float, np.floating, np.integer)) or math.isnan(f_max):
        raise InputError("Observation.force_max_N", f_max, "a force bound > 0 N, or inf (off)")
    if math.isinf(f_max) and f_max > 0:
        return math.inf
    from plant import validation as check

    check.positive("Observation.force_max_N", f_max, "N")
    check.array("Observation.stance_hips", obs.stance_hips, (2, 3))
    return float(f_max)


def rows_empty(obs: Any) -> bool:
    """True if the force bound excludes the unilateral row at a stance foot (:func:`governors.tip.bound_conflict`)."""
    from .tip import surface_frame
    from .tip_fast import bound_conflict

    normal = obs.surface_normal
    frame = _LEVEL if normal[0] == 0.0 and normal[1] == 0.0 and normal[2] == 1.0 else surface_frame(normal)
    mu = float(obs.mu_s)
    return bool(bound_conflict(np.ascontiguousarray(obs.stance_feet, dtype=np.float64),
                               np.ascontiguousarray(obs.stance_hips, dtype=np.float64), mu, mu, float(obs.u_min),
                               float(obs.force_max_N), np.ascontiguousarray(obs.friction_faces, dtype=np.float64),
                               frame))


_LEVEL = np.eye(3)
"""The contact frame of level ground (:func:`rows_empty` on level ground)."""


def workspace_problem(obs: Any) -> str:
    """:func:`workspace_problem_full` after a compiled check of the common case (``""`` at once when the inputs are
    arrays of the right shapes that :func:`governors.tip_fast.workspace_ok` accepts, ranges ``min <= max``): the
    per-call check of the QP and the MPC with the workspace rows on."""
    try:
        hips, rot, ranges = obs.stance_hips, obs.body_rotation, obs.joint_ranges
        preview = obs.workspace_preview_s
        if (type(hips) is np.ndarray and hips.shape == (2, 3) and type(rot) is np.ndarray and rot.shape == (3, 3)
                and type(ranges) is np.ndarray and ranges.shape == (3, 2) and type(preview) is float
                and hips.dtype == ranges.dtype == rot.dtype == np.float64 and preview == preview):
            from .tip_fast import workspace_inputs_ok

            if workspace_inputs_ok(hips, rot, ranges, preview) and ranges[0, 0] <= ranges[0, 1] \
                    and ranges[1, 0] <= ranges[1, 1] and ranges[2, 0] <= ranges[2, 1]:
                return ""
    except Exception:  # noqa: BLE001 - a hostile value: the full check below names it
        pass
    return workspace_problem_full(obs)


def workspace_problem_full(obs: Any) -> str:
    """What is wrong with the workspace rows' inputs of ``obs`` (``workspace_preview_s``, and with it on
    ``stance_hips``, ``body_rotation``, ``joint_ranges``), or ``""`` (never raises; :func:`check_workspace` raises
    at ``reset``)."""
    try:
        check_workspace(obs)
    except InputError as err:
        return f"{INVALID_STATUS}: {err}"
    except Exception:  # noqa: BLE001 - any other failure of a hostile value: reported, never raised
        return f"{INVALID_STATUS}: Observation.workspace_preview_s / body_rotation / joint_ranges"
    return ""


def check_workspace(obs: Any) -> bool:
    """Whether ``obs`` has the workspace rows on (a finite ``workspace_preview_s``), checked: then the preview must
    be > 0 s, ``stance_hips`` finite (2, 3), ``body_rotation`` finite (3, 3) and ``joint_ranges`` (3, 2) with no NaN
    and ``min <= max``. NaN (the default) or absent: off.

    Raises
    ------
    InputError
        Naming ``Observation.workspace_preview_s``, ``stance_hips``, ``body_rotation`` or ``joint_ranges``.
    """
    preview = getattr(obs, "workspace_preview_s", math.nan)
    if isinstance(preview, bool) or not isinstance(preview, (int, float, np.floating, np.integer)):
        raise InputError("Observation.workspace_preview_s", preview, "a preview time > 0 s, or NaN (off)")
    if math.isnan(preview):
        return False
    from plant import validation as check

    if math.isinf(preview):
        raise InputError("Observation.workspace_preview_s", preview, "a finite preview time > 0 s, or NaN (off)")
    check.positive("Observation.workspace_preview_s", preview, "s")
    check.array("Observation.stance_hips", obs.stance_hips, (2, 3))
    check.array("Observation.body_rotation", obs.body_rotation, (3, 3))
    ranges = np.asarray(obs.joint_ranges, dtype=float)
    if ranges.shape != (3, 2) or np.isnan(ranges).any() or not (ranges[:, 0] <= ranges[:, 1]).all():
        raise InputError("Observation.joint_ranges", _short(obs.joint_ranges),
                         "(3, 2) (min, max) of leg length [m], frontal and sagittal hip angle [rad], min <= max")
    return True


def workspace_acceleration_rows(obs: Any, J_a: np.ndarray | None = None,
                                d_a: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The workspace rows on the body acceleration of ``obs`` (on; checked by :func:`check_workspace`): ``J_a``
    (12, 3), ``d_a`` (12,) [N] from the compiled :func:`governors.tip_fast.workspace_rows` at the observed CoM
    velocity, written into the given arrays (allocated when ``None``)."""
    from .tip_fast import workspace_rows

    J_a = np.empty((12, 3)) if J_a is None else J_a
    d_a = np.empty(12) if d_a is None else d_a
    f8 = np.float64
    workspace_rows(np.ascontiguousarray(obs.x_p[3:6], dtype=f8), np.ascontiguousarray(obs.stance_feet, dtype=f8),
                   np.ascontiguousarray(obs.stance_hips, dtype=f8), np.ascontiguousarray(obs.body_rotation, dtype=f8),
                   float(obs.mass), np.ascontiguousarray(obs.joint_ranges, dtype=f8), float(obs.workspace_preview_s),
                   J_a, d_a)
    return J_a, d_a
