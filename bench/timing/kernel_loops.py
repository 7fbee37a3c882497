"""The compiled enforcer steps, each timed call by call inside one compiled loop (no Python per step).

The layer below :mod:`bench.timing.replay`: the same observations, but each enforcer's step is its compiled
kernel called from a compiled loop, so that neither the Python call nor the ``Command`` object is
billed. One loop per kernel, each reading the clock before and after every step:

==================  ===============================================================  =====================
label (enforcer)    kernel                                                           per-step count kept
==================  ===============================================================  =====================
``none``            :func:`governors.none_fast.pass_through_command`                  --
``erg``             :func:`governors.erg_fast.erg_command` (recover flag off)         --
``erg_recover``     :func:`governors.erg_fast.erg_command` (recover flag on)          recovery passes
``erg_dsm``         :func:`governors.dsm.step_fast.dsm_command` (its ``dsm`` mode)     margin refinements
``erg_cbf``         :func:`governors.dsm.step_fast.dsm_command` (CBF mode)             margin refinements
``qp:gi_numba``     :func:`governors.qp.step_fast.gi_qp_step`                         active-set steps
``mpc:gi_numba``    :func:`governors.mpc.step_fast.gi_mpc_step`                       active-set steps
==================  ===============================================================  =====================

The clock is ``clock_gettime(CLOCK_MONOTONIC)`` called from the compiled code (:func:`clock_ns`: the
clock of :func:`time.perf_counter_ns` on Linux, 1 ns resolution, about 18 ns a read here); the
pass-through's time is the floor every other kernel's time contains (loop, two clock reads, reading
the observation). Each kernel keeps its state as its enforcer does (the ERG's ``x_w``), is reset to
what its enforcer's ``reset`` gives, and is held equal to its enforcer's ``command`` by the tests.

Observations without the force bound (``force_max_N = inf``, the paper's rows) are timed by the kernels above,
unchanged. A sequence with the bound (a finite ``force_max_N`` on every observation, ``[model] constraints`` with
``"force_bound"``: ``2 (F + 2)`` rows, faces + unilateral + bound per foot) is timed by the bound kernels instead:
the ERG and ``erg_recover`` through :func:`governors.erg_fast.erg_command_bound` (inlined), the QP through
:func:`gi_qp_assemble_bound` / :func:`gi_qp_solve_bound` (the pieces of :func:`governors.qp.gi_solve` with
``hips`` and ``f_max``), the MPC through :func:`gi_mpc_assemble_bound` (the stage rows of
:func:`governors.mpc.stages.stage_rows_bound_fast`, the hips moved with the predicted CoM) and
:func:`governors.mpc.step_fast.gi_mpc_solve`; each held equal to its enforcer's ``command`` by the tests
(tests/bench/timing/test_kernel_bound.py). ``erg_dsm`` and ``erg_cbf`` have no bound kernel: they refuse the
bound at ``reset`` (docs/erg_family.md), so :func:`kernel_for` leaves them out of such a sequence (None) and the
Python-call layer records their ``reset``'s reason. Their "margin refinements" are the step sizes the
discrete-time safeguard rejected plus the recovery's bisections (:func:`governors.dsm.step_fast.iterations_of`).

The QP and MPC kernels also have a split loop (:meth:`Kernel.run_split`): a third clock read between
the problem's assembly and the solver, for the build-versus-solve split.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numba as nb
import numpy as np

from bench.loop.episode_fast import _clock_gettime_ns  # the one clock intrinsic (compiled code)
from governors import erg_fast, tip
from governors.active_set import GI_MAX_ITER_REACHED, GI_OK, dual_active_set_core
from governors.base import Observation
from governors.dsm import step_fast as dsm_fast
from governors.erg_constants import ERG_OUT, ERG_WORK
from governors.mpc.problem import MpcModel, condensed_problem
from governors.mpc.step_fast import _all_finite, _geometry, _gradient, gi_mpc_assemble, gi_mpc_solve, gi_mpc_step
from governors.none_fast import pass_through_command
from governors.qp.backends.gi_numba import GI_MAX_ITER, GI_TOL_N, OUT_A, gi_assemble_into, gi_outputs_into
from governors.qp.backends.gi_numba import OUT_ITER as QP_OUT_ITER
from governors.qp.step_fast import gi_qp_assemble, gi_qp_solve, gi_qp_step, new_scratch
from governors.step_codes import (
    STEP_INFEASIBLE,
    STEP_INVALID_INPUT,
    STEP_MAX_ITER,
    STEP_NON_FINITE_INPUT,
    STEP_NON_FINITE_SOLUTION,
    STEP_OK,
    STEP_SINGULAR_SUPPORT,
)
from governors.tip_fast import acceleration_rows_bound_into, bound_ok, faces_ok
from governors.validate import INVALID as _VALID_INVALID
from governors.validate import OK as _VALID_OK
from governors.validate import obs_code
from plant.exceptions import InputError

__all__ = ["ObservationArrays", "pack_observations", "clock_ns", "Kernel", "kernel_for", "KERNEL_LABELS"]

_ERG_RECOVER_PASSES = ERG_OUT.offset("recover_passes")
"""Where the ERG kernel's ``out`` holds the recovery's pass count (an int the compiled loop freezes)."""
_DSM_ITERATIONS = dsm_fast.DSM_OUT.offset("iterations")
"""Where the DSM kernel's ``out`` holds the step's margin refinements (rejected step sizes plus bisections)."""
_jit = nb.njit(cache=True, nogil=True, boundscheck=False)


@_jit
def clock_ns():  # pragma: no cover - compiled
    """The monotonic clock [ns], read from compiled code (callable from Python too, for the tests)."""
    return _clock_gettime_ns()


# ------------------------------------------------------------------------------------ observations


@dataclass(frozen=True)
class ObservationArrays:
    """A sequence of observations as C-contiguous float64 arrays, one row per observation.

    The schedule is padded to the longest one (``schedule_times_s`` (n, P), ``schedule_feet`` (n, P, 2, 3));
    ``n_phases`` (n,) holds each observation's own length, and the kernels read only that many.
    ``friction_faces`` (F, 3) is the pyramid, the same for every observation of the sequence.
    """

    time_s: np.ndarray
    x_p: np.ndarray
    x_r: np.ndarray
    x_r_rate: np.ndarray
    stance_feet: np.ndarray
    K: np.ndarray
    mass: np.ndarray
    mu_s: np.ndarray
    u_min: np.ndarray
    dt: np.ndarray
    schedule_times_s: np.ndarray
    schedule_feet: np.ndarray
    n_phases: np.ndarray
    friction_faces: np.ndarray = None  # (F, 3), the run's pyramid (one for the whole sequence)
    stance_hips: np.ndarray = None  # (n, 2, 3), the stance legs' hips [m] (NaN where not given)
    force_max_N: np.ndarray = None  # (n,), the force bound [N] (inf: off); finite on all or none

    @property
    def n(self) -> int:
        """Number of observations."""
        return int(self.time_s.shape[0])

    @property
    def bound(self) -> bool:
        """True if the sequence has the force-bound rows (a finite ``force_max_N``): the bound kernels time it."""
        return self.force_max_N is not None and bool(np.isfinite(self.force_max_N).all())

    @property
    def n_bound(self) -> int:
        """Force-bound rows per foot (0 or 1)."""
        return 1 if self.bound else 0


def pack_observations(observations: Sequence[Observation]) -> ObservationArrays:
    """Stack ``observations`` into :class:`ObservationArrays`.

    Raises
    ------
    InputError
        If the sequence is empty or an observation has the wrong shapes (the kernels read unchecked
        beyond the per-step checks their enforcers make).
    """
    obs = list(observations)
    if not obs:
        raise InputError("observations", "[]", "a non-empty sequence of Observation")
    n = len(obs)
    phases = np.array([np.shape(o.schedule_times_s)[0] if np.ndim(o.schedule_times_s) == 1 else -1 for o in obs])
    if phases.min() < 0:
        raise InputError("Observation.schedule_times_s", "not 1-D", "a 1-D array of phase end times [s]")
    faces = np.ascontiguousarray(obs[0].friction_faces, dtype=np.float64)
    if any(o.friction_faces is not obs[0].friction_faces and not np.array_equal(o.friction_faces, faces) for o in obs):
        raise InputError("Observation.friction_faces", "differs within the sequence",
                         "one pyramid for the whole sequence")
    width = max(int(phases.max()), 1)
    times = np.zeros((n, width))
    feet = np.zeros((n, width, 2, 3))
    try:
        for i, o in enumerate(obs):
            k = int(phases[i])
            if k:
                times[i, :k] = o.schedule_times_s
                feet[i, :k] = o.schedule_feet
        arrays = ObservationArrays(
            time_s=np.array([o.time_s for o in obs], dtype=np.float64),
            x_p=np.ascontiguousarray([o.x_p for o in obs], dtype=np.float64).reshape(n, 6),
            x_r=np.ascontiguousarray([o.x_r for o in obs], dtype=np.float64).reshape(n, 6),
            x_r_rate=np.ascontiguousarray([o.x_r_rate for o in obs], dtype=np.float64).reshape(n, 6),
            stance_feet=np.ascontiguousarray([o.stance_feet for o in obs], dtype=np.float64).reshape(n, 2, 3),
            K=np.ascontiguousarray([o.K for o in obs], dtype=np.float64).reshape(n, 3, 6),
            mass=np.array([o.mass for o in obs], dtype=np.float64),
            mu_s=np.array([o.mu_s for o in obs], dtype=np.float64),
            u_min=np.array([o.u_min for o in obs], dtype=np.float64),
            dt=np.array([o.dt for o in obs], dtype=np.float64),
            schedule_times_s=times,
            schedule_feet=feet,
            n_phases=phases.astype(np.int64),
            friction_faces=faces,
            stance_hips=np.ascontiguousarray([np.asarray(o.stance_hips, dtype=np.float64).reshape(2, 3) for o in obs],
                                             dtype=np.float64).reshape(n, 2, 3),
            force_max_N=np.array([float(o.force_max_N) for o in obs], dtype=np.float64),
        )
    except ValueError as err:
        raise InputError("observations", str(err)[:80],
                         "observations of the shapes of governors.base.Observation") from None
    finite = np.isfinite(arrays.force_max_N)
    if finite.any() and not finite.all():
        raise InputError("Observation.force_max_N", "finite on some observations only",
                         "the force bound on every observation of the sequence or on none")
    return arrays


# ------------------------------------------------------------------------------------ compiled loops
# Each loop runs observations start..stop-1 and writes, at k = k0 + (i - start): the step's time
# ns[k] [ns], its return code code[k] and its count (recovery passes or active-set steps) count[k].


@_jit
def _loop_none(x_p, x_r, K, a, start, stop, ns, code, count, k0):  # pragma: no cover - compiled
    for i in range(start, stop):
        t0 = _clock_gettime_ns()
        c = pass_through_command(x_p[i], x_r[i], K[i], a)
        t1 = _clock_gettime_ns()
        k = k0 + i - start
        ns[k] = t1 - t0
        code[k] = c
        count[k] = 0


@_jit
def _loop_erg(x_p, x_r, feet, K, faces, mass, mu_s, u_min, dt, work, out, grf, start, stop, ns, code, count,
              k0):  # pragma: no cover - compiled
    passes = _ERG_RECOVER_PASSES
    for i in range(start, stop):
        t0 = _clock_gettime_ns()
        c = erg_fast.erg_command_inline(x_p[i], x_r[i], feet[i], K[i], faces, work, out, grf, mass[i], mu_s[i],
                                        u_min[i], dt[i])
        t1 = _clock_gettime_ns()
        k = k0 + i - start
        ns[k] = t1 - t0
        code[k] = c
        count[k] = int(out[passes])


@_jit
def _loop_dsm(time_s, x_p, x_r, feet, K, faces, mass, mu_s, u_min, dt, sched_t, sched_f, n_ph, work, out, grf, start,
              stop, ns, code, count, k0):  # pragma: no cover - compiled
    refinements = _DSM_ITERATIONS
    for i in range(start, stop):
        m = n_ph[i]
        t0 = _clock_gettime_ns()
        c = dsm_fast.dsm_command_inline(x_p[i], x_r[i], feet[i], K[i], faces, sched_t[i, 0:m], sched_f[i, 0:m],
                                        time_s[i], work, out, grf, mass[i], mu_s[i], u_min[i], dt[i])
        t1 = _clock_gettime_ns()
        k = k0 + i - start
        ns[k] = t1 - t0
        code[k] = c
        count[k] = int(out[refinements])


@_jit
def _loop_qp(x_p, x_r, feet, K, faces, mass, mu_s, u_min, u_max, eps, M, f, H, Hi, J, d, x, out, start, stop, ns,
             code, count, k0):  # pragma: no cover - compiled
    for i in range(start, stop):
        t0 = _clock_gettime_ns()
        c = gi_qp_step(x_p[i], x_r[i], feet[i], K[i], faces, mass[i], mu_s[i], u_min[i], u_max, eps, M, f, H, Hi, J, d,
                       x, out)
        t1 = _clock_gettime_ns()
        k = k0 + i - start
        ns[k] = t1 - t0
        code[k] = c
        count[k] = int(out[QP_OUT_ITER])


@_jit
def _split_qp(x_p, x_r, feet, K, faces, mass, mu_s, u_min, u_max, eps, M, f, H, Hi, J, d, x, out, start, stop,
              ns_build, ns_solve, k0):  # pragma: no cover - compiled
    for i in range(start, stop):
        t0 = _clock_gettime_ns()
        c = gi_qp_assemble(x_p[i], x_r[i], feet[i], K[i], faces, mass[i], mu_s[i], u_min[i], u_max, eps, M, f, H, Hi,
                           J, d)
        t1 = _clock_gettime_ns()
        if c == STEP_OK:
            gi_qp_solve(faces, M, f, Hi, J, d, x, mass[i], out)
        t2 = _clock_gettime_ns()
        k = k0 + i - start
        ns_build[k] = t1 - t0
        ns_solve[k] = t2 - t1


@_jit
def _loop_mpc(time_s, x_p, x_r, x_r_rate, feet, K, faces, mass, mu_s, u_min, dt, sched_t, sched_f, n_ph, stage_dt_s,
              Hi, F0,
              F1, F2, p_pred, feet_pred, M, J, d, f, w, iters, a, grf, start, stop, ns, code, count,
              k0):  # pragma: no cover - compiled
    for i in range(start, stop):
        m = n_ph[i]
        t0 = _clock_gettime_ns()
        c = gi_mpc_step(x_p[i], x_r[i], x_r_rate[i], time_s[i], feet[i], sched_t[i, 0:m], sched_f[i, 0:m], K[i], faces,
                        mass[i], mu_s[i], u_min[i], dt[i], stage_dt_s, Hi, F0, F1, F2, p_pred, feet_pred, M, J, d, f,
                        w, iters, a, grf)
        t1 = _clock_gettime_ns()
        k = k0 + i - start
        ns[k] = t1 - t0
        code[k] = c
        count[k] = iters[0]


@_jit
def _split_mpc(time_s, x_p, x_r, x_r_rate, feet, K, faces, mass, mu_s, u_min, dt, sched_t, sched_f, n_ph, stage_dt_s,
               Hi, F0,
               F1, F2, p_pred, feet_pred, M, J, d, f, w, iters, a, grf, start, stop, ns_build, ns_solve,
               k0):  # pragma: no cover - compiled
    for i in range(start, stop):
        m = n_ph[i]
        t0 = _clock_gettime_ns()
        c = gi_mpc_assemble(x_p[i], x_r[i], x_r_rate[i], time_s[i], feet[i], sched_t[i, 0:m], sched_f[i, 0:m], K[i],
                            faces, mass[i], mu_s[i], u_min[i], dt[i], stage_dt_s, F0, F1, F2, p_pred, feet_pred, M, J,
                            d, f)
        t1 = _clock_gettime_ns()
        if c == STEP_OK:
            gi_mpc_solve(Hi, f, J, d, w, iters, x_p[i], feet[i], mass[i], a, grf)
        t2 = _clock_gettime_ns()
        k = k0 + i - start
        ns_build[k] = t1 - t0
        ns_solve[k] = t2 - t1


# ------------------------------------------------------------------------------------ with the force bound
# The same steps with the force-bound rows (``hips`` (2, 3), ``f_max`` [N] finite): compiled only when a sequence
# with the bound is timed, so that the loops above keep their one compiled version each.

_erg_bound_inline = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")(
    erg_fast.erg_command_bound.py_func)
""":func:`governors.erg_fast.erg_command_bound` inlined into its loop (as ``erg_command_inline`` is)."""
_inline = nb.njit(cache=True, nogil=True, boundscheck=False, inline="always")
_LEVEL_FRAME = np.eye(3)


@_inline
def gi_qp_assemble_bound(x_p, x_r, feet, K, faces, mass, mu_s, u_min, u_max, eps, M, f, H, Hi, J, d, hips,
                         f_max):  # pragma: no cover - compiled
    """:func:`governors.qp.step_fast.gi_qp_assemble` with the force bound: ``2 F + 6`` rows (the ``u_max`` rows,
    then one bound row per foot, as :func:`governors.qp.gi_solve` builds them); the bound's inputs checked as the
    enforcer checks them (:func:`governors.tip_fast.bound_ok`)."""
    valid = obs_code(x_p, x_r, feet, K, mass, mu_s, u_min, 1.0)
    if valid == _VALID_OK and not (faces_ok(faces) and bound_ok(hips, f_max)):
        valid = _VALID_INVALID
    if valid != _VALID_OK:
        return STEP_INVALID_INPUT if valid == _VALID_INVALID else STEP_NON_FINITE_INPUT
    rows = 2 * faces.shape[0] + 6
    if not gi_assemble_into(x_p, x_r, K, feet, mass, mu_s, u_min, u_max, eps, faces, _LEVEL_FRAME, M, M, f, H, Hi,
                            J[:, 0:rows], d[:, 0:rows], hips, f_max):
        return STEP_SINGULAR_SUPPORT
    return STEP_OK


@_inline
def gi_qp_solve_bound(faces, M, f, Hi, J, d, x, mass, out):  # pragma: no cover - compiled
    """:func:`governors.qp.step_fast.gi_qp_solve` on the ``2 F + 6`` rows of :func:`gi_qp_assemble_bound`."""
    rows = 2 * faces.shape[0] + 6
    status, iters = dual_active_set_core(Hi, f, J[:, 0:rows], d[:, 0:rows], x, GI_TOL_N, GI_MAX_ITER)
    gi_outputs_into(M, x, iters, mass, out)
    if status != GI_OK:
        return STEP_MAX_ITER if status == GI_MAX_ITER_REACHED else STEP_INFEASIBLE
    if not math.isfinite(out[OUT_A] + out[OUT_A + 1] + out[OUT_A + 2] + out[0] + out[3]):
        return STEP_NON_FINITE_SOLUTION
    return STEP_OK


@_inline
def gi_mpc_assemble_bound(x_p, x_r, x_r_rate, time_s, stance_feet, schedule_times_s, schedule_feet, K, faces, mass,
                          mu_s, u_min, dt, stage_dt_s, F0, F1, F2, p_pred, feet_pred, M, J, d, f, hips, f_max,
                          stage_hips):  # pragma: no cover - compiled
    """:func:`governors.mpc.step_fast.gi_mpc_assemble` with the force bound: ``R = 2 (F + 2)`` rows per stage
    (``J`` (N, R, 3) exactly), stage ``k``'s hips ``hips + p_pred[k] - p_pred[0]`` (``stage_hips`` (2, 3) scratch),
    as :func:`governors.mpc.stages.stage_rows_bound_fast` builds them."""
    valid = obs_code(x_p, x_r, stance_feet, K, mass, mu_s, u_min, dt)
    if valid == _VALID_OK and not (faces_ok(faces) and bound_ok(hips, f_max)
                                   and J.shape[1] == 2 * (faces.shape[0] + 2)):
        valid = _VALID_INVALID
    if valid != _VALID_OK:
        return STEP_INVALID_INPUT if valid == _VALID_INVALID else STEP_NON_FINITE_INPUT
    if not (math.isfinite(time_s) and _all_finite(x_r_rate, schedule_times_s)
            and _all_finite(schedule_feet.reshape(-1), schedule_times_s)):
        return STEP_NON_FINITE_INPUT
    _geometry(x_p, time_s, stage_dt_s, schedule_times_s, schedule_feet, stance_feet, p_pred, feet_pred)
    for k in range(p_pred.shape[0]):
        for a in range(2):
            for i in range(3):
                stage_hips[a, i] = hips[a, i] + (p_pred[k, i] - p_pred[0, i])
        if not acceleration_rows_bound_into(p_pred[k], feet_pred[k], stage_hips, mass, mu_s, mu_s, u_min, f_max,
                                            faces, M, J[k], d[k], _LEVEL_FRAME):
            return STEP_SINGULAR_SUPPORT
    _gradient(F0, F1, F2, x_p, x_r, x_r_rate, f)
    if not _all_finite(f, d.reshape(-1)):
        return STEP_NON_FINITE_INPUT
    return STEP_OK


@_jit
def _loop_erg_bound(x_p, x_r, feet, K, faces, mass, mu_s, u_min, dt, hips, f_max, work, out, grf, start, stop, ns,
                    code, count, k0):  # pragma: no cover - compiled
    passes = _ERG_RECOVER_PASSES
    for i in range(start, stop):
        t0 = _clock_gettime_ns()
        c = _erg_bound_inline(x_p[i], x_r[i], feet[i], K[i], faces, work, out, grf, mass[i], mu_s[i], u_min[i], dt[i],
                              hips[i], f_max[i])
        t1 = _clock_gettime_ns()
        k = k0 + i - start
        ns[k] = t1 - t0
        code[k] = c
        count[k] = int(out[passes])


@_jit
def _loop_qp_bound(x_p, x_r, feet, K, faces, mass, mu_s, u_min, hips, f_max, u_max, eps, M, f, H, Hi, J, d, x, out,
                   start, stop, ns, code, count, k0):  # pragma: no cover - compiled
    for i in range(start, stop):
        t0 = _clock_gettime_ns()
        c = gi_qp_assemble_bound(x_p[i], x_r[i], feet[i], K[i], faces, mass[i], mu_s[i], u_min[i], u_max, eps, M, f, H,
                                 Hi, J, d, hips[i], f_max[i])
        if c == STEP_OK:
            c = gi_qp_solve_bound(faces, M, f, Hi, J, d, x, mass[i], out)
        t1 = _clock_gettime_ns()
        k = k0 + i - start
        ns[k] = t1 - t0
        code[k] = c
        count[k] = int(out[QP_OUT_ITER])


@_jit
def _split_qp_bound(x_p, x_r, feet, K, faces, mass, mu_s, u_min, hips, f_max, u_max, eps, M, f, H, Hi, J, d, x, out,
                    start, stop, ns_build, ns_solve, k0):  # pragma: no cover - compiled
    for i in range(start, stop):
        t0 = _clock_gettime_ns()
        c = gi_qp_assemble_bound(x_p[i], x_r[i], feet[i], K[i], faces, mass[i], mu_s[i], u_min[i], u_max, eps, M, f, H,
                                 Hi, J, d, hips[i], f_max[i])
        t1 = _clock_gettime_ns()
        if c == STEP_OK:
            gi_qp_solve_bound(faces, M, f, Hi, J, d, x, mass[i], out)
        t2 = _clock_gettime_ns()
        k = k0 + i - start
        ns_build[k] = t1 - t0
        ns_solve[k] = t2 - t1


@_jit
def _loop_mpc_bound(time_s, x_p, x_r, x_r_rate, feet, K, faces, mass, mu_s, u_min, dt, sched_t, sched_f, n_ph, hips,
                    f_max, stage_dt_s, Hi, F0, F1, F2, p_pred, feet_pred, M, J, d, f, w, iters, a, grf, stage_hips,
                    start, stop, ns, code, count, k0):  # pragma: no cover - compiled
    for i in range(start, stop):
        m = n_ph[i]
        t0 = _clock_gettime_ns()
        c = gi_mpc_assemble_bound(x_p[i], x_r[i], x_r_rate[i], time_s[i], feet[i], sched_t[i, 0:m], sched_f[i, 0:m],
                                  K[i], faces, mass[i], mu_s[i], u_min[i], dt[i], stage_dt_s, F0, F1, F2, p_pred,
                                  feet_pred, M, J, d, f, hips[i], f_max[i], stage_hips)
        if c == STEP_OK:
            c = gi_mpc_solve(Hi, f, J, d, w, iters, x_p[i], feet[i], mass[i], a, grf)
        t1 = _clock_gettime_ns()
        k = k0 + i - start
        ns[k] = t1 - t0
        code[k] = c
        count[k] = iters[0]


@_jit
def _split_mpc_bound(time_s, x_p, x_r, x_r_rate, feet, K, faces, mass, mu_s, u_min, dt, sched_t, sched_f, n_ph, hips,
                     f_max, stage_dt_s, Hi, F0, F1, F2, p_pred, feet_pred, M, J, d, f, w, iters, a, grf, stage_hips,
                     start, stop, ns_build, ns_solve, k0):  # pragma: no cover - compiled
    for i in range(start, stop):
        m = n_ph[i]
        t0 = _clock_gettime_ns()
        c = gi_mpc_assemble_bound(x_p[i], x_r[i], x_r_rate[i], time_s[i], feet[i], sched_t[i, 0:m], sched_f[i, 0:m],
                                  K[i], faces, mass[i], mu_s[i], u_min[i], dt[i], stage_dt_s, F0, F1, F2, p_pred,
                                  feet_pred, M, J, d, f, hips[i], f_max[i], stage_hips)
        t1 = _clock_gettime_ns()
        if c == STEP_OK:
            gi_mpc_solve(Hi, f, J, d, w, iters, x_p[i], feet[i], mass[i], a, grf)
        t2 = _clock_gettime_ns()
        k = k0 + i - start
        ns_build[k] = t1 - t0
        ns_solve[k] = t2 - t1


# ------------------------------------------------------------------------------------ kernels


class Kernel:
    """One enforcer's compiled step on one observation sequence.

    ``reset()`` puts the kernel's state where its enforcer's ``reset(obs[0])`` puts it;
    ``run(start, stop, ns, code, count, k0)`` times steps ``start..stop-1`` into the arrays at ``k0``;
    ``run_split`` (QP and MPC only) times assembly and solve apart. ``outputs`` are the arrays the last
    step wrote (for the tests that hold a kernel equal to its enforcer).
    """

    label = ""
    count_name = ""
    """What the per-step count is ('' if none): 'recovery passes' or 'active-set steps'."""
    has_split = False

    def __init__(self, enforcer: Any, arrays: ObservationArrays, first: Observation) -> None:
        self.enforcer = enforcer
        self.arrays = arrays
        self.first = first

    def reset(self) -> None:
        """Back to the start of a run (the enforcer's ``reset`` on the first observation)."""
        self.enforcer.reset(self.first)

    def run(self, start: int, stop: int, ns: np.ndarray, code: np.ndarray, count: np.ndarray, k0: int) -> None:
        raise NotImplementedError

    def run_split(self, start: int, stop: int, ns_build: np.ndarray, ns_solve: np.ndarray, k0: int) -> None:
        raise NotImplementedError


class PassThroughKernel(Kernel):
    """``none``: :func:`governors.none_fast.pass_through_command`."""

    def __init__(self, enforcer, arrays, first) -> None:
        super().__init__(enforcer, arrays, first)
        self.a = np.zeros(3)

    def run(self, start, stop, ns, code, count, k0) -> None:
        o = self.arrays
        _loop_none(o.x_p, o.x_r, o.K, self.a, start, stop, ns, code, count, k0)


class ErgKernel(Kernel):
    """``erg`` / ``erg_recover``: :func:`governors.erg_fast.erg_command` on its own ``work`` array, whose
    ``x_w`` starts where the enforcer's ``reset`` puts it."""

    def __init__(self, enforcer, arrays, first) -> None:
        super().__init__(enforcer, arrays, first)
        from governors.erg import ErgRecoverEnforcer

        if not getattr(enforcer, "fast", False):
            raise InputError(f"{enforcer.name}.fast", False, "True for the kernel timing (the compiled kernel)")
        self.recover = isinstance(enforcer, ErgRecoverEnforcer)
        if self.recover:
            self.count_name = "recovery passes"
        self.work = erg_fast.new_work(enforcer.alpha_r, enforcer.alpha_t, enforcer.alpha_n, self.recover)
        self.out = np.zeros(ERG_OUT.size)
        self.grf = np.zeros((2, 3))

    def reset(self) -> None:
        self.enforcer.reset(self.first)
        self.work[:] = erg_fast.new_work(self.enforcer.alpha_r, self.enforcer.alpha_t, self.enforcer.alpha_n,
                                         self.recover)
        self.work[ERG_WORK.offset("x_w")] = self.enforcer.x_w

    def run(self, start, stop, ns, code, count, k0) -> None:
        o = self.arrays
        if o.bound:
            _loop_erg_bound(o.x_p, o.x_r, o.stance_feet, o.K, o.friction_faces, o.mass, o.mu_s, o.u_min, o.dt,
                            o.stance_hips, o.force_max_N, self.work, self.out, self.grf, start, stop, ns, code, count,
                            k0)
            return
        _loop_erg(o.x_p, o.x_r, o.stance_feet, o.K, o.friction_faces, o.mass, o.mu_s, o.u_min, o.dt, self.work,
                  self.out, self.grf, start, stop, ns, code, count, k0)

    @property
    def a(self) -> np.ndarray:
        """The last step's commanded acceleration [m/s^2]."""
        return self.out[ERG_OUT.slice("a")]


class DsmKernel(Kernel):
    """``erg_dsm`` / ``erg_cbf``: :func:`governors.dsm.step_fast.dsm_command` on a copy of the enforcer's ``work``
    after its ``reset`` (``v``, the gains' prediction maps, the surface frame). The prediction is computed per
    ``K`` in Python, so a sequence must keep one ``K``; a sequence with the force bound has no DSM kernel
    (:func:`kernel_for`)."""

    count_name = "margin refinements"

    def __init__(self, enforcer, arrays, first) -> None:
        super().__init__(enforcer, arrays, first)
        if not getattr(enforcer, "fast", False):
            raise InputError(f"{enforcer.name}.fast", False, "True for the kernel timing (the compiled kernel)")
        if not (arrays.K == arrays.K[0]).all():
            raise InputError("Observation.K", "varies within the sequence",
                             f"one K for the {enforcer.name} kernel timing (its prediction is computed per K)")
        self.work = None
        self.out = np.zeros(dsm_fast.OUT_SIZE)
        self.grf = np.zeros((2, 3))

    def reset(self) -> None:
        self.enforcer.reset(self.first)
        self.work = self.enforcer.kernel_work()

    def run(self, start, stop, ns, code, count, k0) -> None:
        if self.work is None:
            self.reset()
        o = self.arrays
        _loop_dsm(o.time_s, o.x_p, o.x_r, o.stance_feet, o.K, o.friction_faces, o.mass, o.mu_s, o.u_min, o.dt,
                  o.schedule_times_s, o.schedule_feet, o.n_phases, self.work, self.out, self.grf, start, stop, ns,
                  code, count, k0)

    @property
    def a(self) -> np.ndarray:
        """The last step's commanded acceleration [m/s^2]."""
        return self.out[dsm_fast.A_PART]

    @property
    def x_w(self) -> np.ndarray:
        """The applied reference after the last step [m, m/s]."""
        return self.out[dsm_fast.X_W_PART]


class QpGiKernel(Kernel):
    """``qp:gi_numba``: :func:`governors.qp.step_fast.gi_qp_step` on scratch kept here (no warm start)."""

    count_name = "active-set steps"
    has_split = True

    def __init__(self, enforcer, arrays, first) -> None:
        super().__init__(enforcer, arrays, first)
        if getattr(enforcer, "solver", None) != "gi_numba":
            raise InputError("qp.solver", getattr(enforcer, "solver", None), "'gi_numba' for the kernel timing")
        self.scratch = new_scratch()

    def _args(self):
        o = self.arrays
        return (o.x_p, o.x_r, o.stance_feet, o.K, o.friction_faces, o.mass, o.mu_s, o.u_min, float(self.enforcer.u_max),
                float(self.enforcer.regularization), *self.scratch)

    def _bound_args(self):
        o = self.arrays
        return (o.x_p, o.x_r, o.stance_feet, o.K, o.friction_faces, o.mass, o.mu_s, o.u_min, o.stance_hips,
                o.force_max_N, float(self.enforcer.u_max), float(self.enforcer.regularization), *self.scratch)

    def run(self, start, stop, ns, code, count, k0) -> None:
        if self.arrays.bound:
            _loop_qp_bound(*self._bound_args(), start, stop, ns, code, count, k0)
        else:
            _loop_qp(*self._args(), start, stop, ns, code, count, k0)

    def run_split(self, start, stop, ns_build, ns_solve, k0) -> None:
        if self.arrays.bound:
            _split_qp_bound(*self._bound_args(), start, stop, ns_build, ns_solve, k0)
        else:
            _split_qp(*self._args(), start, stop, ns_build, ns_solve, k0)

    @property
    def outputs(self) -> np.ndarray:
        """``out`` of :func:`governors.qp.gi_solve` for the last step (forces, net force, steps, ``a``)."""
        return self.scratch[-1]


class MpcGiKernel(Kernel):
    """``mpc:gi_numba``: :func:`governors.mpc.step_fast.gi_mpc_step` on the condensed matrices of the
    enforcer's model (built at its ``reset``), re-planning every step."""

    count_name = "active-set steps"
    has_split = True

    def __init__(self, enforcer, arrays, first) -> None:
        super().__init__(enforcer, arrays, first)
        if getattr(enforcer, "solver", None) != "gi_numba":
            raise InputError("mpc.solver", getattr(enforcer, "solver", None), "'gi_numba' for the kernel timing")
        if enforcer.resolve_every != 1:
            raise InputError("mpc.resolve_every", enforcer.resolve_every,
                             "1 for the kernel timing (a re-plan every step)")
        N = enforcer.horizon
        rows = tip.n_rows(arrays.friction_faces, arrays.n_bound)
        self.stage_hips = np.zeros((2, 3))
        self.buffers = (np.zeros((N, 3)), np.zeros((N, 2, 3)), np.zeros((6, 3)), np.zeros((N, rows, 3)),
                        np.zeros((N, rows)), np.zeros(3 * N), np.zeros(3 * N), np.zeros(1, dtype=np.int64), np.zeros(3),
                        np.zeros((2, 3)))
        self.problem = None

    def reset(self) -> None:
        e = self.enforcer
        e.reset(self.first)
        self.problem = condensed_problem(MpcModel(e.horizon, e.stage_dt_s, e.A_d, e.B_d, e.Q, e.R, e.P))

    def _args(self):
        o = self.arrays
        if self.problem is None:
            self.reset()
        return (o.time_s, o.x_p, o.x_r, o.x_r_rate, o.stance_feet, o.K, o.friction_faces, o.mass, o.mu_s, o.u_min, o.dt,
                o.schedule_times_s, o.schedule_feet, o.n_phases, float(self.enforcer.stage_dt_s), *self.problem,
                *self.buffers)

    def _bound_args(self):
        o = self.arrays
        if self.problem is None:
            self.reset()
        return (o.time_s, o.x_p, o.x_r, o.x_r_rate, o.stance_feet, o.K, o.friction_faces, o.mass, o.mu_s, o.u_min, o.dt,
                o.schedule_times_s, o.schedule_feet, o.n_phases, o.stance_hips, o.force_max_N,
                float(self.enforcer.stage_dt_s), *self.problem, *self.buffers, self.stage_hips)

    def run(self, start, stop, ns, code, count, k0) -> None:
        if self.arrays.bound:
            _loop_mpc_bound(*self._bound_args(), start, stop, ns, code, count, k0)
        else:
            _loop_mpc(*self._args(), start, stop, ns, code, count, k0)

    def run_split(self, start, stop, ns_build, ns_solve, k0) -> None:
        if self.arrays.bound:
            _split_mpc_bound(*self._bound_args(), start, stop, ns_build, ns_solve, k0)
        else:
            _split_mpc(*self._args(), start, stop, ns_build, ns_solve, k0)

    @property
    def a(self) -> np.ndarray:
        """The last step's commanded acceleration (the plan's first input) [m/s^2]."""
        return self.buffers[-2]

    @property
    def grf(self) -> np.ndarray:
        """The TIP forces of the last step's acceleration (2, 3) [N]."""
        return self.buffers[-1]


KERNEL_LABELS = ("none", "erg", "erg_recover", "erg_dsm", "erg_cbf", "qp:gi_numba", "mpc:gi_numba")
"""The enforcers that have a compiled whole-step kernel, by their ``NAME:SOLVER`` label."""


def kernel_for(label: str, enforcer: Any, arrays: ObservationArrays, first: Observation) -> Kernel | None:
    """The :class:`Kernel` of the enforcer ``label`` (an instance built from that label), or None if it has
    no compiled whole-step kernel (the CasADi MPC, OSQP, DAQP, ...) or none for this sequence (``erg_dsm`` and
    ``erg_cbf`` on a sequence with the force bound, which they refuse at ``reset``)."""
    name = getattr(enforcer, "name", "")
    solver = getattr(enforcer, "solver", None)
    if name in ("erg_dsm", "erg_cbf"):
        if arrays.bound:
            return None
        kernel = DsmKernel(enforcer, arrays, first)
    elif name == "none":
        kernel = PassThroughKernel(enforcer, arrays, first)
    elif name in ("erg", "erg_recover"):
        kernel = ErgKernel(enforcer, arrays, first)
    elif name == "qp" and solver == "gi_numba":
        kernel = QpGiKernel(enforcer, arrays, first)
    elif name == "mpc" and solver == "gi_numba":
        kernel = MpcGiKernel(enforcer, arrays, first)
    else:
        return None
    kernel.label = label
    return kernel
