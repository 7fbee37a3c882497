"""Force-distribution QP enforcer (``qp``; docs/qp_mpc.md).

Decision variables: the two stance GRF ``u = [u_1; u_2]`` (6,) [N]. The problem
solved at every control step is

.. code-block:: text

    minimise    1/2 |u_1 + u_2 - F_des|^2 + 1/2 eps |u|^2        (+ 1/2 w |D u|^2 if soft)
    subject to  D u = 0                                             (TIP distribution rows, if hard)
                mu_s u_iz -+ u_ix >= 0,  mu_s u_iz -+ u_iy >= 0      (friction pyramid, i = 1, 2)
                u_min <= u_iz <= u_max

with ``F_des = m (K (x_r - x_p) - g)`` the net contact force the body PD asks
for, ``eps`` a small regulariser and ``D`` (3, 6) the rows 3-5 of the TIP
distribution matrix of :mod:`governors.tip` (divided by the support length so
that every row has unit scale). The commanded acceleration is
``a = (u_1 + u_2) / m + g``. With hard distribution rows the QP's forces are
exactly the TIP split of ``a``, so the model constraint at the applied command
``h_w`` equals the QP's own constraint values (up to the solver tolerance).

Backends (``solver=``):

* ``"osqp"`` (default): the ``osqp`` API directly, set up once per run with a
  fixed (dense) sparsity pattern, warm-started, only ``q`` and the values of
  the distribution rows (or of ``P`` when soft) updated per call.
* ``"daqp_direct"``, ``"quadprog_direct"``: direct calls of those dual
  active-set solvers (dense; no per-call wrapper work).
* ``"gi_numba"``: the same hard-row problem in its 3 net-force variables, solved
  by a compiled Goldfarb-Idnani dual active set (rows, solve and force split in
  one numba call; see ``_gi_kernel``).
* any solver of :mod:`qpsolvers` by its qpsolvers name (``"daqp"``,
  ``"quadprog"``, ``"clarabel"``, ...) or as ``"qpsolvers:<name>"`` (the only
  way to reach qpsolvers' OSQP: ``"qpsolvers:osqp"``).

A solver failure (infeasible problem, iteration limit, singular support)
never raises: the command falls back to the last good acceleration of the run,
else to the unconstrained PD ``a = K (x_r - x_p)``, with ``fallback=True`` and
a status that says why.
"""

from __future__ import annotations

import math

import numpy as np

from plant import validation as check
from plant.exceptions import InputError, SolverError, UnknownNameError
from plant.params import GRAVITY_MPS2

from .active_set import GI_INFEASIBLE, GI_MAX_ITER_REACHED, GI_OK, dual_active_set_core
from . import validate
from .base import Command, Observation, raise_if_interrupted
from .tip import MIN_SUPPORT_LENGTH_M

N_VAR = 6
N_FACES = 8  # four pyramid faces per foot
N_DIST = 3  # TIP distribution rows
BIG_BOUND = 1e30  # "infinity" for daqp bounds (its DAQP_INF)
INACCURATE_TOL_N = 1e-5
"""Largest constraint violation [N] with which an OSQP "solved inaccurate" answer is still used."""

_QPSOLVERS_PREFIX = "qpsolvers:"


def _qpsolvers_names() -> list[str]:
    try:
        import qpsolvers
    except ImportError:  # pragma: no cover - qpsolvers is a dependency
        return []
    return sorted(qpsolvers.available_solvers)


def _direct_names() -> list[str]:
    names = []
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover
        pass
    else:
        names.append("gi_numba")
    for name, module in (("osqp", "osqp"), ("daqp_direct", "daqp"), ("quadprog_direct", "quadprog")):
        try:
            __import__(module)
        except ImportError:  # pragma: no cover
            continue
        names.append(name)
    return names


