"""Explicit Reference Governor on the TIP friction constraints (paper Algorithm 1; docs/erg.md).

Two layers:

* the **update law** as pure NumPy functions, the readable reference:
  :func:`erg_rates` (the three terms ``v_r``, ``v_t``, ``v_n`` of Algorithm 1),
  :func:`erg_update` (one forward-Euler step ``x_w + dt (v_r + v_t + v_n)``) and
  :func:`recover_feasibility` (the closed-form correction of the ``erg_recover`` variant);
* the **enforcers** :class:`ErgEnforcer` (``"erg"``, the literal algorithm) and
  :class:`ErgRecoverEnforcer` (``"erg_recover"``, the literal update followed by the
  feasibility-restoring correction). By default they run the compiled kernel of
  :mod:`governors.erg_fast` (one numba call per control step, TIP rows included);
  ``fast=False`` runs the NumPy reference path, which the tests compare against.

Reading of Algorithm 1 (docs/design.md section 5; see docs/erg.md for the eq. 17 disagreement):

* ``h_r = J_r x_r + d_r``, ``h_w = J_r x_w + d_r``, ``e = x_r - x_w``;
* ``v_r = alpha_r e``                       if ``min h_w >= 0`` or ``min h_r >= 0``;
* ``v_t = alpha_t N N^T e``                 if ``min h_w >= 0`` and ``min h_r < 0``, with ``N`` an
  orthonormal basis of ``null(C_r)``, ``C_r`` the rows of ``J_r`` where ``h_r < 0``;
* ``v_n = +-alpha_n r r^T e``               if ``min h_w < 0`` and ``min h_r < 0``, with ``r`` the unit
  row of ``J_r`` at ``k = argmin h_w``, sign ``+`` if ``h_r[k] >= h_w[k]`` else ``-``
  (either sign makes ``h_w[k]`` increase).

The enforcer applies ``a = K (x_w - x_p)`` with the *updated* ``x_w`` and keeps ``x_w`` across steps.
The first ``x_w`` is the first target if that is feasible, else the plant state ``x_p`` (zero commanded
acceleration: the static load, feasible whenever the CoM projects strictly between the stance feet).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from plant import validation as check
from plant.exceptions import InputError, SingularSupportError
from plant.params import GRAVITY_MPS2

from . import fallback, tip, validate
from .base import NO_SOLVER_TIME, Command, Observation, command_factory
from .erg_constants import (
    DEFAULT_ALPHA_N,
    DEFAULT_ALPHA_R,
    DEFAULT_ALPHA_T,
    ERG_OUT,
    ERG_WORK,
    FALLBACK_FROM,
    INTERIOR_RTOL,
    INVALID_FROM,
    RANK_RTOL,
    RECOVER_MARGIN_N,
    RECOVER_PASSES,
    RESULT_SIZE,
    STATUS_INVALID_INPUT,  # noqa: F401 - re-exported, as every status code: public names of governors.erg
    STATUS_MODEL_INFEASIBLE,
    STATUS_NAMES,
    STATUS_NON_FINITE_INPUT,  # noqa: F401 - re-exported
    STATUS_NON_FINITE_RESULT,
    STATUS_OK,
    STATUS_RECOVERED,
    STATUS_SINGULAR_SUPPORT,
)

_A, _X_W, _GRF = ERG_OUT.slice("a"), ERG_OUT.slice("x_w"), ERG_OUT.slice("grf")
_H_R, _H_W = ERG_OUT.slice("h_r"), ERG_OUT.slice("h_w")
_WORK_GAINS, _WORK_X_W = ERG_WORK.offset("gains"), ERG_WORK.offset("x_w")
_WORK_LAST_A = ERG_WORK.offset("last_a")

# ---------------------------------------------------------------------------------------------
# Reference update law (NumPy)
# ---------------------------------------------------------------------------------------------


def null_space_projector(C: np.ndarray, rtol: float = RANK_RTOL) -> np.ndarray:
    """Orthogonal projector ``sum_k n_k n_k^T`` onto ``null(C)``, from an SVD (reference).

    Parameters
    ----------
    C : ndarray (m, n)
        Rows spanning the space to project out (``m`` may be 0).
    rtol : float
        Singular values ``<= rtol * s_max`` count as zero [-].

    Returns
    -------
    ndarray (n, n)
        ``N N^T`` with ``N`` an orthonormal basis of ``null(C)`` (the identity if ``C`` is empty or zero).
    """
    n = C.shape[1]
    if C.shape[0] == 0:
        return np.eye(n)
    _, sing, vt = np.linalg.svd(C)
    if sing.size == 0 or sing[0] == 0.0:
        return np.eye(n)
    rank = int(np.count_nonzero(sing > rtol * sing[0]))
    basis = vt[rank:].T  # (n, n - rank), orthonormal columns n_k
    return basis @ basis.T


def erg_rates(
    x_r: np.ndarray,
    x_w: np.ndarray,
    J_r: np.ndarray,
    d_r: np.ndarray,
    alpha_r: float,
    alpha_t: float,
    alpha_n: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three terms of Algorithm 1, ``(v_r, v_t, v_n)``, each (6,) [m/s, m/s^2].

    Parameters
    ----------
    x_r, x_w : ndarray (6,)
        Target and applied reference ``[p, v]`` [m, m/s].
    J_r : ndarray (10, 6)
        Constraint rows ``h = J_r x + d_r`` [N/m, N s/m].
    d_r : ndarray (10,)
        Constraint offsets [N].
    alpha_r, alpha_t, alpha_n : float
        Gains of the three terms [1/s].
    """
    h_r = J_r @ x_r + d_r
    h_w = J_r @ x_w + d_r
    e = x_r - x_w
    zero = np.zeros_like(e)
    v_r, v_t, v_n = zero, zero, zero
    feasible_w = h_w.min() >= 0.0
    feasible_r = h_r.min() >= 0.0
    if feasible_w or feasible_r:
        v_r = alpha_r * e
    if feasible_w and not feasible_r:
        v_t = alpha_t * (null_space_projector(J_r[h_r < 0.0]) @ e)
    if not feasible_w and not feasible_r:
        k = int(np.argmin(h_w))
        norm = float(np.linalg.norm(J_r[k]))
        if norm > 0.0:
            r = J_r[k] / norm
            sign = 1.0 if h_r[k] >= h_w[k] else -1.0
            v_n = sign * alpha_n * r * float(r @ e)
    return v_r, v_t, v_n


