"""What a QP backend is: ``setup`` once per run, ``solve`` once per control step, a
:class:`~governors.solution.Solution` back.

Two kinds:

* :class:`RowsBackend`: the 6-variable problem of :mod:`governors.qp.problem` given the
  distribution rows ``D`` and the desired net force ``F``; the base class builds them from the
  observation and turns the forces into ``a``; a subclass writes :meth:`RowsBackend.solve_rows`
  (OSQP, DAQP, quadprog, qpsolvers);
* a backend that solves from the observation itself (:class:`~governors.qp.backends.gi_numba.GiNumbaBackend`:
  rows, solve and split in one compiled call) overrides :meth:`QpBackend.solve`.
"""

from __future__ import annotations

import math

import numpy as np

from plant.params import GRAVITY_MPS2

from ... import fallback
from ...base import Observation
from ...dense_qp import DenseQp
from ...solution import Solution
from ...tip import DEFAULT_FACES, leg_axes
from ..problem import N_DIST, N_VAR, QpSettings, base_hessian, desired_force, distribution_rows, face_rows


class QpBackend:
    """Base of every backend: keeps the run's friction model (``mu_s``, ``u_min``, ``u_max``).

    Parameters
    ----------
    settings : QpSettings
        The enforcer's options.
    """

    name = ""
    """The backend's name in :func:`governors.qp.available_solvers`."""

    def __init__(self, settings: QpSettings) -> None:
        self.settings = settings
        self.mu_s = math.nan
        self.u_min = math.nan
        self.u_max = math.nan
        self.faces = DEFAULT_FACES
        self.frame = np.eye(3)
        self.tilted = False
        self.f_max = math.inf
        self.n_bound = 0
        """Force-bound rows of the problem (both feet): 2 with a finite ``f_max`` [N], else 0 (today's problem)."""
        self.n_extra = 0
        """Extra rows of the problem, on the body acceleration (the workspace rows: 12 with ``"workspace"``, else 0;
        :meth:`set_extra_rows`)."""

    def set_extra_rows(self, n: int) -> None:
        """The number of extra acceleration rows (the workspace block, :data:`governors.tip.WORKSPACE_ROWS`, or 0)
        of the next run; call before :meth:`setup` (0, the default, is today's problem)."""
        self.n_extra = int(n)

    def set_surface(self, frame: np.ndarray) -> None:
        """The ground plane's contact frame (3, 3), rows ``t_1, t_2, n`` (:func:`governors.tip.surface_frame`), for
        the next run; call before :meth:`setup`. Level ground (the identity) changes nothing."""
        self.frame = np.array(frame, dtype=float)
        self.tilted = bool(self.frame[2, 2] != 1.0)

    def setup(self, mu_s: float, u_min: float, u_max: float, D: np.ndarray, faces: np.ndarray = DEFAULT_FACES,
              f_max: float = math.inf) -> None:
        """Prepare for a run with this friction model (``faces``: the pyramid, :func:`governors.tip.pyramid_faces`);
        ``D`` (3, 6) shows the distribution rows' pattern; ``f_max`` [N]: the model's force bound along each stance
        leg's axis, ``n_leg . u_i <= f_max`` (two rows more, in addition to ``u_z <= u_max``; ``inf``: off)."""
        self.mu_s, self.u_min, self.u_max = mu_s, u_min, u_max
        self.f_max = float(f_max)
        self.n_bound = 2 if math.isfinite(self.f_max) else 0
        self.faces = np.ascontiguousarray(faces, dtype=np.float64)

    def reset_warm_start(self) -> None:
        """Forget the previous solution (new run)."""

    def solve(self, obs: Observation) -> Solution:
        """The QP of this observation (the friction model of :meth:`setup`)."""
        raise NotImplementedError