def available_solvers() -> list[str]:
    """Solver names :class:`QpEnforcer` accepts on this machine.

    Returns
    -------
    list of str
        The direct backends (``gi_numba``, ``osqp``, ``daqp_direct``, ``quadprog_direct``),
        then every qpsolvers backend by its plain name (except ``osqp``, which
        means the direct API) and as ``qpsolvers:<name>``.
    """
    qps = _qpsolvers_names()
    return _direct_names() + [n for n in qps if n != "osqp"] + [_QPSOLVERS_PREFIX + n for n in qps]


# --------------------------------------------------------------------------- problem pieces


def face_rows(mu_s: float) -> np.ndarray:
    """Friction-pyramid face rows ``G`` (8, 6): ``G u >= 0`` [-].

    Rows 0-3 foot 1, rows 4-7 foot 2, each
    ``[mu u_z - u_x, mu u_z + u_x, mu u_z - u_y, mu u_z + u_y]`` (the order of
    :func:`governors.tip.friction_rows` without its normal-force row).
    """
    foot = np.array([[-1.0, 0.0, mu_s], [1.0, 0.0, mu_s], [0.0, -1.0, mu_s], [0.0, 1.0, mu_s]])
    G = np.zeros((N_FACES, N_VAR))
    G[0:4, 0:3] = foot
    G[4:8, 3:6] = foot
    return G


def distribution_rows(p_com: np.ndarray, feet: np.ndarray, out: np.ndarray) -> bool:
    """Write the TIP distribution rows ``D`` (3, 6) into ``out``; ``D u = 0`` [-].

    Rows: ``s.(u_1 - u_2)``, ``(d_1 u_1z - d_2 u_2z) / L``, ``(d_1 e.u_1 - d_2 e.u_2) / L``
    (rows 3-5 of :func:`governors.tip.distribution_matrix`, the last two divided by
    the support length ``L``). Only the entries that can be non-zero are written.

    Returns
    -------
    bool
        False (and ``out`` untouched) if the support is singular (feet closer than
        :data:`governors.tip.MIN_SUPPORT_LENGTH_M` horizontally).
    """
    dx = float(feet[0, 0] - feet[1, 0])
    dy = float(feet[0, 1] - feet[1, 1])
    length = math.hypot(dx, dy)
    if not length > MIN_SUPPORT_LENGTH_M:
        return False
    sx, sy = dx / length, dy / length
    ex, ey = -sy, sx
    w1 = (sx * (float(feet[0, 0]) - float(p_com[0])) + sy * (float(feet[0, 1]) - float(p_com[1]))) / length
    w2 = 1.0 - w1
    out[0, 0], out[0, 1], out[0, 3], out[0, 4] = sx, sy, -sx, -sy
    out[1, 2], out[1, 5] = w1, -w2
    out[2, 0], out[2, 1], out[2, 3], out[2, 4] = w1 * ex, w1 * ey, -w2 * ex, -w2 * ey
    return True


def _status_name(text: str) -> str:
    return str(text).strip().lower().replace(" ", "_")


# --------------------------------------------------------------------------- backends
#
# Each backend solves the problem above for given distribution rows D (3, 6) and
# desired net force F (3,) and returns (ok, u (6,), status, iterations, solver_time_us).


class _Backend:
    def __init__(self, soft: bool, regularization: float, weight: float) -> None:
        self.soft = soft
        self.regularization = regularization
        self.weight = weight
        self.mu_s = math.nan
        self.u_min = math.nan
        self.u_max = math.nan

    def base_hessian(self) -> np.ndarray:
        S = np.hstack((np.eye(3), np.eye(3)))
        return S.T @ S + self.regularization * np.eye(N_VAR)

    def setup(self, mu_s: float, u_min: float, u_max: float, D: np.ndarray) -> None:
        self.mu_s, self.u_min, self.u_max = mu_s, u_min, u_max

    def reset_warm_start(self) -> None:
        """Forget the previous solution (new run)."""

    def solve(self, D: np.ndarray, F: np.ndarray) -> tuple[bool, np.ndarray, str, int, float]:
        raise NotImplementedError