def erg_update(
    x_r: np.ndarray,
    x_w: np.ndarray,
    J_r: np.ndarray,
    d_r: np.ndarray,
    dt: float,
    alpha_r: float,
    alpha_t: float,
    alpha_n: float,
) -> np.ndarray:
    """One step of Algorithm 1: ``x_w + dt (v_r + v_t + v_n)`` (6,) [m, m/s] (pure; inputs untouched).

    Parameters
    ----------
    x_r, x_w : ndarray (6,)
        Target and current applied reference [m, m/s].
    J_r : ndarray (10, 6)
        Constraint rows at the current plant state.
    d_r : ndarray (10,)
        Constraint offsets [N].
    dt : float
        Control period [s].
    alpha_r, alpha_t, alpha_n : float
        Gains [1/s].
    """
    v_r, v_t, v_n = erg_rates(x_r, x_w, J_r, d_r, alpha_r, alpha_t, alpha_n)
    return x_w + dt * (v_r + v_t + v_n)


def interior_acceleration(p_com: np.ndarray, feet: np.ndarray, mass: float, u_min: float,
                          hips: np.ndarray | None = None, force_max_N: float = math.inf) -> np.ndarray | None:
    """A body acceleration strictly inside the TIP constraints, or ``None`` if none exists [m/s^2].

    ``a_c = [0, 0, a_z]`` loads both feet vertically only (the even/lever split of a vertical net
    force has no horizontal part), so every friction face is ``mu u_iz > 0`` and only the
    minimum-normal rows bind. ``a_z = 0`` (the static load) unless that leaves a foot below
    ``2 u_min``; then the net vertical force is raised until the lighter foot carries ``2 u_min``.
    No such point exists when the CoM does not project strictly between the feet.

    With the force bound (``hips`` (2, 3), a finite ``force_max_N``; docs/erg.md) foot ``i`` carries the axial
    force ``w_i F_z n_iz`` (``w_i`` its lever share, ``n_iz`` its leg axis's z): the vertical load is capped at
    ``F_cap = min_i F_max / (w_i n_iz)``; if the load above reaches the cap it is replaced by the middle of the
    open interval ``(u_min L / d_min, F_cap)`` that the unilateral and bound rows leave, and ``None`` is returned
    if that interval is empty (no vertical load keeps both rows).
    """
    s, _, d1, d2 = tip.support_geometry(p_com, feet)
    length = d1 + d2
    d_min = min(d1, d2)
    if not d_min > INTERIOR_RTOL * length:
        return None
    weight = mass * float(-GRAVITY_MPS2[2])
    force_z = max(weight, 2.0 * u_min * length / d_min)
    if tip.bound_count(force_max_N):
        axes = tip.leg_axes(feet, hips)
        loads = [share * float(axes[i, 2]) for i, share in enumerate((d2 / length, d1 / length))]
        cap = min((force_max_N / load for load in loads if load > 0.0), default=math.inf)
        if not force_z < cap:
            low = u_min * length / d_min
            if not low < cap:
                return None
            force_z = 0.5 * (low + cap)
    return np.array([0.0, 0.0, force_z / mass + float(GRAVITY_MPS2[2])])


