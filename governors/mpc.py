"""CasADi MPC enforcer on the TIP point-mass model (``mpc``; docs/qp_mpc.md).

Model: the CoM as a double integrator, ``x = [p, v]`` (6,), input the body
acceleration ``a`` (3,), discretised exactly at the stage period ``dt``:
``x_{k+1} = A_d x_k + B_d a_k`` with ``A_d = [[I, dt I], [0, I]]``,
``B_d = [[dt^2/2 I], [dt I]]``.

Problem (condensed: the decision variables are the inputs ``a_0..a_{N-1}``, 3N):

.. code-block:: text

    minimise   sum_{k=1}^{N-1} |x_k - r_k|_Q^2 + |x_N - r_N|_P^2 + sum_{k=0}^{N-1} |a_k|_R^2
    s.t.       J_a(k) a_k + d_a(k) >= 0,   k = 0..N-1    (the TIP rows of governors.tip, 10 per stage)

* ``r_k = x_r + k dt x_r_rate``: the target reference over the horizon.
* Weights derived from ``K`` (per axis, ``R = rho``): ``Q_p = rho K_p^2``, ``Q_v = rho max(K_d^2 - 2 K_p, 0)``,
  multiplied by ``dt`` (stage sums approximate the continuous cost). For a continuous double
  integrator this ``(Q, R)`` is the LQ cost whose optimal gains are ``K_p`` and
  ``sqrt(Q_v / rho + 2 K_p)``: the authors' ``K_d`` where ``K_d^2 >= 2 K_p`` (x axis: exactly their
  PD), ``sqrt(2 K_p)`` otherwise (y: 5.48 for their 5; z: 6.32 for their 0, i.e. the MPC adds
  vertical damping the PD does not have; no quadratic cost reproduces an undamped PD).
* ``P``: the fixed point of the Riccati recursion for ``(A_d, B_d, Q, R)`` (the infinite-horizon
  cost-to-go), so that without active constraints the MPC is the infinite-horizon discrete LQR
  whatever ``N``.
* Stage ``k`` covers ``[t + k dt, t + (k+1) dt)``; its stance feet are those the gait schedule
  (``obs.schedule_times_s``, ``schedule_feet``) gives at ``t + k dt``, and its rows are linearised
  at the constant-velocity prediction ``p + k dt v`` of the CoM (stage 0 at the plant: exact).

The solver (``solver=`` a CasADi ``qpsol`` plugin, ``"ipopt"`` through ``nlpsol``, or
``"gi_numba"``: the condensed QP by a compiled dual active-set method, no CasADi) is built once
(at the first ``reset``, and again only if ``K`` changes); per call only the parameter vector
(``x_p``, the reference, the stage rows) and the bounds are written into preallocated arrays, the
previous plan (shifted to the current time) is the primal/dual warm start, and CasADi evaluates
through ``Function.buffer()`` on those arrays (``call_mode="positional"``: the positional call).
With ``resolve_every = k`` the plan is re-solved every ``k`` calls and, in between, the input of the
stage the current time falls in is applied (status ``"held"``).

A solver failure never raises: the command falls back to the previous plan's input for the
current time while it lasts, else the last good acceleration, else the PD ``K (x_r - x_p)``,
with ``fallback=True`` and a status that says why.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys

import numpy as np

from plant import validation as check
from plant.exceptions import InputError, UnknownNameError

from . import tip, validate
from .active_set import GI_INFEASIBLE, GI_MAX_ITER_REACHED, GI_OK, dual_active_set
from .base import Command, Observation, raise_if_interrupted
from .tip import MIN_SUPPORT_LENGTH_M, N_ROWS

try:  # numba is a dependency; keep the module importable without it
    from numba import njit
except ImportError:  # pragma: no cover
    njit = None

QP_PLUGINS = ("osqp", "qpoases", "daqp", "proxqp", "highs")
"""CasADi conic plugins offered by :func:`available_solvers`.