class _OsqpBackend(_Backend):
    """The osqp API directly, fixed dense pattern, values updated per call."""

    def __init__(self, soft, regularization, weight, eps_abs, eps_rel, max_iter, polish) -> None:
        super().__init__(soft, regularization, weight)
        self.settings = dict(
            eps_abs=eps_abs, eps_rel=eps_rel, max_iter=max_iter, polishing=polish, warm_starting=True,
            verbose=False, check_termination=5, adaptive_rho_interval=25,  # fixed interval: reproducible
        )
        self.solver = None
        self.n_rows = N_FACES + 2 + (0 if soft else N_DIST)
        self.q = np.zeros(N_VAR)
        self.A = np.zeros((self.n_rows, N_VAR), order="F")  # column-major: ravel('F') is the CSC data
        self.P = self.base_hessian()
        # upper triangle of P in CSC order (column by column, rows 0..col): the order of OSQP's Px
        self.p_rows = np.array([i for j in range(N_VAR) for i in range(j + 1)])
        self.p_cols = np.array([j for j in range(N_VAR) for i in range(j + 1)])

    def _p_data(self, P: np.ndarray) -> np.ndarray:
        return P[self.p_rows, self.p_cols]

    def setup(self, mu_s, u_min, u_max, D) -> None:
        import osqp
        import scipy.sparse as sp

        super().setup(mu_s, u_min, u_max, D)
        self.A[:] = 0.0
        self.A[0:N_FACES] = face_rows(mu_s)
        self.A[N_FACES, 2] = 1.0
        self.A[N_FACES + 1, 5] = 1.0
        lower = np.zeros(self.n_rows)
        u = np.full(self.n_rows, np.inf)
        lower[N_FACES : N_FACES + 2] = u_min
        u[N_FACES : N_FACES + 2] = u_max
        if self.soft:
            P = self.base_hessian() + self.weight * D.T @ D
        else:
            self.A[N_FACES + 2 :] = D
            u[N_FACES + 2 :] = 0.0
            P = self.P
        n_a = self.n_rows * N_VAR
        A_csc = sp.csc_matrix(
            (self.A.ravel(order="F").copy(), np.tile(np.arange(self.n_rows), N_VAR), np.arange(0, n_a + 1, self.n_rows)),
            shape=(self.n_rows, N_VAR),
        )
        n_p = len(self.p_rows)
        indptr = np.concatenate(([0], np.cumsum(np.arange(1, N_VAR + 1))))
        P_csc = sp.csc_matrix((self._p_data(P), self.p_rows.copy(), indptr), shape=(N_VAR, N_VAR))
        if P_csc.nnz != n_p or A_csc.nnz != n_a:  # pragma: no cover - scipy keeps explicit zeros given as data
            raise SolverError(f"OSQP set-up: the fixed sparsity pattern lost explicit zeros "
                              f"(P {P_csc.nnz}/{n_p}, A {A_csc.nnz}/{n_a} entries)")
        self.solver = osqp.OSQP()
        self.solver.setup(P_csc, self.q, A_csc, lower, u, **self.settings)
        # the compiled solver object the public wrapper drives; calling it directly skips the
        # wrapper's per-call bookkeeping (a namespace of ~20 info fields, a derivative cache)
        self.core = getattr(self.solver, "_solver", None)

    def reset_warm_start(self) -> None:
        if self.solver is not None:
            self.solver.warm_start(x=np.zeros(N_VAR), y=np.zeros(self.n_rows))

    def solve(self, D, F):
        q = self.q
        q[0:3] = F
        q[3:6] = F
        np.negative(q, out=q)
        core = self.core
        if self.soft:
            Px = self._p_data(self.P + self.weight * (D.T @ D))
            if core is not None:
                core.update_data_vec(q=q, l=None, u=None)
                core.update_data_mat(P_x=Px, P_i=None, A_x=None, A_i=None)
            else:
                self.solver.update(q=q, Px=Px)
        else:
            self.A[N_FACES + 2 :] = D
            Ax = self.A.ravel(order="F")
            if core is not None:
                core.update_data_vec(q=q, l=None, u=None)
                core.update_data_mat(P_x=None, P_i=None, A_x=Ax, A_i=None)
            else:
                self.solver.update(q=q, Ax=Ax)
        if core is not None:
            core.solve()
            info = core.info
            x = core.solution.x
        else:
            res = self.solver.solve(raise_error=False)
            info, x = res.info, res.x
        status_val = info.status_val
        raise_if_interrupted(info.status)  # OSQP's own handler caught a Ctrl-C during the solve ("interrupted")
        ok = status_val == 1  # OSQP_SOLVED
        if status_val == 2:  # OSQP_SOLVED_INACCURATE (ill-conditioned, e.g. CoM next to a foot): keep if feasible
            ok = self._feasible(x)
        return ok, x, _status_name(info.status), int(info.iter), 1e6 * (info.solve_time + info.polish_time)

    def _feasible(self, x: np.ndarray, tol_N: float = INACCURATE_TOL_N) -> bool:
        """True if ``x`` satisfies every constraint row to ``tol_N``."""
        Ax = self.A @ x
        lo = np.zeros(self.n_rows)
        hi = np.full(self.n_rows, np.inf)
        lo[N_FACES : N_FACES + 2] = self.u_min
        hi[N_FACES : N_FACES + 2] = self.u_max
        hi[N_FACES + 2 :] = 0.0
        return bool(np.all(Ax >= lo - tol_N) and np.all(Ax <= hi + tol_N))


