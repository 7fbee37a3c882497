"""The MPC through CasADi: a ``qpsol`` plugin (or ``ipopt`` through ``nlpsol``), built once per ``K``.

Per call only the parameter vector (``x_p``, the reference, the stage rows) and the bounds are
written into preallocated arrays, the previous plan (shifted to the current time) is the
primal/dual warm start, and CasADi evaluates through ``Function.buffer()`` on those arrays
(``call_mode="buffer"``, the default) or by the ordinary positional call (``"positional"``).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import sys

import casadi as ca
import numpy as np

from plant.exceptions import InputError

from ... import fallback
from ...base import Observation, raise_if_interrupted
from ...solution import Solution
from ...tip import N_ROWS
from ..problem import MpcModel
from ..stages import all_finite
from .base import MpcBackend

QP_PLUGINS = ("osqp", "qpoases", "daqp", "proxqp", "highs")
"""CasADi conic plugins offered (those that load here).

Left out after trying them here: ``hpipm`` (needs the staged OCP structure, refuses this
condensed QP at construction) and ``qrqp`` (hits its 1000-iteration limit on most calls).
"""
NLP_PLUGINS = ("ipopt",)
"""CasADi NLP plugins offered (through ``nlpsol``)."""

PLUGIN_OPTIONS: dict[str, dict] = {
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
"""The options each plugin is built with (``solver_options`` are merged over them)."""

CALL_MODES = ("buffer", "positional")


def plugin_names() -> list[str]:
    """The CasADi plugins of :data:`QP_PLUGINS` and :data:`NLP_PLUGINS` that load here."""
    return [n for n in QP_PLUGINS if ca.has_conic(n)] + [n for n in NLP_PLUGINS if ca.has_nlpsol(n)]


class CasadiBackend(MpcBackend):
    """One CasADi plugin on the condensed MPC.

    Parameters
    ----------
    horizon : int
        Stages ``N``.
    solver : str
        The plugin (one of :func:`plugin_names`).
    solver_options : dict
        Extra options merged into the plugin's (checked now by building a one-variable problem).
    call_mode : str
        ``"buffer"`` or ``"positional"`` (:data:`CALL_MODES`).

    Raises
    ------
    InputError
        If the plugin refuses ``solver_options``.
    """

    def __init__(self, horizon: int, solver: str, solver_options: dict, call_mode: str) -> None:
        super().__init__(horizon)
        self.name = self.solver = solver
        self.solver_options = dict(solver_options)
        self.call_mode = call_mode
        if self.solver_options:
            self._check_solver_options()
        self._allocate(N_ROWS)
        self._fn = None
        self._eval = None
        self._stats = None

    def _allocate(self, n_rows: int) -> None:
        """The solver's input and output arrays for ``n_rows`` rows per stage."""
        N = self.horizon
        self.n_rows = n_rows
        # solver inputs (x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0) and outputs (x, f, g, lam_x, lam_g, lam_p)
        self._w0 = np.zeros(3 * N)
        self._param = np.zeros(18 + 3 * n_rows * N)
        self._lbg = np.zeros(n_rows * N)
        self._ubg = np.full(n_rows * N, np.inf)
        self._lam_g0 = np.zeros(n_rows * N)
        self._inputs = (self._w0, self._param, np.full(3 * N, -np.inf), np.full(3 * N, np.inf), self._lbg,
                        self._ubg, np.zeros(3 * N), self._lam_g0)
        self._w = np.zeros(3 * N)
        self._lam_g = np.zeros(n_rows * N)
        self._outputs = (self._w, np.zeros(1), np.zeros(n_rows * N), np.zeros(3 * N), self._lam_g,
                         np.zeros(self._param.size))

    def _options(self) -> dict:
        options = _merge(PLUGIN_OPTIONS.get(self.solver, {}), self.solver_options)
        options.setdefault("error_on_fail", False)
        return options

    def _check_solver_options(self) -> None:
        """Refuse ``solver_options`` the plugin does not accept now, not inside the first solve of a run:
        CasADi checks them when a solver is built, so build one on a one-variable problem (a few ms)."""
        x = ca.SX.sym("x", 1)
        build = ca.nlpsol if self.solver in NLP_PLUGINS else ca.qpsol
        try:
            with _quiet_stdout(True):
                build("options_check", self.solver, {"x": x, "f": x * x, "g": x}, self._options())
        except Exception as err:  # noqa: BLE001 - CasADi's RuntimeError: unknown option, type mismatch, ...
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

    def build(self, model: MpcModel) -> None:
        """Build the plugin's solver on the symbolic condensed problem (CasADi SX), then call it once."""
        N, dt = self.horizon, model.stage_dt_s
        self._allocate(model.n_rows)
        n_rows = model.n_rows
        w = ca.SX.sym("a", 3 * N)
        prm = ca.SX.sym("p", self._param.size)
        x = prm[0:6]
        x_r, x_r_rate = prm[6:12], prm[12:18]
        J = prm[18:]
        A, B = ca.DM(model.A_d), ca.DM(model.B_d)
        Qs, Rs, Ps = ca.DM(model.Q), ca.DM(model.R), ca.DM(model.P)
        cost = 0
        g = []
        for k in range(N):
            a_k = w[3 * k : 3 * k + 3]
            J_k = ca.reshape(J[3 * n_rows * k : 3 * n_rows * (k + 1)], 3, n_rows).T  # row-major (R, 3)
            g.append(ca.mtimes(J_k, a_k))
            cost += ca.bilin(Rs, a_k, a_k)
            x = ca.mtimes(A, x) + ca.mtimes(B, a_k)
            e = x - (x_r + (k + 1) * dt * x_r_rate)
            cost += ca.bilin(Ps if k == N - 1 else Qs, e, e)
        problem = {"x": w, "p": prm, "f": 0.5 * cost, "g": ca.vertcat(*g)}
        options = self._options()
        options.setdefault("record_time", True)
        build = ca.nlpsol if self.solver in NLP_PLUGINS else ca.qpsol
        with _quiet_stdout(self.solver == "qpoases"):  # qpOASES prints its licence banner on construction
            self._fn = build("mpc", self.solver, problem, options)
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

    def solve(self, obs: Observation, J: np.ndarray, d: np.ndarray, plan: np.ndarray | None,
              plan_duals: np.ndarray, shift: int) -> Solution:
        prm = self._param
        prm[0:6] = obs.x_p
        prm[6:12] = obs.x_r
        prm[12:18] = obs.x_r_rate
        prm[18:] = J.reshape(-1)
        np.negative(d.reshape(-1), out=self._lbg)
        if not all_finite(prm, self._lbg):  # CasADi would refuse it (and print every input)
            return Solution(False, None, fallback.NON_FINITE_INPUT)
        self._warm_start(plan, plan_duals, shift)
        try:
            self._call()
        except RuntimeError as err:  # CasADi refuses ill-posed data (e.g. NaN rows): report, never raise
            raise_if_interrupted(err)  # ... but a Ctrl-C it caught stops the run (CasADi's own check says so,
            with contextlib.suppress(Exception):  # OSQP's handler only leaves "interrupted" in the stats)
                status = self._stats().get("return_status", "")
                raise_if_interrupted(status)
            return Solution(False, None, "casadi_error: " + str(err).strip().splitlines()[-1][:120])
        stats = self._stats()
        w = self._w
        iters = int(stats.get("iter_count", 0) or 0)
        t_s = float(stats.get("t_wall_solver", stats.get("t_wall_total", math.nan)))
        t_us = 1e6 * t_s if t_s > 0.0 else math.nan  # some plugins (osqp) leave it at 0
        status = stats.get("return_status", "unknown")
        if isinstance(status, (int, np.integer)) and not isinstance(status, bool):  # daqp reports its exit flag
            status = fallback.daqp_status(status)
        status = str(status)
        raise_if_interrupted(status)  # the plugin's own Ctrl-C handler (OSQP) ended the solve
        if not stats.get("success", False) or not np.all(np.isfinite(w)):
            return Solution(False, None, fallback.status_name(status), iters, t_us)
        return Solution(True, w, "ok", iters, t_us, duals=self._lam_g)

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

    def _warm_start(self, plan: np.ndarray | None, plan_duals: np.ndarray, shift: int) -> None:
        """Write the previous plan (primal and row multipliers), shifted by ``shift`` stages, as the warm start."""
        w0 = self._w0.reshape(self.horizon, 3)
        lam0 = self._lam_g0.reshape(self.horizon, self.n_rows)
        if plan is None:
            w0[:] = 0.0
            lam0[:] = 0.0
            return
        lam = plan_duals.reshape(self.horizon, self.n_rows)
        n = self.horizon - shift
        w0[:n] = plan[shift:]
        w0[n:] = plan[-1]
        lam0[:n] = lam[shift:]
        lam0[n:] = 0.0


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


def _merge(base: dict, extra: dict) -> dict:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out