def min_norm_step(C: np.ndarray, t: np.ndarray, rtol: float = RANK_RTOL) -> np.ndarray:
    """Smallest ``delta`` with ``C_i delta = t_i`` for the rows ``C_i`` that Gram-Schmidt keeps [m, m/s].

    Rows are taken in order; a row whose residual after removing the earlier kept rows is
    ``<= rtol |C_i|`` is dependent and dropped (its equation is then not imposed). With
    ``C_kept = R Q`` (``Q`` orthonormal rows, ``R`` lower triangular), ``delta = Q^T R^{-1} t``.
    """
    basis: list[np.ndarray] = []
    coeffs: list[np.ndarray] = []
    targets: list[float] = []
    for row, target in zip(C, t):
        w = row.astype(float)
        c = np.zeros(len(basis))
        for _ in range(2):  # modified Gram-Schmidt, re-orthogonalised once
            for q, b in enumerate(basis):
                dot = float(b @ w)
                w = w - dot * b
                c[q] += dot
        norm = float(np.linalg.norm(w))
        if norm > rtol * float(np.linalg.norm(row)) and norm > 0.0 and len(basis) < C.shape[1]:
            basis.append(w / norm)
            coeffs.append(np.append(c, norm))
            targets.append(float(target))
    y = np.zeros(len(basis))
    for m, (c, target) in enumerate(zip(coeffs, targets)):
        y[m] = (target - float(c[:m] @ y[:m])) / c[m]
    return np.zeros(C.shape[1]) if not basis else np.array(basis).T @ y


def recover_feasibility(
    x_w: np.ndarray,
    J_r: np.ndarray,
    d_r: np.ndarray,
    x_c: np.ndarray | None,
    margin: float = RECOVER_MARGIN_N,
    passes: int = RECOVER_PASSES,
) -> tuple[np.ndarray, int]:
    """Closed-form move of an infeasible ``x_w`` into ``{J_r x + d_r >= 0}`` (the ``erg_recover`` step).

    1. up to ``passes`` times: the smallest move that puts every currently violated row at
       ``h_k = margin`` (:func:`min_norm_step`): a move normal to those rows that keeps the tangential
       part of ``x_w``, so the fixed point of Algorithm 1 + this step is the P = I projection the
       paper promises (Algorithm 1 alone chatters around it). Rows corrected by an earlier pass are
       *not* held at equality (that is what an active-set QP would do, and holding two faces of one
       pyramid at equality drives the foot to the apex, ``u_z -> 0``: a free fall, seen in closed loop);
    2. if still infeasible (dependent rows dropped, or more passes needed), the scalar-reference-
       governor step toward the interior point ``x_c``: ``x_c + lam (x_w - x_c)`` with the largest
       ``lam`` in [0, 1] that keeps every row ``>= margin`` (exact, one pass over the rows).

    Parameters
    ----------
    x_w : ndarray (6,)
        Applied reference after the Algorithm 1 update [m, m/s].
    J_r, d_r : ndarray (10, 6), (10,)
        Constraint rows and offsets.
    x_c : ndarray (6,) or None
        A point with every ``h > margin`` (``None``: the model has no feasible point; step 2 is skipped).
    margin : float
        Target constraint value of the corrected rows [N].
    passes : int
        Min-norm passes of step 1.

    Returns
    -------
    x_w : ndarray (6,)
        The corrected applied reference (a copy; unchanged if it was feasible).
    status : int
        :data:`STATUS_OK` (nothing to do), :data:`STATUS_RECOVERED`, or :data:`STATUS_MODEL_INFEASIBLE`
        (still infeasible and no usable interior point).
    """
    x = np.array(x_w, dtype=float)
    h = J_r @ x + d_r
    if h.min() >= 0.0:
        return x, STATUS_OK
    for _ in range(passes):
        violated = h < 0.0
        x = x + min_norm_step(J_r[violated], margin - h[violated])
        h = J_r @ x + d_r
        if h.min() >= 0.0:
            return x, STATUS_RECOVERED
    if x_c is None:
        return x, STATUS_MODEL_INFEASIBLE
    h_c = J_r @ x_c + d_r
    if h_c.min() <= margin:
        return x, STATUS_MODEL_INFEASIBLE
    low = h < margin
    lam = float(np.min((h_c[low] - margin) / (h_c[low] - h[low])))
    return x_c + lam * (x - x_c), STATUS_RECOVERED