class _DaqpBackend(_Backend):
    """Direct ``daqp.solve`` (dense dual active set), bounds on u_z as simple bounds."""

    def __init__(self, soft, regularization, weight) -> None:
        super().__init__(soft, regularization, weight)
        import daqp

        self.daqp = daqp
        n_rows = N_FACES + (0 if soft else N_DIST)
        self.A = np.zeros((n_rows, N_VAR))
        self.bu = np.full(N_VAR + n_rows, BIG_BOUND)
        self.bl = np.full(N_VAR + n_rows, -BIG_BOUND)
        self.sense = np.zeros(N_VAR + n_rows, dtype=np.int32)
        self.H = self.base_hessian()
        self.f = np.zeros(N_VAR)
        self.x_prev = None

    def setup(self, mu_s, u_min, u_max, D) -> None:
        super().setup(mu_s, u_min, u_max, D)
        self.A[0:N_FACES] = face_rows(mu_s)
        self.bl[[2, 5]] = u_min
        self.bu[[2, 5]] = u_max
        self.bl[N_VAR : N_VAR + N_FACES] = 0.0
        if not self.soft:
            self.bu[N_VAR + N_FACES :] = 0.0
            self.bl[N_VAR + N_FACES :] = 0.0
            self.sense[N_VAR + N_FACES :] = 5  # equality

    def reset_warm_start(self) -> None:
        self.x_prev = None

    def solve(self, D, F):
        f = self.f
        f[0:3] = F
        f[3:6] = F
        np.negative(f, out=f)
        if self.soft:
            H = self.H + self.weight * (D.T @ D)
        else:
            H = self.H
            self.A[N_FACES:] = D
        sense = self.sense.copy()  # daqp writes the final active set into sense
        x, _, exitflag, info = self.daqp.solve(H, f, self.A, self.bu, self.bl, sense)
        ok = exitflag >= 1
        status = "solved" if ok else {-1: "primal_infeasible", -2: "cycling", -3: "unbounded", -4: "iteration_limit",
                                      -5: "nonconvex", -6: "initial_active_set_overdetermined"}.get(int(exitflag),
                                                                                                f"exitflag_{exitflag}")
        return ok, np.asarray(x), status, int(info.get("iterations", 0)), 1e6 * float(info.get("solve_time", math.nan))