Left out after trying them here: ``hpipm`` (needs the staged OCP structure, refuses this
condensed QP at construction) and ``qrqp`` (hits its 1000-iteration limit on most calls).
"""
NLP_PLUGINS = ("ipopt",)
COMPILED = "gi_numba"
"""Not CasADi: the condensed QP solved by the compiled dual active-set method of :mod:`governors.active_set`."""

_PLUGIN_OPTIONS: dict[str, dict] = {
    "osqp": {
        # polishing off: OSQP 1.x prints "Polishing not needed" (ignoring verbose) whenever no row is active
        "osqp": {"verbose": False, "eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": False, "max_iter": 4000,
                 "adaptive_rho_interval": 25},
        "warm_start_primal": True,
        "warm_start_dual": True,
    },
    "qpoases": {"printLevel": "none", "sparse": False},
    "daqp": {},
    # max_iter 1000 (default 10000): an infeasible stage otherwise costs ~0.7 s before it is reported
    "proxqp": {"proxqp": {"eps_abs": 1e-7, "eps_rel": 0.0, "max_iter": 1000}, "warm_start_primal": True,
               "warm_start_dual": True},
    "highs": {"highs": {"output_flag": False}},
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
    "ipopt": {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-9,
                                             "warm_start_init_point": "yes"}},
}


_DAQP_EXITFLAGS = {1: "solved", 2: "soft_optimal", -1: "primal_infeasible", -2: "cycling", -3: "unbounded",
                   -4: "iteration_limit", -5: "nonconvex", -6: "initial_active_set_overdetermined"}


def available_solvers() -> list[str]:
    """Solver names :class:`MpcEnforcer` accepts on this machine (CasADi plugins that load)."""
    try:
        import casadi as ca
    except ImportError:  # pragma: no cover
        names = []
    else:
        names = [n for n in QP_PLUGINS if ca.has_conic(n)]
        names += [n for n in NLP_PLUGINS if ca.has_nlpsol(n)]
    if dual_active_set is not None and gi_gradient is not None:
        names.append(COMPILED)
    return names


# --------------------------------------------------------------------------- model pieces


def double_integrator(dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation ``(A_d (6, 6), B_d (6, 3))`` of ``p' = v, v' = a`` at period ``dt_s`` [s]."""
    I3 = np.eye(3)
    A = np.block([[I3, dt_s * I3], [np.zeros((3, 3)), I3]])
    B = np.vstack((0.5 * dt_s * dt_s * I3, dt_s * I3))
    return A, B