# ---------------------------------------------------------------------------------------------
# Enforcers
# ---------------------------------------------------------------------------------------------


class ErgEnforcer:
    """The paper's ERG (Algorithm 1, literal): ``a = K (x_w - x_p)`` with ``x_w`` updated every step.

    Parameters
    ----------
    alpha_r : float
        Gain of the term toward the target [1/s] (default :data:`DEFAULT_ALPHA_R`).
    alpha_t : float
        Gain of the term along the violated rows' null space [1/s] (default :data:`DEFAULT_ALPHA_T`).
    alpha_n : float
        Gain of the term normal to the most violated row [1/s] (default :data:`DEFAULT_ALPHA_N`).
    fast : bool
        Run the compiled kernel (default) or the NumPy reference path.

    Attributes
    ----------
    last_h_r, last_h_w : ndarray (10,)
        Model constraint values at the target and at the applied reference of the last call [N].
    """

    name = "erg"
    _recover = False

    def __init__(
        self,
        *,
        alpha_r: float = DEFAULT_ALPHA_R,
        alpha_t: float = DEFAULT_ALPHA_T,
        alpha_n: float = DEFAULT_ALPHA_N,
        fast: bool = True,
    ) -> None:
        self.alpha_r = check.positive(f"{self.name}.alpha_r", alpha_r, "1/s")
        self.alpha_t = check.non_negative(f"{self.name}.alpha_t", alpha_t, "1/s")
        self.alpha_n = check.positive(f"{self.name}.alpha_n", alpha_n, "1/s")
        if not isinstance(fast, bool):
            raise InputError(f"{self.name}.fast", fast, "True or False")
        self.fast = fast
        # work: the gains-and-mode row, the x_w row (kept across steps), then the kernel's scratch
        # (layout in governors.erg_constants); the reference path uses only the first two rows.
        gains = (self.alpha_r, self.alpha_t, self.alpha_n, 1.0 if self._recover else 0.0)
        self._kernel = None
        self._bound = False  # the compiled path's kernel: with the force-bound rows (set by reset)
        self._rows = False  # ... with the workspace rows (governors.erg_rows_fast; set by reset)
        self._J_x, self._d_x = np.zeros((tip.WORKSPACE_ROWS, 3)), np.zeros(tip.WORKSPACE_ROWS)
        if fast:
            from . import erg_fast

            self._work = erg_fast.new_work(*gains)
            self._kernel = erg_fast.command_kernel()  # its one signature: compiled (or loaded) here
            self._out_size = erg_fast.OUT_SIZE
            self._status_names = STATUS_NAMES
            self._new_command = command_factory()
            self.command = self._compiled_command()
        else:
            self._work = np.zeros((_WORK_X_W + 1, 6))
            self._work[_WORK_GAINS, 0:4] = gains
        self._x_w = self._work[_WORK_X_W]
        self._n_rows = tip.N_ROWS  # rows of the run's pyramid (set by reset)
        self._last = np.full(RESULT_SIZE, np.nan)
        self._last_a = np.zeros(3)  # reference path: the last good a (the compiled path keeps it in work)

    def __reduce__(self):
        """Pickle / copy by options and ``x_w`` (the compiled closures themselves cannot be pickled)."""
        options = {"alpha_r": self.alpha_r, "alpha_t": self.alpha_t, "alpha_n": self.alpha_n, "fast": self.fast}
        return (_rebuild, (type(self), options, self._x_w.copy()))

    # -- state ------------------------------------------------------------------------------

    @property
    def x_w(self) -> np.ndarray:
        """Current applied reference (a copy) [m, m/s]."""
        return self._x_w.copy()

    @property
    def last_h_r(self) -> np.ndarray:
        """Constraint values at the target, last call [N] (one per row of the run's pyramid: 10 by default)."""
        return self._last[_H_R.start:_H_R.start + self._n_rows].copy()

    @property
    def last_h_w(self) -> np.ndarray:
        """Constraint values at the applied reference, last call [N]."""
        return self._last[_H_W.start:_H_W.start + self._n_rows].copy()

    def reset(self, obs: Observation) -> None:
        """Start a run: ``x_w`` = the first target if it is feasible, else the plant state ``x_p``.

        The ground plane's normal (``obs.surface_normal``) is taken here for the run (the compiled path keeps
        its contact frame in ``work``); the reference path reads it at every call.

        Raises
        ------
        InputError
            If the observation has bad shapes or non-finite values, or ``dt`` makes the forward-Euler
            update overshoot (``dt (alpha_r + alpha_t) >= 1`` or ``dt alpha_n >= 1``).
        """
        x_p = check.array("Observation.x_p", obs.x_p, (6,))
        x_r = check.array("Observation.x_r", obs.x_r, (6,))
        feet = check.array("Observation.stance_feet", obs.stance_feet, (2, 3))
        K = check.array("Observation.K", obs.K, (3, 6))
        mass = check.positive("Observation.mass", obs.mass, "kg")
        mu_s = check.positive("Observation.mu_s", obs.mu_s)
        u_min = check.non_negative("Observation.u_min", obs.u_min, "N")
        dt = check.positive("Observation.dt", obs.dt, "s")
        faces = getattr(obs, "friction_faces", tip.DEFAULT_FACES)
        problem = validate.faces_problem(faces)
        if problem:
            raise InputError("Observation.friction_faces", problem, "a pyramid of governors.tip.pyramid_faces")
        if dt * (self.alpha_r + self.alpha_t) >= 1.0 or dt * self.alpha_n >= 1.0:
            raise InputError(
                "Observation.dt",
                dt,
                f"dt (alpha_r + alpha_t) < 1 and dt alpha_n < 1 for the forward-Euler ERG update "
                f"(alpha_r={self.alpha_r}, alpha_t={self.alpha_t}, alpha_n={self.alpha_n} 1/s)",
            )
        validate.check_bound(obs)
        workspace = validate.check_workspace(obs)
        hips, f_max = bound_of(obs)
        start = x_p
        try:
            J_r, d_r = stacked_rows(obs, x_p, K)
            if float(np.min(J_r @ x_r + d_r)) >= 0.0:
                start = x_r
        except SingularSupportError:
            pass
        self._x_w[:] = start
        self._n_rows = tip.n_rows(faces, tip.bound_count(f_max), workspace)
        if self._kernel is not None:  # the compiled path reads the ground's normal once per run, here
            from . import erg_fast

            erg_fast.set_surface(self._work, obs.surface_normal)
            self._use_bound_kernel(math.isfinite(f_max), workspace)
        self._last = np.full(RESULT_SIZE, np.nan)
        self._last_a = np.zeros(3)
        if self._kernel is not None:
            self._work[_WORK_LAST_A] = 0.0  # the compiled path's last good a
            # one call for these argument types now, on a throw-away copy of the state, so that the first timed
            # command() does not include numba's first dispatch (its conversion rules for the arrays' types)
            extra = (np.ascontiguousarray(hips, dtype=np.float64), f_max) if self._bound else ()
            if self._rows:
                extra = (np.ascontiguousarray(obs.stance_hips, dtype=np.float64), f_max,
                         *validate.workspace_acceleration_rows(obs))
            self._kernel(x_p, x_r, feet, K, np.ascontiguousarray(faces, dtype=np.float64), self._work.copy(),
                         np.empty(self._out_size), np.empty((2, 3)), mass, mu_s, u_min, dt, *extra)

    def _use_bound_kernel(self, bound: bool, workspace: bool = False) -> None:
        """The compiled path for a run with (``bound``) or without the force-bound rows, with or without the
        ``workspace`` rows: the kernel of :func:`governors.erg_rows_fast.erg_command_rows` with the workspace rows,
        else :func:`governors.erg_fast.erg_command_bound` with the bound (each compiled at the first such run), or
        the paper's."""
        from . import erg_fast

        if bound == self._bound and workspace == self._rows:
            return
        self._bound, self._rows = bound, workspace
        if workspace:
            from . import erg_rows_fast

            self._kernel = erg_rows_fast.rows_command_kernel()
        else:
            self._kernel = erg_fast.bound_command_kernel() if bound else erg_fast.command_kernel()
        self.command = self._compiled_command()

    # -- one control step -------------------------------------------------------------------

    def command(self, obs: Observation) -> Command:
        """Update ``x_w`` (Algorithm 1) and return ``a = K (x_w - x_p)`` with the TIP GRF at ``x_w``.

        Never raises on a degenerate step: a singular support holds ``x_w`` and returns a fallback.
        (With ``fast=True`` the instance's ``command`` is the closure of :meth:`_compiled_command`.)
        """
        return self._command_reference(obs)

    def _compiled_command(self):
        """``command`` for the compiled path: a closure over the kernel and buffers.

        Bound as an instance attribute in ``__init__``: skipping the method and ``self`` attribute
        look-ups saves about 0.1 us of a 2.5 us call.
        """
        kernel = self._kernel
        work = self._work
        names = self._status_names
        new_command = self._new_command
        empty = np.empty
        out_size = self._out_size
        fallback_from = FALLBACK_FROM
        invalid_from = INVALID_FROM
        a_part, x_w_part = _A, _X_W
        no_time = NO_SOLVER_TIME
        enforcer = self

        def command(obs: Observation) -> Command:
            out = empty(out_size)
            grf = empty((2, 3))
            try:
                code = kernel(obs.x_p, obs.x_r, obs.stance_feet, obs.K, obs.friction_faces, work, out, grf,
                              obs.mass, obs.mu_s, obs.u_min, obs.dt)
            except Exception:  # numba refused the argument types (wrong ndim or dtype, a list, None, ...)
                return enforcer._retry_converted(obs)
            enforcer._last = out
            if code >= invalid_from:
                return new_command(out[a_part], out[x_w_part], grf, enforcer._describe(obs, code), 0, no_time, True)
            return new_command(out[a_part], out[x_w_part], grf, names[code], 0, no_time, code >= fallback_from)

        def command_bound(obs: Observation) -> Command:
            out = empty(out_size)
            grf = empty((2, 3))
            try:
                code = kernel(obs.x_p, obs.x_r, obs.stance_feet, obs.K, obs.friction_faces, work, out, grf,
                              obs.mass, obs.mu_s, obs.u_min, obs.dt, obs.stance_hips, obs.force_max_N)
            except Exception:  # numba refused the argument types (wrong ndim or dtype, a list, None, ...)
                return enforcer._retry_converted(obs)
            return finish(obs, code, out, grf)

        J_x, d_x = self._J_x, self._d_x
        from .tip_fast import workspace_rows as rows_into  # compiled; odd argument types raise: converted retry

        def command_rows(obs: Observation) -> Command:
            try:  # what the compiled rows read unchecked: T > 0 finite (NaN fails too) and the arrays' shapes
                if not (0.0 < obs.workspace_preview_s < math.inf and obs.stance_hips.shape == (2, 3)
                        and obs.body_rotation.shape == (3, 3) and obs.joint_ranges.shape == (3, 2)):
                    return enforcer._invalid_command(obs)
            except Exception:  # not numbers or arrays
                return enforcer._invalid_command(obs)
            out = empty(out_size)
            grf = empty((2, 3))
            try:
                rows_into(obs.x_p[3:6], obs.stance_feet, obs.stance_hips, obs.body_rotation, obs.mass,
                          obs.joint_ranges, obs.workspace_preview_s, J_x, d_x)
                code = kernel(obs.x_p, obs.x_r, obs.stance_feet, obs.K, obs.friction_faces, work, out, grf,
                              obs.mass, obs.mu_s, obs.u_min, obs.dt, obs.stance_hips, obs.force_max_N, J_x, d_x)
            except Exception:  # numba refused the argument types (wrong ndim or dtype, a list, None, ...)
                return enforcer._retry_converted(obs)
            return finish(obs, code, out, grf)

        def finish(obs: Observation, code: int, out: np.ndarray, grf: np.ndarray) -> Command:
            enforcer._last = out
            if code >= invalid_from:
                return new_command(out[a_part], out[x_w_part], grf, enforcer._describe(obs, code), 0, no_time, True)
            return new_command(out[a_part], out[x_w_part], grf, names[code], 0, no_time, code >= fallback_from)

        command.__doc__ = command_bound.__doc__ = command_rows.__doc__ = ErgEnforcer.command.__doc__
        if self._rows:
            return command_rows
        return command_bound if self._bound else command

    def _describe(self, obs: Observation, code: int) -> str:
        """Status of a fallback for bad input: the code's name with the field :mod:`governors.validate` names."""
        detail = (validate.problem(obs) or validate.bound_problem(obs) or validate.workspace_problem(obs)
                  if code != STATUS_NON_FINITE_RESULT else "")
        return STATUS_NAMES[code] if not detail else f"{detail}; fallback: last command"

    def _retry_converted(self, obs: Observation) -> Command:
        """The kernel refused the argument types: a fallback if the observation is bad, else the same
        call on float64 copies (e.g. integer arrays or scalars: valid, just not the compiled types)."""
        if validate.problem(obs) or validate.bound_problem(obs) or validate.workspace_problem(obs):
            return self._invalid_command(obs)
        x_p, x_r, feet, K, faces, hips = (np.ascontiguousarray(v, dtype=np.float64)
                                          for v in (obs.x_p, obs.x_r, obs.stance_feet, obs.K, obs.friction_faces,
                                                    obs.stance_hips))
        if hips.shape != (2, 3):
            return self._invalid_command(obs)
        converted = dataclasses.replace(obs, x_p=x_p, x_r=x_r, stance_feet=feet, K=K, mass=float(obs.mass),
                                        mu_s=float(obs.mu_s), u_min=float(obs.u_min), dt=float(obs.dt),
                                        friction_faces=faces, stance_hips=hips, force_max_N=float(obs.force_max_N))
        if self._rows:
            converted = dataclasses.replace(
                converted, body_rotation=np.ascontiguousarray(obs.body_rotation, dtype=np.float64),
                joint_ranges=np.ascontiguousarray(obs.joint_ranges, dtype=np.float64),
                workspace_preview_s=float(obs.workspace_preview_s))
        return self.command(converted)

    def _invalid_command(self, obs: Observation) -> Command:
        """Fallback for an observation the kernel cannot even be called with: ``x_w`` held, last good ``a``."""
        last_a = self._work[_WORK_LAST_A, 0:3] if self._kernel is not None else self._last_a
        out = np.full(RESULT_SIZE, np.nan)
        out[_A] = last_a
        out[_X_W] = self._x_w
        self._last = out
        detail = (validate.problem(obs) or validate.bound_problem(obs) or validate.workspace_problem(obs)
                  or "invalid_input: argument types")
        return Command(out[_A], out[_X_W], out[_GRF].reshape(2, 3), f"{detail}; fallback: last command",
                       fallback=True)

    def _command_reference(self, obs: Observation) -> Command:
        """The NumPy reference path of :meth:`command` (same outputs as the kernel)."""
        if validate.problem(obs) or validate.bound_problem(obs) or validate.workspace_problem(obs):
            return self._invalid_command(obs)
        x_p = np.asarray(obs.x_p, dtype=float)
        x_r = np.asarray(obs.x_r, dtype=float)
        K = np.asarray(obs.K, dtype=float)
        out = np.full(RESULT_SIZE, np.nan)
        hips, f_max = bound_of(obs)
        if self._rows_empty(obs):
            return self._infeasible_rows_command()
        try:
            J_r, d_r = stacked_rows(obs, x_p, K)
        except SingularSupportError:
            out[_A] = K @ (self._x_w - x_p)
            out[_X_W] = self._x_w
            self._last = out
            return Command(out[_A], out[_X_W], out[_GRF].reshape(2, 3), STATUS_NAMES[STATUS_SINGULAR_SUPPORT],
                           fallback=True)
        x_w = erg_update(x_r, self._x_w, J_r, d_r, obs.dt, self.alpha_r, self.alpha_t, self.alpha_n)
        status = STATUS_OK
        if self._recover:
            a_c = interior_acceleration(x_p[0:3], obs.stance_feet, obs.mass, obs.u_min, hips, f_max)
            x_c = None if a_c is None else x_p + np.linalg.pinv(K) @ a_c
            x_w, status = recover_feasibility(x_w, J_r, d_r, x_c)
        a = K @ (x_w - x_p)
        if not (np.isfinite(a).all() and np.isfinite(x_w).all()):
            return self._invalid_command_result()
        self._x_w[:] = x_w
        self._last_a = a.copy()
        out[_A] = a
        out[_X_W] = x_w
        out[_GRF] = tip.grf_from_acceleration(x_p[0:3], obs.stance_feet, a, obs.mass).ravel()
        rows = J_r.shape[0]
        out[_H_R.start:_H_R.start + rows] = J_r @ x_r + d_r
        out[_H_W.start:_H_W.start + rows] = J_r @ x_w + d_r
        self._n_rows = rows
        self._last = out
        return Command(out[_A], out[_X_W], out[_GRF].reshape(2, 3), STATUS_NAMES[status])


    def _rows_empty(self, obs: Observation) -> bool:
        """True if the force bound and the unilateral row exclude each other at a stance foot
        (:func:`governors.tip.bound_conflict`; never with the bound off)."""
        hips, f_max = bound_of(obs)
        return hips is not None and tip.bound_conflict(obs.stance_feet, hips, obs.mu_s, obs.u_min, f_max,
                                                       obs.friction_faces, obs.surface_normal)

    def _infeasible_rows_command(self) -> Command:
        """The rows admit no force (:meth:`_rows_empty`): ``x_w`` held, the last good ``a``, flagged
        ``"infeasible_rows; fallback: last command"``."""
        last_a = self._work[_WORK_LAST_A, 0:3] if self._kernel is not None else self._last_a
        out = np.full(RESULT_SIZE, np.nan)
        out[_A] = last_a
        out[_X_W] = self._x_w
        self._last = out
        return Command(out[_A], out[_X_W], out[_GRF].reshape(2, 3),
                       fallback.fallback_status(fallback.INFEASIBLE_ROWS, "last command"), fallback=True)

    def _invalid_command_result(self) -> Command:
        out = np.full(RESULT_SIZE, np.nan)
        out[_A] = self._last_a
        out[_X_W] = self._x_w
        self._last = out
        return Command(out[_A], out[_X_W], out[_GRF].reshape(2, 3), STATUS_NAMES[STATUS_NON_FINITE_RESULT],
                       fallback=True)