class _QuadprogBackend(_Backend):
    """Direct ``quadprog.solve_qp`` (Goldfarb-Idnani dual active set)."""

    def __init__(self, soft, regularization, weight) -> None:
        super().__init__(soft, regularization, weight)
        import quadprog

        self.quadprog = quadprog
        self.meq = 0 if soft else N_DIST
        n_rows = self.meq + N_FACES + 4
        self.Ct = np.zeros((n_rows, N_VAR))  # rows of C^T: C^T u >= b
        self.b = np.zeros(n_rows)
        self.G = self.base_hessian()
        self.a = np.zeros(N_VAR)

    def setup(self, mu_s, u_min, u_max, D) -> None:
        super().setup(mu_s, u_min, u_max, D)
        m = self.meq
        self.Ct[m : m + N_FACES] = face_rows(mu_s)
        k = m + N_FACES
        self.Ct[k, 2] = 1.0
        self.Ct[k + 1, 5] = 1.0
        self.Ct[k + 2, 2] = -1.0
        self.Ct[k + 3, 5] = -1.0
        self.b[k : k + 2] = u_min
        self.b[k + 2 : k + 4] = -u_max

    def solve(self, D, F):
        a = self.a
        a[0:3] = F
        a[3:6] = F
        if self.soft:
            G = self.G + self.weight * (D.T @ D)
        else:
            G = self.G
            self.Ct[0:N_DIST] = D
        try:
            x, _, _, iters, _, _ = self.quadprog.solve_qp(G, a, self.Ct.T, self.b, self.meq)
        except ValueError as err:
            text = str(err)
            status = "primal_infeasible" if "inconsistent" in text else _status_name(text)
            return False, np.zeros(N_VAR), status, 0, math.nan
        return True, x, "solved", int(iters[0]), math.nan


class _QpsolversBackend(_Backend):
    """Any qpsolvers backend, by name; dense matrices built per call, previous solution as initvals."""

    def __init__(self, soft, regularization, weight, name: str) -> None:
        super().__init__(soft, regularization, weight)
        import qpsolvers

        self.qpsolvers = qpsolvers
        self.name = name
        self.G = None
        self.h = np.zeros(N_FACES)
        self.lb = np.full(N_VAR, -np.inf)
        self.ub = np.full(N_VAR, np.inf)
        self.P0 = self.base_hessian()
        self.x_prev = None
        self.sparse = name in qpsolvers.sparse_solvers and name not in qpsolvers.dense_solvers
        import scipy.sparse as sp

        self.csc = sp.csc_matrix
        # qpsolvers passes the solver's defaults; OSQP's (1e-3) are too loose for a 1e-4 N comparison
        self.kwargs = dict(eps_abs=1e-7, eps_rel=1e-7, polish=True) if name == "osqp" else {}

    def setup(self, mu_s, u_min, u_max, D) -> None:
        super().setup(mu_s, u_min, u_max, D)
        self.G = -face_rows(mu_s)
        self.lb[[2, 5]] = u_min
        self.ub[[2, 5]] = u_max

    def reset_warm_start(self) -> None:
        self.x_prev = None

    def solve(self, D, F):
        q = -np.concatenate((F, F))
        P = self.P0 + self.weight * (D.T @ D) if self.soft else self.P0
        G, A = self.G, (None if self.soft else D.copy())
        if self.sparse:  # hand sparse backends CSC matrices (else qpsolvers converts and warns)
            P, G = self.csc(P), self.csc(G)
            A = None if A is None else self.csc(A)
        b = None if A is None else np.zeros(N_DIST)
        problem = self.qpsolvers.Problem(P, q, G, self.h, A, b, self.lb, self.ub)
        try:
            sol = self.qpsolvers.solve_problem(problem, solver=self.name, initvals=self.x_prev, **self.kwargs)
        except Exception as err:  # a backend's own error type: reported, never raised in the loop
            return False, np.zeros(N_VAR), _status_name(type(err).__name__), 0, math.nan
        info = (getattr(sol, "extras", None) or {}).get("info")
        if info is not None:  # qpsolvers' OSQP: its Ctrl-C handler turns an interrupt into a status
            raise_if_interrupted(getattr(info, "status", ""))
        if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
            return False, np.zeros(N_VAR), "not_found", 0, math.nan
        self.x_prev = sol.x
        return True, sol.x, "solved", 0, math.nan