def weights_from_gains(K: np.ndarray, input_weight: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Stage weights ``(Q (6, 6), R (3, 3))`` derived from the PD gains ``K`` (module docstring)."""
    K_p = np.diag(K[:, 0:3]).astype(float)
    K_d = np.diag(K[:, 3:6]).astype(float)
    q_p = input_weight * K_p**2
    q_v = input_weight * np.maximum(K_d**2 - 2.0 * K_p, 0.0)
    return np.diag(np.concatenate((q_p, q_v))) * dt_s, input_weight * dt_s * np.eye(3)


def riccati_cost_to_go(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray,
                       tol: float = 1e-13, max_doublings: int = 80) -> np.ndarray:
    """Limit ``P`` of the Riccati recursion ``P <- Q + A'PA - A'PB (R + B'PB)^-1 B'PA`` from ``P = 0``.

    Computed by the structured doubling algorithm (each step doubles the number of recursion
    steps, so ``2^80`` steps at most). The recursion's limit (rather than
    ``scipy.linalg.solve_discrete_are``) also covers a ``Q`` that does not weight a marginally
    stable mode (the x position under the authors' ``K_p,x = 0``): the cost-to-go is then zero
    along that mode. Where the DARE has a stabilising solution the two agree.
    """
    n = A.shape[0]
    identity = np.eye(n)
    A_k = A.copy()
    G_k = B @ np.linalg.solve(R, B.T)
    H_k = Q.copy()
    for _ in range(max_doublings):
        W = np.linalg.inv(identity + G_k @ H_k)
        A_next = A_k @ W @ A_k
        G_next = G_k + A_k @ W @ G_k @ A_k.T
        H_next = H_k + A_k.T @ H_k @ W @ A_k
        H_next = 0.5 * (H_next + H_next.T)
        done = np.max(np.abs(H_next - H_k)) <= tol * max(1.0, np.max(np.abs(H_next)))
        A_k, G_k, H_k = A_next, 0.5 * (G_next + G_next.T), H_next
        if done:
            break
    return H_k


def stage_rows_reference(p_com: np.ndarray, feet: np.ndarray, mass: float, mu_s: float, u_min: float
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Readable reference: ``(J (N, 10, 3), d (N, 10))`` by :func:`governors.tip.acceleration_rows` per stage."""
    n = p_com.shape[0]
    J = np.empty((n, N_ROWS, 3))
    d = np.empty((n, N_ROWS))
    for k in range(n):
        J[k], d[k] = tip.acceleration_rows(p_com[k], feet[k], mass, mu_s, u_min)
    return J, d


def _stage_rows_kernel(p_com, feet, mass, mu_s, u_min, J, d):  # pragma: no cover - compiled
    """Fast version of :func:`stage_rows_reference`, writing into ``J``, ``d``; returns False if singular."""
    g = 9.81
    for k in range(p_com.shape[0]):
        dx = feet[k, 0, 0] - feet[k, 1, 0]
        dy = feet[k, 0, 1] - feet[k, 1, 1]
        L = math.sqrt(dx * dx + dy * dy)
        if not L > MIN_SUPPORT_LENGTH_M:
            return False
        sx = dx / L
        sy = dy / L
        ex = -sy
        ey = sx
        d1 = sx * (feet[k, 0, 0] - p_com[k, 0]) + sy * (feet[k, 0, 1] - p_com[k, 1])
        w = (L - d1) / L, d1 / L  # lever share of foot 1, foot 2
        for i in range(2):
            wi = w[i]
            # force-split rows of foot i: u_i = M_i F, M_i = 0.5 s s' + wi (e e' + z z')
            m00 = 0.5 * sx * sx + wi * ex * ex
            m01 = 0.5 * sx * sy + wi * ex * ey
            m11 = 0.5 * sy * sy + wi * ey * ey
            m22 = wi
            r = 5 * i
            # rows [mu uz - ux, mu uz + ux, mu uz - uy, mu uz + uy, uz - umin] times mass
            J[k, r + 0, 0] = -mass * m00
            J[k, r + 0, 1] = -mass * m01
            J[k, r + 0, 2] = mass * mu_s * m22
            J[k, r + 1, 0] = mass * m00
            J[k, r + 1, 1] = mass * m01
            J[k, r + 1, 2] = mass * mu_s * m22
            J[k, r + 2, 0] = -mass * m01
            J[k, r + 2, 1] = -mass * m11
            J[k, r + 2, 2] = mass * mu_s * m22
            J[k, r + 3, 0] = mass * m01
            J[k, r + 3, 1] = mass * m11
            J[k, r + 3, 2] = mass * mu_s * m22
            J[k, r + 4, 0] = 0.0
            J[k, r + 4, 1] = 0.0
            J[k, r + 4, 2] = mass * m22
            # d = c - J g with g = (0, 0, -9.81): c + 9.81 J[:, 2]
            for j in range(4):
                d[k, r + j] = g * J[k, r + j, 2]
            d[k, r + 4] = g * J[k, r + 4, 2] - u_min
    return True


def stage_geometry_reference(x_p: np.ndarray, time_s: float, stage_dt_s: float, horizon: int,
                             schedule_times_s: np.ndarray, schedule_feet: np.ndarray, stance_feet: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
    """Readable reference of the stage geometry: ``(p_com (N, 3), feet (N, 2, 3))`` [m].

    Stage ``k`` starts at ``t + k dt``: CoM at ``p + k dt v``; feet of the schedule phase whose end
    time is the first one after ``t + k dt`` (the last phase if the schedule ends earlier); stage 0
    uses ``stance_feet``.
    """
    tau = stage_dt_s * np.arange(horizon)
    p_com = x_p[0:3] + np.multiply.outer(tau, x_p[3:6])
    if len(schedule_times_s) == 0:  # no schedule: the current stance feet throughout
        return p_com, np.repeat(np.asarray(stance_feet, dtype=float)[None], horizon, axis=0)
    idx = np.minimum(np.searchsorted(schedule_times_s, time_s + tau, side="right"), len(schedule_times_s) - 1)
    feet = np.array(schedule_feet[idx], dtype=float)
    feet[0] = stance_feet
    return p_com, feet


def _stage_geometry_kernel(x_p, time_s, stage_dt_s, schedule_times_s, schedule_feet, stance_feet, p_com, feet
                           ):  # pragma: no cover - compiled
    """Fast version of :func:`stage_geometry_reference`, writing into ``p_com``, ``feet``."""
    n_phase = schedule_times_s.shape[0]
    j = 0
    for k in range(p_com.shape[0]):
        tau = k * stage_dt_s
        for i in range(3):
            p_com[k, i] = x_p[i] + tau * x_p[3 + i]
        t_k = time_s + tau
        while j < n_phase - 1 and schedule_times_s[j] <= t_k:  # first end time after t_k (times increase)
            j += 1
        for f in range(2):
            for i in range(3):
                feet[k, f, i] = stance_feet[f, i] if k == 0 or n_phase == 0 else schedule_feet[j, f, i]


def _all_finite_kernel(a, b):  # pragma: no cover - compiled
    """True if every entry of the 1-D arrays ``a`` and ``b`` is finite."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    for i in range(b.shape[0]):
        if not math.isfinite(b[i]):
            return False
    return True


def _split_kernel(p_com, feet, a, mass, out):  # pragma: no cover - compiled
    """TIP stance forces ``out`` (2, 3) [N] for the body acceleration ``a``; False if singular.

    Fast version of :func:`governors.tip.grf_from_acceleration`.
    """
    dx = feet[0, 0] - feet[1, 0]
    dy = feet[0, 1] - feet[1, 1]
    L = math.sqrt(dx * dx + dy * dy)
    if not L > MIN_SUPPORT_LENGTH_M:
        return False
    sx = dx / L
    sy = dy / L
    d1 = sx * (feet[0, 0] - p_com[0]) + sy * (feet[0, 1] - p_com[1])
    Fx = mass * a[0]
    Fy = mass * a[1]
    Fz = mass * (a[2] + 9.81)
    Fs = sx * Fx + sy * Fy  # along the support line: split evenly
    Fe = -sy * Fx + sx * Fy  # across it and vertical: lever rule
    for i in range(2):
        wi = (L - d1) / L if i == 0 else d1 / L
        out[i, 0] = 0.5 * Fs * sx - wi * Fe * sy
        out[i, 1] = 0.5 * Fs * sy + wi * Fe * sx
        out[i, 2] = wi * Fz
    return True


# ``gi_numba``: the condensed QP (one block of 10 rows per stage) is solved by
# governors.active_set.dual_active_set with these limits.
GI_MAX_ITER = 200
GI_TOL_N = 1e-9  # row violation below which a row counts as satisfied [N]
_GI_STATUS = {GI_MAX_ITER_REACHED: "maximum_iterations_reached", GI_INFEASIBLE: "primal_infeasible"}


def _gi_gradient_kernel(F0, F1, F2, x_p, x_r, x_r_rate, f):  # pragma: no cover - compiled
    """Linear term ``f = F0 x_p - F1 x_r - F2 x_r_rate`` of the condensed cost."""
    for i in range(f.shape[0]):
        acc = 0.0
        for j in range(6):
            acc += F0[i, j] * x_p[j] - F1[i, j] * x_r[j] - F2[i, j] * x_r_rate[j]
        f[i] = acc


if njit is not None:
    stage_rows_fast = njit(cache=True)(_stage_rows_kernel)
    grf_fast = njit(cache=True)(_split_kernel)
    gi_gradient = njit(cache=True, nogil=True)(_gi_gradient_kernel)
    stage_geometry_fast = njit(cache=True, nogil=True)(_stage_geometry_kernel)
    all_finite = njit(cache=True, nogil=True)(_all_finite_kernel)
else:  # pragma: no cover
    stage_rows_fast, grf_fast = _stage_rows_kernel, _split_kernel
    gi_gradient = None
    stage_geometry_fast, all_finite = _stage_geometry_kernel, _all_finite_kernel


def condensed_cost(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, P: np.ndarray, N: int, dt_s: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Condensed MPC cost ``1/2 w'Hw + f'w`` with ``f = F0 x_p - F1 x_r - F2 x_r_rate``.

    ``x_{k+1} = Phi_k x_p + Gam_k w``, stage weights ``Q`` (k < N), ``P`` (k = N), input weight ``R``,
    reference ``r_{k+1} = x_r + (k+1) dt x_r_rate``. Returns ``(H, F0, F1, F2)`` (3N x 3N, 3N x 6 each).
    """
    nx, nu = B.shape
    Phi = np.zeros((nx * N, nx))
    Gam = np.zeros((nx * N, nu * N))
    W = np.zeros((nx * N, nx * N))
    E1 = np.zeros((nx * N, nx))
    E2 = np.zeros((nx * N, nx))
    Ak = np.eye(nx)
    for k in range(N):
        Ak = A @ Ak
        Phi[nx * k : nx * (k + 1)] = Ak
        for j in range(k + 1):
            Gam[nx * k : nx * (k + 1), nu * j : nu * (j + 1)] = np.linalg.matrix_power(A, k - j) @ B
        W[nx * k : nx * (k + 1), nx * k : nx * (k + 1)] = P if k == N - 1 else Q
        E1[nx * k : nx * (k + 1)] = np.eye(nx)
        E2[nx * k : nx * (k + 1)] = (k + 1) * dt_s * np.eye(nx)
    GtW = Gam.T @ W
    H = GtW @ Gam + np.kron(np.eye(N), R)
    return 0.5 * (H + H.T), GtW @ Phi, GtW @ E1, GtW @ E2


# --------------------------------------------------------------------------- the enforcer


class MpcEnforcer:
    """Linear MPC on the TIP point-mass model with the TIP friction rows at every stage.

    Parameters (keyword-only, all with defaults)
    ----------
    horizon : int
        Number of stages ``N`` (>= 1). Default 10.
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
        If a numeric option is out of range.
    """

    name = "mpc"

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
        self.horizon = _positive_int("MpcEnforcer.horizon", horizon)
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
        if self.solver_options:
            self._check_solver_options()
        if call_mode not in ("buffer", "positional"):
            raise UnknownNameError("MpcEnforcer.call_mode", call_mode, ["buffer", "positional"])
        self.call_mode = call_mode
        N = self.horizon
        self.A_d, self.B_d = double_integrator(self.stage_dt_s)
        self._stage_times = self.stage_dt_s * np.arange(N)
        self._p_pred = np.empty((N, 3))
        self._feet = np.empty((N, 2, 3))
        self._J = np.empty((N, N_ROWS, 3))
        self._d = np.empty((N, N_ROWS))
        # solver inputs (x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0) and outputs (x, f, g, lam_x, lam_g, lam_p)
        self._w0 = np.zeros(3 * N)
        self._param = np.zeros(18 + 3 * N_ROWS * N)
        self._lbg = np.zeros(N_ROWS * N)
        self._ubg = np.full(N_ROWS * N, np.inf)
        self._lam_g0 = np.zeros(N_ROWS * N)
        self._inputs = (self._w0, self._param, np.full(3 * N, -np.inf), np.full(3 * N, np.inf), self._lbg,
                        self._ubg, np.zeros(3 * N), self._lam_g0)
        self._w = np.zeros(3 * N)
        self._lam_g = np.zeros(N_ROWS * N)
        self._outputs = (self._w, np.zeros(1), np.zeros(N_ROWS * N), np.zeros(3 * N), self._lam_g,
                         np.zeros(self._param.size))
        self._built_for: np.ndarray | None = None
        self._fn = None
        self._eval = None
        self.Q = self.R = self.P = None
        self._reset_run()

    # ------------------------------------------------------------------ build

    def _check_solver_options(self) -> None:
        """Refuse ``solver_options`` the plugin does not accept now, not inside the first solve of a run:
        CasADi checks them when a solver is built, so build one on a one-variable problem (a few ms)."""
        if self.solver == COMPILED:
            raise InputError("MpcEnforcer.solver_options", self.solver_options,
                             "None or {} with solver 'gi_numba' (no CasADi plugin to pass them to)")
        import casadi as ca

        x = ca.SX.sym("x", 1)
        options = _merge(_PLUGIN_OPTIONS.get(self.solver, {}), self.solver_options)
        options.setdefault("error_on_fail", False)
        build = ca.nlpsol if self.solver in NLP_PLUGINS else ca.qpsol
        try:
            with _quiet_stdout(True):
                build("options_check", self.solver, {"x": x, "f": x * x, "g": x}, options)
        except Exception as err:  # CasADi's RuntimeError: unknown option, type mismatch, ...
            lines = []
            for ln in str(err).splitlines():
                if ln.startswith(("Did you mean", ">", "Use print_options")):
                    break
                lines.append(ln.strip())
            first = " ".join(ln for ln in lines if ln) or type(err).__name__
            parts = [p.strip() for p in re.split(r"\.\.\./\S+?:\d+: ", first) if p.strip()]
            why = (parts[-1] if parts else first)[:200]  # the innermost message, without source paths
            raise InputError("MpcEnforcer.solver_options", self.solver_options,
                             f"options the CasADi plugin {self.solver!r} accepts (it said: {why})") from None

    def _build(self, K: np.ndarray) -> None:
        """Build the solver for the gains ``K`` (once per distinct ``K``)."""
        N, dt = self.horizon, self.stage_dt_s
        Q, R = weights_from_gains(K, self.input_weight, dt)
        if self.state_weight is not None:
            Q = np.diag(self.state_weight) * dt
        P = riccati_cost_to_go(self.A_d, self.B_d, Q, R)
        self.Q, self.R, self.P = Q, R, P
        if self.solver == COMPILED:
            self._build_compiled()
            self._built_for = np.array(K, dtype=float, copy=True)
            return
        import casadi as ca

        w = ca.SX.sym("a", 3 * N)
        prm = ca.SX.sym("p", self._param.size)
        x = prm[0:6]
        x_r, x_r_rate = prm[6:12], prm[12:18]
        J = prm[18:]
        A, B = ca.DM(self.A_d), ca.DM(self.B_d)
        Qs, Rs, Ps = ca.DM(Q), ca.DM(R), ca.DM(P)
        cost = 0
        g = []
        for k in range(N):
            a_k = w[3 * k : 3 * k + 3]
            J_k = ca.reshape(J[3 * N_ROWS * k : 3 * N_ROWS * (k + 1)], 3, N_ROWS).T  # row-major (10, 3)
            g.append(ca.mtimes(J_k, a_k))
            cost += ca.bilin(Rs, a_k, a_k)
            x = ca.mtimes(A, x) + ca.mtimes(B, a_k)
            e = x - (x_r + (k + 1) * dt * x_r_rate)
            cost += ca.bilin(Ps if k == N - 1 else Qs, e, e)
        problem = {"x": w, "p": prm, "f": 0.5 * cost, "g": ca.vertcat(*g)}
        options = _merge(_PLUGIN_OPTIONS.get(self.solver, {}), self.solver_options)
        options.setdefault("error_on_fail", False)
        options.setdefault("record_time", True)
        build = ca.nlpsol if self.solver in NLP_PLUGINS else ca.qpsol
        with _quiet_stdout(self.solver == "qpoases"):  # qpOASES prints its licence banner on construction
            self._fn = build("mpc", self.solver, problem, options)
        self._built_for = np.array(K, dtype=float, copy=True)
        self._eval = None
        if self.call_mode == "buffer":
            # zero-copy evaluation: CasADi reads the inputs from and writes the outputs into these arrays
            buf, self._eval = self._fn.buffer()
            for i, arr in enumerate(self._inputs):
                buf.set_arg(i, memoryview(arr))
            for i, arr in enumerate(self._outputs):
                buf.set_res(i, memoryview(arr))
            self._buffer = buf  # keep alive
            self._stats = buf.stats  # the buffer evaluates in its own memory: its stats, not fn's
        else:
            self._stats = self._fn.stats
        with _quiet_stdout(self.solver == "qpoases"):  # ... and again on its first solve
            self._call()
        raise_if_interrupted(self._stats().get("return_status", ""))  # a Ctrl-C OSQP caught in this warm-up call
        # compile the numba kernels now, not inside the first timed call (~0.7 s)
        feet = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
        stage_rows_fast(np.zeros((N, 3)), np.broadcast_to(feet, (N, 2, 3)).copy(), 1.0, 0.5, 0.0,
                        np.empty((N, N_ROWS, 3)), np.empty((N, N_ROWS)))
        grf_fast(np.zeros(6), feet, np.zeros(3), 1.0, np.empty((2, 3)))
        self._compile_geometry()

    def _compile_geometry(self) -> None:
        feet = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
        stage_geometry_fast(np.zeros(6), 0.0, self.stage_dt_s, np.array([0.25, 0.5]), np.stack([feet, feet]), feet,
                            np.empty((self.horizon, 3)), np.empty((self.horizon, 2, 3)))
        all_finite(np.zeros(2), np.zeros(2))

    def _build_compiled(self) -> None:
        """``gi_numba``: condensed matrices once, kernels compiled now."""
        N = self.horizon
        H, F0, F1, F2 = condensed_cost(self.A_d, self.B_d, self.Q, self.R, self.P, N, self.stage_dt_s)
        self._Hi = np.ascontiguousarray(np.linalg.inv(H))
        self._F = (np.ascontiguousarray(F0), np.ascontiguousarray(F1), np.ascontiguousarray(F2))
        self._f = np.zeros(3 * N)
        self._iters = np.zeros(1, dtype=np.int64)
        self._fn = COMPILED  # marks "built"
        self._eval = None
        feet = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
        J = np.empty((N, N_ROWS, 3))
        d = np.empty((N, N_ROWS))
        stage_rows_fast(np.zeros((N, 3)), np.broadcast_to(feet, (N, 2, 3)).copy(), 1.0, 0.5, 0.0, J, d)
        grf_fast(np.zeros(6), feet, np.zeros(3), 1.0, np.empty((2, 3)))
        gi_gradient(*self._F, np.zeros(6), np.zeros(6), np.zeros(6), self._f)
        dual_active_set(self._Hi, self._f, J, d, self._w, GI_TOL_N, GI_MAX_ITER, self._iters)
        self._compile_geometry()

    # ------------------------------------------------------------------ protocol

    def reset(self, obs: Observation) -> None:
        """Build the solver if needed (``K`` of this run) and forget the previous plan."""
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
        if self._built_for is None or not np.array_equal(K, self._built_for):
            self._build(K)
        self._reset_run()

    def _reset_run(self) -> None:
        self._plan: np.ndarray | None = None  # (N, 3) inputs of the last good solve
        self._plan_time_s = math.nan
        self._lam_plan = np.zeros(N_ROWS * self.horizon)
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
        if self._fn is None or not np.array_equal(obs.K, self._built_for):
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

    def _solve(self, obs: Observation) -> Command:
        N = self.horizon
        x_p = obs.x_p
        t = obs.time_s
        self._fill_stage_geometry(obs)
        if not stage_rows_fast(self._p_pred, self._feet, float(obs.mass), float(obs.mu_s), float(obs.u_min),
                               self._J, self._d):
            return self._fallback(obs, "singular_support", 0, math.nan)
        if self._fn is COMPILED:
            return self._solve_compiled(obs)
        prm = self._param
        prm[0:6] = x_p
        prm[6:12] = obs.x_r
        prm[12:18] = obs.x_r_rate
        prm[18:] = self._J.reshape(-1)
        np.negative(self._d.reshape(-1), out=self._lbg)
        if not all_finite(prm, self._lbg):  # CasADi would refuse it (and print every input)
            return self._fallback(obs, "non_finite_input", 0, math.nan)
        self._warm_start(t)
        try:
            self._call()
        except RuntimeError as err:  # CasADi refuses ill-posed data (e.g. NaN rows): report, never raise
            raise_if_interrupted(err)  # ... but a Ctrl-C it caught stops the run (CasADi's own check says so,
            with contextlib.suppress(Exception):  # OSQP's handler only leaves "interrupted" in the stats)
                status = self._stats().get("return_status", "")
                raise_if_interrupted(status)
            return self._fallback(obs, "casadi_error: " + str(err).strip().splitlines()[-1][:120], 0, math.nan)
        stats = self._stats()
        w = self._w
        iters = int(stats.get("iter_count", 0) or 0)
        t_s = float(stats.get("t_wall_solver", stats.get("t_wall_total", math.nan)))
        t_us = 1e6 * t_s if t_s > 0.0 else math.nan  # some plugins (osqp) leave it at 0
        status = stats.get("return_status", "unknown")
        if isinstance(status, (int, np.integer)) and not isinstance(status, bool):  # daqp reports its exit flag
            status = _DAQP_EXITFLAGS.get(int(status), f"exitflag_{int(status)}")
        status = str(status)
        raise_if_interrupted(status)  # the plugin's own Ctrl-C handler (OSQP) ended the solve
        if not stats.get("success", False) or not np.all(np.isfinite(w)):
            return self._fallback(obs, _status_name(status), iters, t_us)
        self._plan = w.reshape(N, 3).copy()
        self._plan_time_s = t
        self._lam_plan = self._lam_g.copy()
        a = self._plan[0].copy()
        self._last_a = a
        return Command(a=a, grf=self._grf(obs, a), status="ok", iterations=max(iters, 0), solver_time_us=t_us)

    def _solve_compiled(self, obs: Observation) -> Command:
        """``gi_numba``: gradient and dual active-set solve in two compiled calls (rows already built)."""
        f = self._f
        gi_gradient(self._F[0], self._F[1], self._F[2], obs.x_p, obs.x_r, obs.x_r_rate, f)
        if not all_finite(f, self._d.reshape(-1)):
            return self._fallback(obs, "non_finite_input", 0, math.nan)
        code = dual_active_set(self._Hi, f, self._J, self._d, self._w, GI_TOL_N, GI_MAX_ITER, self._iters)
        iters = int(self._iters[0])
        if code != GI_OK:
            return self._fallback(obs, _GI_STATUS.get(code, f"code_{code}"), iters, math.nan)
        if not np.isfinite(self._w).all():
            return self._fallback(obs, "non_finite_solution", iters, math.nan)
        self._plan = self._w.reshape(self.horizon, 3).copy()
        self._plan_time_s = obs.time_s
        a = self._plan[0].copy()
        self._last_a = a
        return Command(a=a, grf=self._grf(obs, a), status="ok", iterations=iters)

    def _call(self) -> None:
        """Evaluate the solver on the input arrays, results into the output arrays."""
        if self._eval is not None:
            try:
                self._eval()
            except SystemError as err:  # CasADi's buffer call saw Python's KeyboardInterrupt pending
                if isinstance(err.__cause__ or err.__context__, KeyboardInterrupt):
                    raise KeyboardInterrupt("interrupted during a CasADi solve") from None
                raise
            return
        res = self._fn(*self._inputs)
        self._w[:] = np.asarray(res[0]).reshape(-1)
        self._lam_g[:] = np.asarray(res[4]).reshape(-1)

    def _warm_start(self, t: float) -> None:
        """Write the previous plan (primal and row multipliers), shifted to time ``t``, as the warm start."""
        w0 = self._w0.reshape(self.horizon, 3)
        lam0 = self._lam_g0.reshape(self.horizon, N_ROWS)
        if self._plan is None:
            w0[:] = 0.0
            lam0[:] = 0.0
            return
        shift = min(max(int((t - self._plan_time_s) / self.stage_dt_s + 1e-9), 0), self.horizon - 1)
        lam = self._lam_plan.reshape(self.horizon, N_ROWS)
        n = self.horizon - shift
        w0[:n] = self._plan[shift:]
        w0[n:] = self._plan[-1]
        lam0[:n] = lam[shift:]
        lam0[n:] = 0.0

    def _plan_input(self, t: float) -> np.ndarray | None:
        """Input of the stored plan for time ``t``, or None if the plan has run out."""
        if self._plan is None:
            return None
        k = int((t - self._plan_time_s) / self.stage_dt_s + 1e-9)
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
        except Exception:  # wrong types (numba refuses them, or math.isfinite does)
            return True

    def _fallback(self, obs: Observation, status: str, iters: int, t_us: float, valid: bool = True) -> Command:
        """Previous plan, else last good command, else the unconstrained PD (valid observations only), else zero."""
        a = self._plan_input(obs.time_s) if valid else None
        if a is not None:
            why = "previous plan"
        elif self._last_a is not None:
            a, why = self._last_a.copy(), "last good command"
        else:
            a, why = (obs.K @ (obs.x_r - obs.x_p) if valid else None), "unconstrained PD"
            if a is None or not np.isfinite(a).all():
                a, why = np.zeros(3), "zero acceleration"
        grf = self._grf(obs, a) if valid else None
        return Command(a=a, grf=grf, status=f"{status}; fallback: {why}", iterations=max(iters, 0),
                       solver_time_us=t_us, fallback=True)


@contextlib.contextmanager
def _quiet_stdout(active: bool):
    """Silence the process's C-level stdout while ``active`` (used around solver construction only)."""
    if not active:
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            try:
                yield
            finally:
                os.dup2(saved, 1)
    finally:
        os.close(saved)


def _positive_int(field: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(field, value, "an integer >= 1")
    return int(value)


def _merge(base: dict, extra: dict) -> dict:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out


def _status_name(text: str) -> str:
    return str(text).strip().lower().replace(" ", "_")