class ErgRecoverEnforcer(ErgEnforcer):
    """Algorithm 1 followed by a closed-form feasibility restoration (``"erg_recover"``).

    Identical to :class:`ErgEnforcer` on every step whose Algorithm 1 update is feasible. When it is
    not (a stance switch made the rows jump, the plant moved, or the update stepped over the
    boundary), :func:`recover_feasibility` moves ``x_w`` back inside within the same call, so the
    applied reference satisfies the model constraint on every step where the model has a feasible
    point. Same options as :class:`ErgEnforcer`.
    """

    name = "erg_recover"
    _recover = True
    enforces_model_constraint = True
    """Every command it does not flag (fallback, ``*infeasible*``) keeps the TIP model rows (the enforcer contract,
    :mod:`bench.contract`)."""


def stacked_rows(obs: Observation, x_p: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows ``J_r`` (R, 6), ``d_r`` (R,) of ``obs`` on the reference (reference path): the TIP force rows
    (:func:`governors.tip.constraint_rows`, with the force bound when on), then with the workspace rows on their
    block (:func:`governors.tip.workspace_reference_rows`; docs/tip.md "The workspace rows").

    Raises
    ------
    SingularSupportError
        If the stance feet are too close horizontally.
    """
    hips, f_max = bound_of(obs)
    J_r, d_r = tip.constraint_rows(x_p, obs.stance_feet, K, obs.mass, obs.mu_s, obs.u_min, obs.friction_faces,
                                   obs.surface_normal, hips, f_max)
    if not math.isfinite(getattr(obs, "workspace_preview_s", math.nan)):
        return J_r, d_r
    J_w, d_w = tip.workspace_reference_rows(x_p, obs.stance_feet, obs.stance_hips, obs.body_rotation, K, obs.mass,
                                            obs.joint_ranges, obs.workspace_preview_s)
    return np.vstack((J_r, J_w)), np.concatenate((d_r, d_w))


def bound_of(obs: Observation) -> tuple[np.ndarray | None, float]:
    """``(stance_hips, force_max_N)`` of ``obs`` with the force bound on, else ``(None, inf)`` (an observation
    built without the fields counts as off)."""
    f_max = float(getattr(obs, "force_max_N", math.inf))
    if not math.isfinite(f_max):
        return None, math.inf
    return np.asarray(obs.stance_hips, dtype=float), f_max


def _rebuild(cls: type, options: dict, x_w: np.ndarray) -> ErgEnforcer:
    """Inverse of :meth:`ErgEnforcer.__reduce__`."""
    enforcer = cls(**options)
    enforcer._x_w[:] = x_w
    return enforcer
