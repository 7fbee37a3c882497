"""The ``qp`` enforcer: validation, the run's set-up, one backend solve per step, the fallback."""

from __future__ import annotations

import math

import numpy as np

from plant import validation as check
from plant.exceptions import InputError, UnknownNameError

from .. import fallback, tip, validate
from ..base import Command, Observation, command_factory
from ..dense_qp import DenseQp
from ..tip import DEFAULT_FACES, WORKSPACE_ROWS
from .backends import BACKENDS, RowsBackend, make_backend
from .problem import N_DIST, N_VAR, QpSettings, distribution_rows, placeholder_distribution_rows


def available_solvers() -> list[str]:
    """Solver names :class:`QpEnforcer` accepts on this machine.

    Returns
    -------
    list of str
        The direct backends (``gi_numba``, ``osqp``, ``daqp_direct``, ``quadprog_direct``),
        then every qpsolvers backend by its plain name (except ``osqp``, which
        means the direct API) and as ``qpsolvers:<name>`` (:mod:`governors.qp.backends`).
    """
    return list(BACKENDS)


class QpEnforcer:
    """Force-distribution QP on the two stance GRF (docs/qp_mpc.md).

    Parameters (keyword-only, all with defaults)
    ----------
    solver : str
        Backend name, one of :func:`available_solvers` (default ``"osqp"``: the osqp API directly).
    regularization : float
        Weight ``eps`` of ``1/2 eps |u|^2`` relative to the force-tracking term [-] (> 0;
        keeps the Hessian positive definite for the dual active-set solvers). Default 1e-6.
    soft_distribution : bool
        If True the TIP distribution rows are a penalty ``1/2 w |D u|^2`` instead of equalities.
    distribution_weight : float
        The penalty weight ``w`` [-] (> 0), used only when ``soft_distribution``. Default 1e3.
    u_max : float
        Largest normal force per stance foot [N] (> 0). Default 200 N, about 4.7 times the
        body weight: it never binds in a trot, so the QP enforces the same rows as the ERG and
        MPC unless lowered on purpose.
    eps_abs, eps_rel : float
        OSQP absolute and relative tolerances (> 0). Default 1e-6 each.
    max_iter : int
        OSQP iteration limit (>= 1). Default 4000.
    polish : bool or None
        OSQP solution polishing (an active-set refinement: accurate to ~1e-9 N). Default None:
        on with hard distribution rows (the equalities are always active, so polishing always runs),
        off with soft ones (OSQP 1.x prints "Polishing not needed" on stdout, whatever ``verbose``
        says, at every call whose solution has no active row).

    Raises
    ------
    UnknownNameError
        If ``solver`` is not one of :func:`available_solvers`.
    InputError
        If a numeric option is out of range, or ``soft_distribution`` is asked of ``gi_numba``.
    """

    name = "qp"
    enforces_model_constraint = True
    """Every command it does not flag (fallback, ``*infeasible*``) keeps the TIP model rows (the enforcer contract,
    :mod:`bench.contract`)."""

    def __init__(
        self,
        *,
        solver: str = "osqp",
        regularization: float = 1e-6,
        soft_distribution: bool = False,
        distribution_weight: float = 1e3,
        u_max: float = 200.0,
        eps_abs: float = 1e-6,
        eps_rel: float = 1e-6,
        max_iter: int = 4000,
        polish: bool | None = None,
    ) -> None:
        names = available_solvers()
        if not isinstance(solver, str) or solver not in names:
            raise UnknownNameError("QpEnforcer.solver", solver, names)
        self.solver = solver
        self.regularization = check.positive("QpEnforcer.regularization", regularization)
        if not isinstance(soft_distribution, bool):
            raise InputError("QpEnforcer.soft_distribution", soft_distribution, "True or False")
        self.soft_distribution = soft_distribution
        self.distribution_weight = check.positive("QpEnforcer.distribution_weight", distribution_weight)
        self.u_max = check.positive("QpEnforcer.u_max", u_max, "N")
        eps_abs = check.positive("QpEnforcer.eps_abs", eps_abs)
        eps_rel = check.positive("QpEnforcer.eps_rel", eps_rel)
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
            raise InputError("QpEnforcer.max_iter", max_iter, "an integer >= 1")
        if polish is None:
            polish = not soft_distribution
        if not isinstance(polish, bool):
            raise InputError("QpEnforcer.polish", polish, "True, False or None")
        self.settings = QpSettings(soft=soft_distribution, regularization=self.regularization,
                                   weight=self.distribution_weight, eps_abs=eps_abs, eps_rel=eps_rel,
                                   max_iter=int(max_iter), polish=polish)
        self._backend = make_backend(solver, self.settings)
        self._new_command = command_factory()
        self._last_a: np.ndarray | None = None
        self._bounds_status = ""
        self._ready = False
        self._faces = DEFAULT_FACES

    @property
    def backend(self):
        """The solver backend this enforcer drives (built at construction; the timing tools time its
        solver call apart from the rest of :meth:`command`, bench/timing/kernel_layers.py)."""
        return self._backend

    # ------------------------------------------------------------------ protocol

    def reset(self, obs: Observation) -> None:
        """Set the solver up for a run (friction, u_min from ``obs``) and forget the last good command."""
        mu_s = check.positive("Observation.mu_s", obs.mu_s)
        u_min = check.non_negative("Observation.u_min", obs.u_min, "N")
        check.positive("Observation.mass", obs.mass, "kg")
        check.array("Observation.x_p", obs.x_p, (6,))  # shapes once per run: the compiled path reads unchecked
        check.array("Observation.x_r", obs.x_r, (6,))
        check.array("Observation.K", obs.K, (3, 6))
        check.array("Observation.stance_feet", obs.stance_feet, (2, 3))
        faces = getattr(obs, "friction_faces", DEFAULT_FACES)
        problem = validate.faces_problem(faces)
        if problem:
            raise InputError("Observation.friction_faces", problem, "a pyramid of governors.tip.pyramid_faces")
        f_max = validate.check_bound(obs)
        self._backend.set_extra_rows(WORKSPACE_ROWS if validate.check_workspace(obs) else 0)
        D = np.zeros((N_DIST, N_VAR))
        if not distribution_rows(obs.x_p[0:3], obs.stance_feet, D):
            D = placeholder_distribution_rows()  # the pattern is what setup needs
        frame = tip.surface_frame(obs.surface_normal)  # the ground plane's, taken for the run
        self._backend.set_surface(frame)
        if frame[2, 2] != 1.0:  # on a slope the rows are solved in the surface frame, where D is dense
            D = np.ones((N_DIST, N_VAR))
        # OSQP refuses l > u at setup: an empty u_z range is reported as infeasible by the enforcer
        self._bounds_status = (
            f"{fallback.PRIMAL_INFEASIBLE}: u_min = {u_min} N > u_max = {self.u_max} N" if u_min > self.u_max else ""
        )
        self._backend.setup(mu_s, u_min, max(self.u_max, u_min), D, faces, f_max)
        self._faces = faces
        self._backend.reset_warm_start()
        self._last_a = None
        self._ready = True

    def command(self, obs: Observation) -> Command:
        """Solve the QP for this step; on failure fall back (:mod:`governors.fallback`).

        The observation is validated first (:mod:`governors.validate`): wrong shapes or types, NaN/inf,
        ``mass``/``mu_s`` <= 0 or ``u_min`` < 0 give a flagged fallback, never a solver call.
        """
        if validate.fast_code(obs, 1.0) != validate.OK:
            detail = validate.problem(obs, dt=False) or f"{validate.INVALID_STATUS}: argument types"
            return self._fallback(obs, detail, 0, math.nan, valid=False)
        backend = self._backend
        faces = obs.friction_faces
        if faces is not self._faces and not (isinstance(faces, np.ndarray) and np.array_equal(faces, self._faces)):
            problem = validate.faces_problem(faces)
            if problem:
                return self._fallback(obs, problem, 0, math.nan, valid=False)
            self._ready = False  # another pyramid: set the solver up again
        f_max = getattr(obs, "force_max_N", math.inf)
        if f_max != backend.f_max or backend.n_bound:
            problem = validate.bound_problem(obs)
            if problem:
                return self._fallback(obs, problem, 0, math.nan, valid=False)
        preview = getattr(obs, "workspace_preview_s", math.nan)
        workspace = preview == preview  # anything but NaN (the default, off) asks for the workspace rows
        if workspace or backend.n_extra:
            problem = validate.workspace_problem(obs)
            if problem:
                return self._fallback(obs, problem, 0, math.nan, valid=False)
        if (not self._ready or obs.mu_s != backend.mu_s or obs.u_min != backend.u_min or f_max != backend.f_max
                or workspace != bool(backend.n_extra)):
            self.reset(obs)  # first call without reset, or the friction model changed
        if self._bounds_status:
            return self._fallback(obs, self._bounds_status, 0, math.nan)
        if backend.n_bound and validate.rows_empty(obs):
            return self._fallback(obs, fallback.INFEASIBLE_ROWS, 0, math.nan)
        sol = backend.solve(obs)
        if not sol.found:
            return self._fallback(obs, sol.status, sol.iterations, sol.solver_time_us)
        a = self._last_a = sol.a
        return self._new_command(a, None, sol.x.reshape(2, 3).copy(), sol.status, sol.iterations, sol.solver_time_us,
                                 False)

    def qp_problem(self, obs: Observation) -> DenseQp | None:
        """The QP this enforcer solves for ``obs``, as dense qpsolvers matrices (``grfbench export-qp``).

        Built by the backend from the same rows its ``solve`` uses (:meth:`RowsBackend.step_rows`,
        :meth:`RowsBackend.dense_problem`), for the friction model of the last :meth:`reset` or :meth:`command`:
        call it after :meth:`command` on the same observation. The variables are the stacked GRF ``[u_1; u_2]``
        (6,) [N], in the ground's surface frame on a slope (``backend.frame`` rows; the identity on level ground).

        Returns
        -------
        DenseQp or None
            None when this step has no QP (not set up yet, a singular support, non-finite rows, an empty ``u_z``
            range).

        Raises
        ------
        InputError
            If the backend does not solve the 6-variable problem (``gi_numba`` solves it in 3 net-force variables).
        """
        backend = self._backend
        if not isinstance(backend, RowsBackend):
            raise InputError("QpEnforcer.solver", self.solver,
                             "a backend of the 6-variable problem (any but gi_numba) to export its QP")
        if not self._ready or self._bounds_status or validate.fast_code(obs, 1.0) != validate.OK:
            return None
        rows = backend.step_rows(obs)
        return None if isinstance(rows, str) else backend.dense_problem(*rows)

    # ------------------------------------------------------------------ helpers

    def _fallback(self, obs: Observation, status: str, iters: int, t_us: float, valid: bool = True) -> Command:
        """The first applicable fallback of :data:`governors.fallback.FALLBACK_CHAIN` (no plan here)."""
        a, why = fallback.fallback_acceleration(obs, valid, self._last_a)
        return Command(a=a, status=fallback.fallback_status(status, why), iterations=iters, solver_time_us=t_us,
                       fallback=True)