# --------------------------------------------------------------------------- compiled dual active set
#
# The hard-distribution QP has only 3 degrees of freedom: D u = 0 <=> u = M F with M the TIP force
# split (6, 3) and F = u_1 + u_2 the net force. In F the problem is
#     minimise 1/2 F' H F - F_des' F,  H = I + eps M'M      subject to  n_i' F >= b_i,  i = 0..11
# (8 pyramid faces, 2 rows u_iz >= u_min, 2 rows -u_iz >= -u_max), the same minimiser as the 6-variable
# problem. ``_gi_kernel`` builds the rows and calls the Goldfarb-Idnani dual active-set method of
# governors.active_set (the method quadprog implements; here a single block of 12 rows on 3 variables),
# all in one numba call.

GI_MAX_ITER = 50
GI_TOL_N = 1e-10  # constraint violation below which a row counts as satisfied [N]
GI_SINGULAR = 3  # beside the codes of governors.active_set
_GI_STATUS = {GI_OK: "solved", GI_MAX_ITER_REACHED: "maximum_iterations_reached", GI_INFEASIBLE: "primal_infeasible",
              GI_SINGULAR: "singular_support"}


def _gi_kernel(x_p, x_r, K, feet, mass, mu_s, u_min, u_max, eps, out):  # pragma: no cover - compiled
    """Solve the hard-distribution QP; ``out[0:6]`` = u, ``out[6:9]`` = F, ``out[9]`` = iterations,
    ``out[10:13]`` = a.

    Returns a status code (``GI_OK``, ``GI_MAX_ITER_REACHED``, ``GI_INFEASIBLE``, ``GI_SINGULAR``).
    """
    dx = feet[0, 0] - feet[1, 0]
    dy = feet[0, 1] - feet[1, 1]
    L = math.sqrt(dx * dx + dy * dy)
    if not L > MIN_SUPPORT_LENGTH_M:
        return GI_SINGULAR
    sx = dx / L
    sy = dy / L
    ex = -sy
    ey = sx
    d1 = sx * (feet[0, 0] - x_p[0]) + sy * (feet[0, 1] - x_p[1])
    M = np.empty((6, 3))
    for i in range(2):
        w = (L - d1) / L if i == 0 else d1 / L
        r = 3 * i
        M[r, 0] = 0.5 * sx * sx + w * ex * ex
        M[r, 1] = 0.5 * sx * sy + w * ex * ey
        M[r, 2] = 0.0
        M[r + 1, 0] = M[r, 1]
        M[r + 1, 1] = 0.5 * sy * sy + w * ey * ey
        M[r + 1, 2] = 0.0
        M[r + 2, 0] = 0.0
        M[r + 2, 1] = 0.0
        M[r + 2, 2] = w
    # linear term f = -F_des, F_des = m (K (x_r - x_p) - g) the desired net force
    f = np.empty(3)
    for i in range(3):
        acc = 0.0
        for j in range(6):
            acc += K[i, j] * (x_r[j] - x_p[j])
        f[i] = -(mass * acc)
    f[2] -= mass * 9.81
    # H = I + eps M'M and its inverse (3 x 3, by cofactors)
    H = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(6):
                acc += M[k, i] * M[k, j]
            H[i, j] = eps * acc + (1.0 if i == j else 0.0)
    Hi = np.empty((3, 3))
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
    # rows n_i' F - b_i >= 0, as one block J[0] F + d[0] >= 0 (d = -b): the pyramid faces and
    # normal-force bounds of u_i = M_i F
    J = np.empty((1, 12, 3))
    d = np.zeros((1, 12))
    for i in range(2):
        r = 3 * i
        for j in range(3):
            mz = mu_s * M[r + 2, j]
            J[0, 4 * i + 0, j] = mz - M[r, j]
            J[0, 4 * i + 1, j] = mz + M[r, j]
            J[0, 4 * i + 2, j] = mz - M[r + 1, j]
            J[0, 4 * i + 3, j] = mz + M[r + 1, j]
            J[0, 8 + i, j] = M[r + 2, j]
            J[0, 10 + i, j] = -M[r + 2, j]
        d[0, 8 + i] = -u_min
        d[0, 10 + i] = u_max
    # min 1/2 F'HF + f'F subject to the rows
    x = np.empty(3)
    status, iters = dual_active_set_core(Hi, f, J, d, x, GI_TOL_N, GI_MAX_ITER)
    for i in range(6):
        out[i] = M[i, 0] * x[0] + M[i, 1] * x[1] + M[i, 2] * x[2]
    out[6] = x[0]
    out[7] = x[1]
    out[8] = x[2]
    out[9] = iters
    out[10] = x[0] / mass
    out[11] = x[1] / mass
    out[12] = x[2] / mass - 9.81  # a = F/m + g
    return status