class RowsBackend(QpBackend):
    """A backend of the 6-variable problem: :meth:`solve` builds ``D`` and ``F`` and calls :meth:`solve_rows`."""

    def __init__(self, settings: QpSettings) -> None:
        super().__init__(settings)
        self._D = np.zeros((N_DIST, N_VAR))
        self._F = np.zeros(3)
        self.bound_rows = np.zeros((2, N_VAR))
        """This step's force-bound rows ``B`` (2, 6): ``B u <= f_max``, row ``i`` the leg axis ``n_i`` on foot ``i``'s
        block (in the surface frame on a slope); written by :meth:`solve` when :attr:`n_bound` is 2."""
        self.extra_rows = np.zeros((0, N_VAR))
        """This step's extra rows ``W`` (n_extra, 6) on the forces: ``W u >= extra_lower`` (the workspace rows on
        ``a = (u_1 + u_2) / m + g``, :func:`governors.tip.force_workspace_rows`; in the surface frame on a slope);
        written by :meth:`solve` when :attr:`n_extra` > 0."""
        self.extra_lower = np.zeros(0)
        """This step's lower bounds of the extra rows [N] (floored at ``-BIG_BOUND``)."""
        self._J_x, self._d_x = np.zeros((12, 3)), np.zeros(12)

    def setup_face_rows(self, mu_s: float, u_min: float, u_max: float, D: np.ndarray, faces: np.ndarray,
                        f_max: float = math.inf) -> np.ndarray:
        """:meth:`QpBackend.setup`, then the pyramid's face rows ``G`` (2 F, 6) for ``mu_s``
        (:func:`governors.qp.problem.face_rows`), after the subclass's ``_resize(n_faces)`` has sized its
        matrices for them. A backend's :meth:`setup` starts with it."""
        QpBackend.setup(self, mu_s, u_min, u_max, D, faces, f_max)
        G = face_rows(mu_s, self.faces)
        self._resize(G.shape[0])
        return G

    def base_hessian(self) -> np.ndarray:
        """``S'S + eps I`` (6, 6) [-] (:func:`governors.qp.problem.base_hessian`)."""
        return base_hessian(self.settings.regularization)

    def step_rows(self, obs: Observation) -> tuple[np.ndarray, np.ndarray] | str:
        """This step's rows in the frame the solver sees: ``(D (3, 6), F (3,) [N])``, or the status why there is no
        problem to solve (:data:`governors.fallback.SINGULAR_SUPPORT`, :data:`governors.fallback.NON_FINITE_INPUT`).

        Also fills :attr:`bound_rows` and :attr:`extra_rows` of the step. On a slope (:meth:`set_surface`) the rows
        are those of the surface frame (:meth:`solve`).
        """
        F = desired_force(obs, self._F)
        D = self._D
        if not distribution_rows(obs.x_p, obs.stance_feet, D):
            return fallback.SINGULAR_SUPPORT
        if not math.isfinite(F[0] + F[1] + F[2] + D[1, 2] + D[0, 0] + D[0, 1]):
            return fallback.NON_FINITE_INPUT
        if self.n_bound:
            self._fill_bound_rows(obs)
        if self.n_extra:
            self._fill_extra_rows(obs)
        if self.tilted:
            T = self.frame
            return np.hstack((D[:, 0:3] @ T.T, D[:, 3:6] @ T.T)), T @ F
        return D, F

    def solve(self, obs: Observation) -> Solution:
        """Rows of this observation (:meth:`step_rows`), :meth:`solve_rows`, then ``a = (u_1 + u_2) / m + g``.

        Never hands NaN or inf to a solver (OSQP's factorisation would be left broken): a
        non-finite ``F`` or ``D`` gives ``found=False`` with ``non_finite_input``.

        On a slope (:meth:`set_surface`) the problem is solved in the surface frame, where the pyramid faces and
        the normal-force bounds are those of level ground: variables ``u'_i = T u_i`` (``T`` the frame's rows),
        rows ``D' = D diag(T', T')``, force ``T F_des`` (the rotation keeps the objective), and ``u_i = T' u'_i``.
        """
        rows = self.step_rows(obs)
        if isinstance(rows, str):
            return Solution(False, None, rows)
        sol = self.solve_rows(*rows)
        if self.tilted and sol.found and sol.x is not None:
            T = self.frame
            sol.x = np.concatenate((T.T @ sol.x[0:3], T.T @ sol.x[3:6]))
        u = sol.x
        if not sol.found or not math.isfinite(u[0] + u[1] + u[2] + u[3] + u[4] + u[5]):
            status = sol.status if not sol.found else fallback.NON_FINITE_SOLUTION
            return Solution(False, None, status, sol.iterations, sol.solver_time_us)
        a = (u[0:3] + u[3:6]) / obs.mass + GRAVITY_MPS2
        if not math.isfinite(a[0] + a[1] + a[2]):
            return Solution(False, None, fallback.NON_FINITE_SOLUTION, sol.iterations, sol.solver_time_us)
        sol.a = a
        return sol

    def dense_problem(self, D: np.ndarray, F: np.ndarray) -> DenseQp:
        """The problem of the rows ``D`` (3, 6) and the desired force ``F`` (3,) [N] (of :meth:`step_rows`) as dense
        qpsolvers matrices: ``P = S'S + eps I`` (+ ``w D'D`` if soft), ``q = -[F; F]``, ``G u <= h`` the pyramid
        faces ``-G_f u <= 0``, then the force-bound rows ``B u <= f_max`` and the extra rows ``-W u <= -lower``
        (when the run has them), ``A u = 0`` the distribution rows (hard only), ``u_min <= u_iz <= u_max``.

        New arrays, nothing shared with the backend: the qpsolvers backends solve exactly this
        (:mod:`governors.qp.backends.qpsolvers_any`) and ``grfbench export-qp`` writes it.
        """
        settings = self.settings
        P = self.base_hessian()
        if settings.soft:
            P = P + settings.weight * (D.T @ D)
        G_parts, h_parts = [-face_rows(self.mu_s, self.faces)], [np.zeros(2 * self.faces.shape[0])]
        if self.n_bound:
            G_parts.append(self.bound_rows.copy())
            h_parts.append(np.full(2, self.f_max))
        if self.n_extra:
            G_parts.append(-self.extra_rows)
            h_parts.append(-self.extra_lower)
        lb, ub = np.full(N_VAR, -np.inf), np.full(N_VAR, np.inf)
        lb[[2, 5]], ub[[2, 5]] = self.u_min, self.u_max
        A = None if settings.soft else np.array(D, dtype=float)
        b = None if settings.soft else np.zeros(N_DIST)
        return DenseQp(P=P, q=-np.concatenate((F, F)), G=np.vstack(G_parts), h=np.concatenate(h_parts), A=A, b=b,
                       lb=lb, ub=ub)

    def _fill_bound_rows(self, obs: Observation) -> None:
        """:attr:`bound_rows` of this step: each stance leg's axis from its foot to its hip
        (:func:`governors.tip.leg_axes`), in the surface frame on a slope."""
        axes = leg_axes(obs.stance_feet, obs.stance_hips)
        if self.tilted:
            axes = axes @ self.frame.T
        B = self.bound_rows
        B[0, 0:3] = axes[0]
        B[1, 3:6] = axes[1]

    def _fill_extra_rows(self, obs: Observation) -> None:
        """:attr:`extra_rows` and :attr:`extra_lower` of this step: the workspace rows of ``obs``
        (:func:`governors.validate.workspace_acceleration_rows`) on the forces, in the surface frame on a slope."""
        from ... import validate
        from ...tip import force_workspace_rows
        from ..problem import BIG_BOUND

        J_a, d_a = validate.workspace_acceleration_rows(obs, self._J_x, self._d_x)
        W, w = force_workspace_rows(J_a, d_a, float(obs.mass))
        if self.tilted:
            T = self.frame
            W = np.hstack((W[:, 0:3] @ T.T, W[:, 3:6] @ T.T))
        self.extra_rows = W
        self.extra_lower = np.maximum(-w, -BIG_BOUND)

    def solve_rows(self, D: np.ndarray, F: np.ndarray) -> Solution:
        """Solve for the rows ``D`` (3, 6) and the desired net force ``F`` (3,) [N]: ``u`` (6,) and
        the solver's status, iterations and time (``a`` is left to :meth:`solve`)."""
        raise NotImplementedError
