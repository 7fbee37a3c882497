"""The ``mpc`` enforcer: validation, the stages' geometry and rows, one backend solve per re-plan, the plan.

Stage ``k`` covers ``[t + k dt, t + (k+1) dt)`` (:mod:`governors.mpc.stages`); the backend
(:mod:`governors.mpc.backends`) is built once (at the first ``reset``, and again only if ``K``
changes). With ``resolve_every = k`` the plan is re-solved every ``k`` calls and, in between, the
input of the stage the current time falls in is applied (status ``"held"``).

A solver failure never raises: the command falls back to the previous plan's input for the
current time while it lasts, else the last good acceleration, else the PD ``K (x_r - x_p)``,
with ``fallback=True`` and a status that says why (:mod:`governors.fallback`).
"""

from __future__ import annotations

import math

import numpy as np

from plant import validation as check
from plant.exceptions import InputError, UnknownNameError

from .. import fallback, tip, validate
from ..base import Command, Observation, command_factory
from ..dense_qp import DenseQp
from ..tip import DEFAULT_FACES, N_ROWS, n_rows
from .backends import BACKENDS, make_backend
from .problem import MpcModel, condensed_cost, double_integrator, riccati_cost_to_go, weights_from_gains
from .stages import (
    all_finite,
    grf_fast,
    stage_geometry_fast,
    stage_rows_bound_fast,
    stage_rows_fast,
    stage_workspace_rows_fast,
)

CALL_MODES = ("buffer", "positional")
"""How a CasADi backend is evaluated (:mod:`governors.mpc.backends.casadi_plugins`)."""

STAGE_EPS = 1e-9
"""Rounding allowance when counting the whole stages elapsed since a plan was made [-]."""

MAX_HORIZON = 200
"""Largest horizon ``N`` [stages] :class:`MpcEnforcer` accepts, from the cost of building its backend.

The build (``reset``: the CasADi plugin on the symbolic condensed problem, or the condensed ``H^-1`` of
``gi_numba``) grows faster than ``N^2`` in time and about as ``N^2`` in memory, and a CasADi build runs largely in
native code, where SIGINT and SIGTERM wait until control returns to Python. Measured on the 2-core development
machine under load (build = construction + the first ``reset``; memory = peak RSS above the process before it; first
solve after it):

====  =======================  =======================  =======================  =======================
N     osqp                     qpoases                  daqp                     gi_numba
====  =======================  =======================  =======================  =======================
10    0.02 s, 0 MB             0.01 s, 0 MB             0.04 s, 0 MB             0.005 s, 0 MB
50    0.17 s, 3 MB             0.13 s, 5 MB             0.22 s, 3 MB             0.20 s, 3 MB
100   0.79 s, 9 MB             0.83 s, 15 MB            0.44 s, 12 MB            0.15 s, 9 MB
200   3.4 s, 28 MB (solve      7.2 s, 51 MB             5.8 s, 41 MB (solve      1.6 s, 29 MB
      81 ms)                                            0.30 s)
400   98 s, 99 MB (solve       112 s, 190 MB            55 s, 153 MB (solve      2.7 s, 114 MB
      3.8 s)                                            3.1 s)
====  =======================  =======================  =======================  =======================

Time binds first: at ``N = 200`` every backend builds in under 10 s, at 400 the CasADi builds take about 1-2 min
each and a single solve takes seconds (no longer a controller at a 1 ms control period). A SIGINT is acted on only
between native calls: sent into a build it stopped the process 0.6 s (osqp, 1 s in) and 0.8-1.1 s (qpoases, 1 and
4 s in) later at ``N = 200``, but 7.7 s later at 400 (osqp, 15 s in), and not within 10 min at 100000 (the probe
that found this bound missing, at 3 GB by then). Memory, ``~ N^2`` (about 1.2 kB x N^2 at 400), is 51 MB at most at
200 and would pass a few GB only near ``N = 2000``, well above this bound; ``N = 100000`` would need terabytes.
``N = 200`` is also 2 s of prediction at the default 0.01 s stages, eight trot phases of 0.25 s: longer horizons add
no information the gait schedule has.
"""