try:
    import numba as _nb

    gi_solve = _nb.njit(cache=True, nogil=True)(_gi_kernel)
except ImportError:  # pragma: no cover
    gi_solve = None


# --------------------------------------------------------------------------- the enforcer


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
        If a numeric option is out of range.
    """

    name = "qp"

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
        soft, reg, w = soft_distribution, self.regularization, self.distribution_weight
        self._out = np.zeros(13)
        self._kernel = None
        if solver == "gi_numba":
            if soft_distribution:
                raise InputError("QpEnforcer.soft_distribution", soft_distribution,
                                 "False with solver 'gi_numba' (it solves the 3-variable hard-row problem)")
            self._kernel = gi_solve
            self._backend = _Backend(soft, reg, w)  # holds mu_s, u_min for the reset check
        elif solver == "osqp":
            self._backend: _Backend = _OsqpBackend(soft, reg, w, eps_abs, eps_rel, int(max_iter), polish)
        elif solver == "daqp_direct":
            self._backend = _DaqpBackend(soft, reg, w)
        elif solver == "quadprog_direct":
            self._backend = _QuadprogBackend(soft, reg, w)
        else:
            name = solver[len(_QPSOLVERS_PREFIX) :] if solver.startswith(_QPSOLVERS_PREFIX) else solver
            self._backend = _QpsolversBackend(soft, reg, w, name)
        self._D = np.zeros((N_DIST, N_VAR))
        self._F = np.zeros(3)
        self._last_a: np.ndarray | None = None
        self._bounds_status = ""
        self._ready = False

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
        D = np.zeros((N_DIST, N_VAR))
        if not distribution_rows(obs.x_p[0:3], obs.stance_feet, D):
            D[0, 0], D[0, 3] = 1.0, -1.0  # placeholder values; the pattern is what setup needs
            D[1, 2], D[1, 5] = 0.5, -0.5
            D[2, 1], D[2, 4] = 0.5, -0.5
        # OSQP refuses l > u at setup: an empty u_z range is reported as infeasible by the enforcer
        self._bounds_status = (
            f"primal_infeasible: u_min = {u_min} N > u_max = {self.u_max} N" if u_min > self.u_max else ""
        )
        self._backend.setup(mu_s, u_min, max(self.u_max, u_min), D)
        self._backend.reset_warm_start()
        if self._kernel is not None:  # compile now, not in the first timed call
            self._kernel(np.zeros(6), np.zeros(6), np.zeros((3, 6)), np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]]),
                         1.0, 0.5, 0.0, 100.0, self.regularization, self._out)
        self._last_a = None
        self._ready = True

    def command(self, obs: Observation) -> Command:
        """Solve the QP for this step; on failure fall back (see the module docstring).

        The observation is validated first (:mod:`governors.validate`): wrong shapes or types, NaN/inf,
        ``mass``/``mu_s`` <= 0 or ``u_min`` < 0 give a flagged fallback, never a solver call.
        """
        if validate.fast_code(obs, 1.0) != validate.OK:
            detail = validate.problem(obs, dt=False) or f"{validate.INVALID_STATUS}: argument types"
            return self._fallback(obs, detail, 0, math.nan, valid=False)
        if not self._ready or obs.mu_s != self._backend.mu_s or obs.u_min != self._backend.u_min:
            self.reset(obs)  # first call without reset, or the friction model changed
        if self._bounds_status:
            return self._fallback(obs, self._bounds_status, 0, math.nan)
        if self._kernel is not None:
            return self._command_compiled(obs)
        x_p = obs.x_p
        e = obs.x_r - x_p
        mass = obs.mass
        F = self._F
        np.dot(obs.K, e, out=F)
        F -= GRAVITY_MPS2
        F *= mass
        if not distribution_rows(x_p, obs.stance_feet, self._D):
            return self._fallback(obs, "singular_support", 0, math.nan)
        if not math.isfinite(F[0] + F[1] + F[2] + self._D[1, 2] + self._D[0, 0] + self._D[0, 1]):
            # never hand NaN/inf to a solver (OSQP's factorisation would be left broken)
            return self._fallback(obs, "non_finite_input", 0, math.nan)
        ok, u, status, iters, t_us = self._backend.solve(self._D, F)
        if not ok or not math.isfinite(u[0] + u[1] + u[2] + u[3] + u[4] + u[5]):
            return self._fallback(obs, status if not ok else "non_finite_solution", iters, t_us)
        a = (u[0:3] + u[3:6]) / mass + GRAVITY_MPS2
        if not math.isfinite(a[0] + a[1] + a[2]):
            return self._fallback(obs, "non_finite_solution", iters, t_us)
        self._last_a = a
        return Command(a=a, grf=u.reshape(2, 3).copy(), status=status, iterations=iters, solver_time_us=t_us)

    # ------------------------------------------------------------------ helpers

    def _command_compiled(self, obs: Observation) -> Command:
        """``gi_numba``: rows, QP and force split in one compiled call."""
        out = self._out
        code = self._kernel(obs.x_p, obs.x_r, obs.K, obs.stance_feet, obs.mass, obs.mu_s, obs.u_min, self.u_max,
                            self.regularization, out)
        iters = int(out[9])
        if code != GI_OK:
            return self._fallback(obs, _GI_STATUS.get(code, f"code_{code}"), iters, math.nan)
        if not math.isfinite(out[10] + out[11] + out[12] + out[0] + out[3]):  # NaN input runs through as NaN
            return self._fallback(obs, "non_finite_input", iters, math.nan)
        a = out[10:13].copy()
        self._last_a = a
        return Command(a=a, grf=out[0:6].reshape(2, 3).copy(), status="solved", iterations=iters)

    def _fallback(self, obs: Observation, status: str, iters: int, t_us: float, valid: bool = True) -> Command:
        """Last good command, else the unconstrained PD (only from a valid observation), else zero."""
        if self._last_a is not None:
            return Command(a=self._last_a.copy(), status=f"{status}; fallback: last good command",
                           iterations=iters, solver_time_us=t_us, fallback=True)
        if valid:
            a = obs.K @ (obs.x_r - obs.x_p)
            if np.isfinite(a).all():
                return Command(a=a, status=f"{status}; fallback: unconstrained PD", iterations=iters,
                               solver_time_us=t_us, fallback=True)
        return Command(a=np.zeros(3), status=f"{status}; fallback: zero acceleration", iterations=iters,
                       solver_time_us=t_us, fallback=True)