def available_solvers() -> list[str]:
    """Solver names :class:`MpcEnforcer` accepts on this machine (the CasADi plugins that load, then
    ``gi_numba``; :mod:`governors.mpc.backends`)."""
    return list(BACKENDS)


class MpcEnforcer:
    """Linear MPC on the TIP point-mass model with the TIP friction rows at every stage.

    Parameters (keyword-only, all with defaults)
    ----------
    horizon : int
        Number of stages ``N`` (1 to :data:`MAX_HORIZON`). Default 10.
    stage_dt_s : float
        Stage period [s] (> 0). Default 0.01 s (horizon 0.1 s).
    solver : str
        One of :func:`available_solvers`: a CasADi plugin name, or ``"gi_numba"`` (compiled dual
        active set, no CasADi; ``solver_options`` and ``call_mode`` then do not apply). Default ``"osqp"``.
    resolve_every : int
        Re-solve every this many calls and hold the plan in between (>= 1). Default 1.
    input_weight : float
        ``rho`` of ``R = rho I`` [s^4/m^2] (> 0); ``Q`` scales with it (only the ratio matters). Default 1.
    state_weight : array (6,) or None
        Diagonal of ``Q`` per second of horizon [1/m^2, s^2/m^2]; None derives it from ``K``.
    solver_options : dict or None
        Extra options merged into the plugin's options (e.g. ``{"osqp": {"max_iter": 10}}``).
    call_mode : str
        ``"buffer"`` (default): evaluate through ``Function.buffer()``, CasADi reading and writing
        preallocated NumPy arrays (no conversion); ``"positional"``: the ordinary positional call
        ``solver(x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0)`` (converts every argument to a DM).

    Raises
    ------
    UnknownNameError
        If ``solver`` is not one of :func:`available_solvers`.
    InputError
        If a numeric option is out of range (``horizon`` above :data:`MAX_HORIZON` too), or the backend refuses
        ``solver_options``.
    """

    name = "mpc"
    enforces_model_constraint = True
    """Every command it does not flag (fallback, ``*infeasible*``) keeps the TIP model rows (the enforcer contract,
    :mod:`bench.contract`)."""

    def __init__(
        self,
        *,
        horizon: int = 10,
        stage_dt_s: float = 0.01,
        solver: str = "osqp",
        resolve_every: int = 1,
        input_weight: float = 1.0,
        state_weight: np.ndarray | None = None,
        solver_options: dict | None = None,
        call_mode: str = "buffer",
    ) -> None:
        names = available_solvers()
        if not isinstance(solver, str) or solver not in names:
            raise UnknownNameError("MpcEnforcer.solver", solver, names)
        self.solver = solver
        self.horizon = check_horizon(horizon)
        self.stage_dt_s = check.positive("MpcEnforcer.stage_dt_s", stage_dt_s, "s")
        self.resolve_every = _positive_int("MpcEnforcer.resolve_every", resolve_every)
        self.input_weight = check.positive("MpcEnforcer.input_weight", input_weight)
        if state_weight is None:
            self.state_weight = None
        else:
            sw = check.array("MpcEnforcer.state_weight", state_weight, (6,), copy=True)
            if np.any(sw < 0.0):
                raise InputError("MpcEnforcer.state_weight", sw.tolist(), "six finite weights >= 0")
            self.state_weight = sw
        if solver_options is not None and not isinstance(solver_options, dict):
            raise InputError("MpcEnforcer.solver_options", solver_options, "a dict of CasADi plugin options or None")
        self.solver_options = dict(solver_options or {})
        if call_mode not in CALL_MODES:
            raise UnknownNameError("MpcEnforcer.call_mode", call_mode, list(CALL_MODES))
        self.call_mode = call_mode
        self._backend = make_backend(solver, self.horizon, self.solver_options, call_mode)
        N = self.horizon
        self.A_d, self.B_d = double_integrator(self.stage_dt_s)
        self._p_pred = np.empty((N, 3))
        self._feet = np.empty((N, 2, 3))
        self._faces = DEFAULT_FACES
        self._J = np.empty((N, N_ROWS, 3))
        self._d = np.empty((N, N_ROWS))
        self._new_command = command_factory()
        self._built_for: np.ndarray | None = None
        self._condensed: tuple | None = None
        self.Q = self.R = self.P = None
        self._frame = np.eye(3)  # the ground's contact frame: level until reset says otherwise
        self._f_max = math.inf  # the force bound the backend is built for (inf: off, the paper's rows)
        self._workspace = False  # built with the workspace rows (12 per stage after the force rows)
        self._stage_hips = np.empty((2, 3))
        self._reset_run()

    @property
    def backend(self):
        """The solver backend this enforcer drives (built at construction; the timing tools time its
        solver call apart from the rest of :meth:`command`, bench/timing/kernel_layers.py)."""
        return self._backend

    # ------------------------------------------------------------------ build

    def _build(self, K: np.ndarray, faces: np.ndarray = DEFAULT_FACES, f_max: float = math.inf,
               workspace: bool = False) -> None:
        """Build the backend for the gains ``K``, the pyramid ``faces``, the force bound ``f_max`` [N] (``inf``:
        off) and the ``workspace`` rows (once per distinct set) and compile the stage kernels."""
        dt = self.stage_dt_s
        Q, R = weights_from_gains(K, self.input_weight, dt)
        if self.state_weight is not None:
            Q = np.diag(self.state_weight) * dt
        P = riccati_cost_to_go(self.A_d, self.B_d, Q, R)
        self.Q, self.R, self.P = Q, R, P
        rows = n_rows(faces, tip.bound_count(f_max), workspace)
        self._faces = faces
        self._f_max = f_max
        self._workspace = workspace
        self._J = np.empty((self.horizon, rows, 3))
        self._d = np.empty((self.horizon, rows))
        self._backend.build(MpcModel(self.horizon, dt, self.A_d, self.B_d, Q, R, P, rows))
        self._compile_kernels()
        self._built_for = np.array(K, dtype=float, copy=True)
        self._condensed = None  # condensed_cost of this build, made by qp_problem on its first call

    def _compile_kernels(self) -> None:
        """Compile (or load) the numba kernels now, not inside the first timed call (~0.7 s)."""
        N = self.horizon
        feet = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
        stage_rows_fast(np.zeros((N, 3)), np.broadcast_to(feet, (N, 2, 3)).copy(), 1.0, 0.5, 0.0, self._faces,
                        np.empty_like(self._J), np.empty_like(self._d), np.eye(3))
        if math.isfinite(self._f_max):
            stage_rows_bound_fast(np.zeros((N, 3)), np.broadcast_to(feet, (N, 2, 3)).copy(), feet, 1.0, 0.5, 0.0,
                                  self._f_max, self._faces, np.empty_like(self._J), np.empty_like(self._d), np.eye(3),
                                  self._stage_hips)
        if self._workspace:
            stage_workspace_rows_fast(np.zeros((N, 3)), np.broadcast_to(feet, (N, 2, 3)).copy(), feet + (0, 0, 0.5),
                                      np.zeros(3), np.eye(3), 1.0, np.ones((3, 2)), 0.1, self._J.shape[1] - 12,
                                      np.empty_like(self._J), np.empty_like(self._d), self._stage_hips)
        grf_fast(np.zeros(6), feet, np.zeros(3), 1.0, np.empty((2, 3)))
        stage_geometry_fast(np.zeros(6), 0.0, self.stage_dt_s, np.array([0.25, 0.5]), np.stack([feet, feet]), feet,
                            np.empty((N, 3)), np.empty((N, 2, 3)))
        all_finite(np.zeros(2), np.zeros(2))

    # ------------------------------------------------------------------ protocol

    def reset(self, obs: Observation) -> None:
        """Build the solver if needed (``K`` of this run) and forget the previous plan; take the ground plane's
        normal for the run (``obs.surface_normal``: every stage's pyramids aligned with it)."""
        check.positive("Observation.mass", obs.mass, "kg")
        check.positive("Observation.mu_s", obs.mu_s)
        check.non_negative("Observation.u_min", obs.u_min, "N")
        K = check.array("Observation.K", obs.K, (3, 6))
        check.array("Observation.x_p", obs.x_p, (6,))
        check.array("Observation.stance_feet", obs.stance_feet, (2, 3))
        n_phase = np.shape(obs.schedule_times_s)[0] if np.ndim(obs.schedule_times_s) == 1 else -1
        if n_phase < 0:
            raise InputError("Observation.schedule_times_s", obs.schedule_times_s, "a 1-D array of phase end times [s]")
        check.array("Observation.schedule_feet", obs.schedule_feet, (n_phase, 2, 3))  # the kernel reads it unchecked
        faces = getattr(obs, "friction_faces", DEFAULT_FACES)
        problem = validate.faces_problem(faces)
        if problem:
            raise InputError("Observation.friction_faces", problem, "a pyramid of governors.tip.pyramid_faces")
        f_max = validate.check_bound(obs)
        workspace = validate.check_workspace(obs)
        if (self._built_for is None or not np.array_equal(K, self._built_for) or not self._same_faces(faces)
                or f_max != self._f_max or workspace != self._workspace):
            self._build(K, np.ascontiguousarray(faces, dtype=np.float64), f_max, workspace)
        self._frame = tip.surface_frame(obs.surface_normal)
        self._reset_run()

    def _same_faces(self, faces) -> bool:
        """True if ``faces`` is the pyramid the backend is built for (an identity check first: cheap per call)."""
        return faces is self._faces or (isinstance(faces, np.ndarray) and np.array_equal(faces, self._faces))

    def _reset_run(self) -> None:
        self._plan: np.ndarray | None = None  # (N, 3) inputs of the last good solve
        self._plan_time_s = math.nan
        self._lam_plan = np.zeros(self._J.shape[1] * self.horizon)
        self._calls = 0
        self._last_a: np.ndarray | None = None

    def command(self, obs: Observation) -> Command:
        """One control step: solve (or hold the plan), see the module docstring.

        The observation is validated first (:mod:`governors.validate`, including ``x_r_rate``, ``time_s``
        and the schedule): a bad one gives a flagged fallback, never a solver call.
        """
        if validate.fast_code(obs) != validate.OK or self._schedule_problem(obs):
            detail = (validate.problem(obs, x_r_rate=True, schedule=True)
                      or f"{validate.INVALID_STATUS}: argument types")
            return self._fallback(obs, detail, 0, math.nan, valid=False)
        f_max = getattr(obs, "force_max_N", math.inf)
        if f_max != self._f_max or math.isfinite(self._f_max):
            problem = validate.bound_problem(obs)
            if problem:
                return self._fallback(obs, problem, 0, math.nan, valid=False)
        preview = getattr(obs, "workspace_preview_s", math.nan)
        workspace = preview == preview  # anything but NaN (the default, off) asks for the workspace rows
        if workspace or self._workspace:
            problem = validate.workspace_problem(obs)
            if problem:
                return self._fallback(obs, problem, 0, math.nan, valid=False)
        if (self._built_for is None or not np.array_equal(obs.K, self._built_for)
                or not self._same_faces(obs.friction_faces) or f_max != self._f_max or workspace != self._workspace):
            problem = validate.faces_problem(obs.friction_faces)
            if problem:
                return self._fallback(obs, problem, 0, math.nan, valid=False)
            self.reset(obs)
        due = self._calls % self.resolve_every == 0
        self._calls += 1
        if not due and self._plan is not None:
            a = self._plan_input(obs.time_s)
            if a is not None:
                return Command(a=a, grf=self._grf(obs, a), status="held", solver_time_us=0.0)
        return self._solve(obs)

    # ------------------------------------------------------------------ helpers

    def stage_geometry(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """Where each stage's rows are linearised: ``(p_com (N, 3) [m], feet (N, 2, 3) [m])``.

        Stage ``k`` (start time ``t + k dt``): CoM at ``p + k dt v``; feet of the schedule phase
        whose end time is the first one after ``t + k dt`` (the last phase if the schedule ends
        earlier); stage 0 uses ``obs.stance_feet``.
        """
        self._fill_stage_geometry(obs)
        return self._p_pred.copy(), self._feet.copy()

    def _fill_stage_geometry(self, obs: Observation) -> None:
        stage_geometry_fast(obs.x_p, float(obs.time_s), self.stage_dt_s, obs.schedule_times_s, obs.schedule_feet,
                            obs.stance_feet, self._p_pred, self._feet)

    def _fill_rows(self, obs: Observation) -> str:
        """Every stage's geometry and rows ``J``, ``d`` for ``obs``; "" or the status why there are none."""
        self._fill_stage_geometry(obs)
        if math.isfinite(self._f_max):
            if validate.rows_empty(obs):
                return fallback.INFEASIBLE_ROWS
            ok = stage_rows_bound_fast(self._p_pred, self._feet, np.ascontiguousarray(obs.stance_hips, dtype=float),
                                       float(obs.mass), float(obs.mu_s), float(obs.u_min), self._f_max, self._faces,
                                       self._J, self._d, self._frame, self._stage_hips)
        else:
            ok = stage_rows_fast(self._p_pred, self._feet, float(obs.mass), float(obs.mu_s), float(obs.u_min),
                                 self._faces, self._J, self._d, self._frame)
        if not ok:
            return fallback.SINGULAR_SUPPORT
        if self._workspace:  # each stage's workspace block after its force rows
            f8 = np.float64
            stage_workspace_rows_fast(self._p_pred, self._feet, np.ascontiguousarray(obs.stance_hips, dtype=f8),
                                      np.ascontiguousarray(obs.x_p[3:6], dtype=f8),
                                      np.ascontiguousarray(obs.body_rotation, dtype=f8), float(obs.mass),
                                      np.ascontiguousarray(obs.joint_ranges, dtype=f8), float(obs.workspace_preview_s),
                                      self._J.shape[1] - tip.WORKSPACE_ROWS, self._J, self._d, self._stage_hips)
        return ""

    @property
    def plan(self) -> np.ndarray | None:
        """The inputs ``a_0..a_{N-1}`` (N, 3) [m/s^2] of the last good solve (a copy), None before the first."""
        return None if self._plan is None else self._plan.copy()

    def qp_problem(self, obs: Observation) -> DenseQp | None:
        """The condensed QP the backend solves for ``obs``, as dense qpsolvers matrices (``grfbench export-qp``).

        Variables the inputs ``w = [a_0; ..; a_{N-1}]`` (3N,) [m/s^2]; cost ``1/2 w'Hw + f'w`` with ``H`` and
        ``f = F0 x_p - F1 x_r - F2 x_r_rate`` of :func:`governors.mpc.problem.condensed_cost` (the constant dropped);
        rows ``-J_k a_k <= d_k`` of every stage from the same kernels as :meth:`command` (``J a + d >= 0``). Call it
        after :meth:`command` on the same observation (the backend is then built for its ``K`` and rows).

        Returns
        -------
        DenseQp or None
            None when this step has no QP (not built yet, an invalid observation, a singular support, empty rows).
        """
        if self._built_for is None or validate.fast_code(obs) != validate.OK or self._schedule_problem(obs):
            return None
        if self._fill_rows(obs):
            return None
        if self._condensed is None:
            H, F0, F1, F2 = condensed_cost(self.A_d, self.B_d, self.Q, self.R, self.P, self.horizon, self.stage_dt_s)
            self._condensed = (H, F0, F1, F2)
        H, F0, F1, F2 = self._condensed
        N, rows = self._J.shape[0], self._J.shape[1]
        G = np.zeros((N * rows, 3 * N))
        for k in range(N):
            G[k * rows : (k + 1) * rows, 3 * k : 3 * k + 3] = -self._J[k]
        q = F0 @ obs.x_p - F1 @ obs.x_r - F2 @ obs.x_r_rate
        return DenseQp(P=H.copy(), q=q, G=G, h=self._d.reshape(-1).copy(), A=None, b=None, lb=None, ub=None)

    def _solve(self, obs: Observation) -> Command:
        status = self._fill_rows(obs)
        if status:
            return self._fallback(obs, status, 0, math.nan)
        plan = self._plan
        shift = 0 if plan is None else min(max(self._stages_elapsed(obs.time_s), 0), self.horizon - 1)
        sol = self._backend.solve(obs, self._J, self._d, plan, self._lam_plan, shift)
        if not sol.found:
            return self._fallback(obs, sol.status, sol.iterations, sol.solver_time_us)
        self._plan = plan = sol.x.reshape(self.horizon, 3).copy()
        self._plan_time_s = obs.time_s
        if sol.duals is not None:
            self._lam_plan = sol.duals.copy()
        a = plan[0].copy()
        self._last_a = a
        return self._new_command(a, None, self._grf(obs, a), sol.status, max(sol.iterations, 0), sol.solver_time_us,
                                 False)

    def _stages_elapsed(self, t: float) -> int:
        """Whole stages between the stored plan's time and ``t``."""
        return int((t - self._plan_time_s) / self.stage_dt_s + STAGE_EPS)

    def _plan_input(self, t: float) -> np.ndarray | None:
        """Input of the stored plan for time ``t``, or None if the plan has run out."""
        if self._plan is None:
            return None
        k = self._stages_elapsed(t)
        if k < 0 or k >= self.horizon:
            return None
        return self._plan[k].copy()

    def _grf(self, obs: Observation, a: np.ndarray) -> np.ndarray | None:
        out = np.empty((2, 3))
        return out if grf_fast(obs.x_p, obs.stance_feet, a, float(obs.mass), out) else None

    def _schedule_problem(self, obs: Observation) -> bool:
        """True unless ``x_r_rate`` (6,), a finite ``time_s`` and a finite schedule of matching shapes."""
        rate, times, feet = obs.x_r_rate, obs.schedule_times_s, obs.schedule_feet
        try:
            return not (type(rate) is np.ndarray and rate.shape == (6,) and type(times) is np.ndarray
                        and times.ndim == 1 and type(feet) is np.ndarray and feet.shape == (times.shape[0], 2, 3)
                        and math.isfinite(obs.time_s) and all_finite(rate, times)
                        and all_finite(feet.reshape(-1), times))
        except Exception:  # noqa: BLE001 - wrong types (numba refuses them, or math.isfinite does)
            return True

    def _fallback(self, obs: Observation, status: str, iters: int, t_us: float, valid: bool = True) -> Command:
        """The first applicable fallback of :data:`governors.fallback.FALLBACK_CHAIN`."""
        plan_a = self._plan_input(obs.time_s) if valid else None
        a, why = fallback.fallback_acceleration(obs, valid, self._last_a, plan_a)
        grf = self._grf(obs, a) if valid else None
        return Command(a=a, grf=grf, status=fallback.fallback_status(status, why), iterations=max(iters, 0),
                       solver_time_us=t_us, fallback=True)


def check_horizon(value, field: str = "MpcEnforcer.horizon") -> int:
    """``value`` as a horizon ``N`` [stages]: an integer from 1 to :data:`MAX_HORIZON`, checked before anything is
    allocated or built (``grfbench scale`` checks its ``--horizons`` with it before recording its run).

    Raises
    ------
    InputError
        Naming ``field``, the value and the range (and why the top).
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= MAX_HORIZON:
        raise InputError(field, value, f"an integer from 1 to {MAX_HORIZON} (MAX_HORIZON: beyond it the backend's "
                         "build takes minutes, mostly in native code that Ctrl-C waits for)")
    return int(value)


def _positive_int(field: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(field, value, "an integer >= 1")
    return int(value)
