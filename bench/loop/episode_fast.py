"""The compiled episode: the whole closed loop of one run in one compiled call (docs/harness.md, "The two loops").

:func:`bench.loop.run.drive` calls Python per control step (the events, the ``Observation``, ``enforcer.command``,
the log writes: about 10 us a step). For an enforcer with a compiled step this module runs the same control
steps with no Python between them: for each row, the scenario's event writes due at it, the standing law or the
enforcer's step timed with ``clock_gettime`` from compiled code, the command logged, then the plant's step (the
very kernel the Python loop calls, :mod:`bench.loop.seam`). The enforcer's step calls exactly the compiled
functions its ``command`` calls, in the same order, on the enforcer's own state arrays, so that the two loops'
logs are equal in every column but the timing ones (tests/bench/loop/test_episode.py).

What a compiled step cannot decide (a status whose text names an observation's field, a solver's failure and its
fallback chain) it does not decide: the episode stops *before* applying that row and returns it
(:data:`ESCAPED`), the Python driver (:mod:`bench.loop.episode`) hands the row to the enforcer's own ``command``
(on the same state: a failing step changes none) and resumes the episode at the next row.

Layout, read from the top: the clock; the event writes; one ``cmd_<family>`` per enforcer family, each
``(row, obs, ctx, c, a, xw, grf) -> (code, iterations)`` with ``c`` the family's tuple of arrays and scalars
(:mod:`bench.loop.episode` builds it) and ``code`` the family's status index, or -1 (hand the row to Python);
the generic body :func:`_episode` (inlined); one ``episode_<plant>_<family>`` per pair (numba caches only functions
whose arguments are arrays and scalars, so each pair is a three-line function of its own, compiled at its first
run).
"""

from __future__ import annotations

import math
import time

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.extending import intrinsic

from bench.loop.buffers import O_FEET, O_MU, O_RATE, O_SFEET, O_TIMES, O_XP, O_XR, X_DTC
from bench.loop.hrom import step_hrom, step_hrom_limited
from bench.loop.mujoco import step_mujoco, step_mujoco_limited
from governors import erg_constants as ec
from governors.active_set import GI_OK, dual_active_set
from governors.dsm import constants as dc
from governors.dsm import step_fast as dsm_fast
from governors.erg_fast import erg_command
from governors.mpc.backends.gi_numba import GI_MAX_ITER as MPC_MAX_ITER
from governors.mpc.backends.gi_numba import GI_TOL_N as MPC_TOL_N
from governors.mpc.backends.gi_numba import gi_gradient
from governors.mpc.stages import all_finite, grf_fast, stage_geometry_fast, stage_rows_fast
from governors.none_fast import pass_through_command
from governors.qp.backends.gi_numba import OUT_A, OUT_ITER, OUT_U, gi_solve

_CLOCK_ID = time.CLOCK_MONOTONIC
_inline = nb.njit(cache=True, nogil=True, inline="always")
_jit = nb.njit(cache=True, nogil=True)

DONE, FELL, ESCAPED = 0, 1, 2
"""What :func:`_episode` returns in ``counters[0]``: the run ended, the body fell, a row is handed to Python."""
C_OUTCOME, C_ROW, C_PHYSICS = 0, 1, 2
"""``counters``: the outcome, the row reached (the next row to run; the escaped row), the physics steps taken."""
ESCAPE = -1
"""A ``cmd_<family>`` code: this row's command is the enforcer's ``command``'s to give (:mod:`bench.loop.episode`)."""
_X_W_ERG = ec.ERG_OUT.slice("x_w")
_A_ERG = ec.ERG_OUT.slice("a")


@intrinsic
def _clock_gettime_ns(typingctx):
    """``clock_gettime(CLOCK_MONOTONIC)`` [ns] as compiled code (a libc call, resolved at link time)."""
    sig = types.int64()

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        timespec = cgutils.alloca_once(builder, ir.ArrayType(i64, 2))
        fnty = ir.FunctionType(ir.IntType(32), [ir.IntType(32), timespec.type])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "clock_gettime")
        builder.call(fn, [ir.Constant(ir.IntType(32), _CLOCK_ID), timespec])
        seconds = builder.load(cgutils.gep(builder, timespec, 0, 0))
        nanoseconds = builder.load(cgutils.gep(builder, timespec, 0, 1))
        return builder.add(builder.mul(seconds, ir.Constant(i64, 1_000_000_000)), nanoseconds)

    return sig, codegen


@_jit
def clock_ns():  # pragma: no cover - compiled
    """The monotonic clock [ns] read from compiled code (the clock of :func:`time.perf_counter_ns` on Linux)."""
    return _clock_gettime_ns()


# ---------------------------------------------------------------- the observation's pieces, copied
@_inline
def _copy(obs, start, dst):  # pragma: no cover - compiled
    """``dst`` (flat view of any C array) = ``obs[start:start + dst.size]``."""
    flat = dst.reshape(-1)
    for k in range(flat.size):
        flat[k] = obs[start + k]


@_inline
def _inputs(obs, xp, xr, feet):  # pragma: no cover - compiled
    """The observed ``x_p``, ``x_r`` and stance feet into C arrays (the kernels' one signature)."""
    _copy(obs, O_XP, xp)
    _copy(obs, O_XR, xr)
    _copy(obs, O_FEET, feet)


# ---------------------------------------------------------------- the enforcer families
@_inline
def cmd_none(row, obs, ctx, c, a, xw, grf):  # pragma: no cover - compiled
    """``none``: ``c = (K, xp, xr, feet)``; :func:`governors.none_fast.pass_through_command` (its non-finite
    result is the Python enforcer's to describe)."""
    K, xp, xr, feet = c
    _inputs(obs, xp, xr, feet)
    if pass_through_command(xp, xr, K, a) != 0:
        return ESCAPE, 0
    for k in range(6):
        xw[k] = xr[k]
    grf[:] = np.nan
    return 0, 0


@_inline
def cmd_erg(row, obs, ctx, c, a, xw, grf):  # pragma: no cover - compiled
    """``erg`` / ``erg_recover``: ``c = (K, faces, work, out, xp, xr, feet, mass, u_min, dt)`` with the enforcer's
    own ``work``; :func:`governors.erg_fast.erg_command`. Codes: the ERG's status codes; a bad observation (its
    status names the field) goes to Python."""
    K, faces, work, out, xp, xr, feet, mass, u_min, dt = c
    _inputs(obs, xp, xr, feet)
    code = erg_command(xp, xr, feet, K, faces, work, out, grf, mass, obs[O_MU], u_min, dt)
    if code >= ec.INVALID_FROM and code != ec.STATUS_NON_FINITE_RESULT:
        return ESCAPE, 0
    a[:] = out[_A_ERG]
    xw[:] = out[_X_W_ERG]
    return code, 0


@_inline
def cmd_dsm(row, obs, ctx, c, a, xw, grf):  # pragma: no cover - compiled
    """``erg_dsm`` / ``erg_cbf``: ``c = (K, faces, work, out, xp, xr, feet, times, sched, mass, u_min, dt,
    schedule)`` with the enforcer's own ``work``; :func:`governors.dsm.step_fast.dsm_command` (the schedule read
    only with ``schedule`` true, as the enforcer's ``uses_schedule``). Fallback codes go to Python."""
    K, faces, work, out, xp, xr, feet, times, sched, mass, u_min, dt, schedule = c
    _inputs(obs, xp, xr, feet)
    if schedule:
        _copy(obs, O_TIMES, times)
        _copy(obs, O_SFEET, sched)
        code = dsm_fast.dsm_command(xp, xr, feet, K, faces, times, sched, row * ctx[X_DTC], work, out, grf, mass,
                                    obs[O_MU], u_min, dt)
    else:
        code = dsm_fast.dsm_command(xp, xr, feet, K, faces, times[0:0], sched[0:0], 0.0, work, out, grf, mass,
                                    obs[O_MU], u_min, dt)
    if code >= dc.FALLBACK_FROM:
        return ESCAPE, 0
    a[:] = out[dsm_fast.A_PART]
    xw[:] = out[dsm_fast.X_W_PART]
    return code, 0


@_inline
def cmd_qp(row, obs, ctx, c, a, xw, grf):  # pragma: no cover - compiled
    """``qp:gi_numba``: ``c = (K, faces, frame, out, xp, xr, feet, mass, u_min, u_max, eps, f_max, last)``, the
    backend's :func:`governors.qp.backends.gi_numba.gi_solve`; ``last`` (4,) the last good ``a`` (``[1, a]``, or
    ``[0, ...]`` before the first) for the Python fallback. A failed or non-finite solve goes to Python."""
    K, faces, frame, out, xp, xr, feet, mass, u_min, u_max, eps, f_max, last = c
    _inputs(obs, xp, xr, feet)
    code = gi_solve(xp, xr, K, feet, mass, obs[O_MU], u_min, u_max, eps, faces, frame, out, feet, f_max)
    if code != GI_OK or not math.isfinite(out[OUT_A] + out[OUT_A + 1] + out[OUT_A + 2] + out[OUT_U]
                                          + out[OUT_U + 3]):
        return ESCAPE, 0
    last[0] = 1.0
    for k in range(3):
        a[k] = out[OUT_A + k]
        last[1 + k] = a[k]
    for i in range(2):
        for k in range(3):
            grf[i, k] = out[OUT_U + 3 * i + k]
    xw[:] = np.nan
    return 0, int(out[OUT_ITER])


@_inline
def cmd_mpc(row, obs, ctx, c, a, xw, grf):  # pragma: no cover - compiled
    """``mpc:gi_numba``: the enforcer's ``_solve`` and the backend's ``solve`` in compiled code, on the enforcer's
    and the backend's own arrays: stage geometry and rows, gradient, dual active set, the plan kept (``plan`` (N, 3),
    ``state = [has plan, plan time, has last, a_0, a_1, a_2]``), the TIP forces of ``a``. ``rate_fixed``: the
    observation's constant reference rate (None in Python: the buffer's); any failure goes to Python."""
    (K, faces, frame, xp, xr, rate, feet, times, sched, p_pred, feet_pred, J, d, F0, F1, F2, Hi, f, w, iters, plan,
     state, mass, u_min, stage_dt_s, rate_fixed) = c
    _inputs(obs, xp, xr, feet)
    _copy(obs, O_TIMES, times)
    _copy(obs, O_SFEET, sched)
    if not rate_fixed:
        _copy(obs, O_RATE, rate)
    t = row * ctx[X_DTC]
    mu = obs[O_MU]
    stage_geometry_fast(xp, t, stage_dt_s, times, sched, feet, p_pred, feet_pred)
    if not stage_rows_fast(p_pred, feet_pred, mass, mu, u_min, faces, J, d, frame):
        return ESCAPE, 0
    gi_gradient(F0, F1, F2, xp, xr, rate, f)
    if not all_finite(f, d.reshape(-1)):
        return ESCAPE, 0
    code = dual_active_set(Hi, f, J, d, w, MPC_TOL_N, MPC_MAX_ITER, iters)
    if code != GI_OK:
        return ESCAPE, 0
    for k in range(w.size):
        if not math.isfinite(w[k]):
            return ESCAPE, 0
    flat = plan.reshape(-1)
    for k in range(w.size):
        flat[k] = w[k]
    state[0] = 1.0
    state[1] = t
    state[2] = 1.0
    for k in range(3):
        a[k] = plan[0, k]
        state[3 + k] = a[k]
    if not grf_fast(xp, feet, a, mass, grf):
        grf[:] = np.nan
    xw[:] = np.nan
    n = iters[0]
    return 0, n if n > 0 else 0


# ---------------------------------------------------------------- the episode
@_inline
def _apply_writes(row, w, w_row, w_target, w_index, w_value, ctx, logf):  # pragma: no cover - compiled
    """The event writes of row ``row`` (from index ``w`` of the table, sorted by row): target 0 the run context,
    1 the row's log; returns the index of the first write of a later row."""
    while w < w_row.size and w_row[w] == row:
        if w_target[w] == 0:
            ctx[w_index[w]] = w_value[w]
        else:
            logf[row, w_index[w]] = w_value[w]
        w += 1
    return w


@_inline
def _episode(step, pargs, command, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters):  # pragma: no cover - compiled
    """Rows ``row0 .. n_rows - 1`` of a run, as :func:`bench.loop.run.drive` runs them (see the module).

    ``writes = (row, target, index, value)`` the event table (:meth:`bench.loop.actions.EventActions.write_table`);
    ``logs = (a, x_w, grf_pred, compute_ns, code, iterations, kept)`` the per-row logs, ``kept`` (n_rows, N_OBS)
    each walking row's observation buffer as given to the enforcer (or (0, N_OBS): none kept); ``counters`` (3,) int64:
    outcome, row reached, physics steps (added to). The standing law ``a = K (x_stand - x_p)`` (no enforcer call,
    ``compute_ns = 0``) before ``stand_rows``, the enforcer's step from there on (its ``reset`` was Python's)."""
    w_row, w_target, w_index, w_value = writes
    a_log, xw_log, grf_log, ns_log, code_log, iter_log, kept = logs
    keep = kept.shape[0] > 0
    a = np.empty(3)
    xw = np.empty(6)
    grf = np.empty((2, 3))
    xs = np.empty(6)
    w = 0
    while w < w_row.size and w_row[w] < row0:
        w += 1
    physics = 0
    for row in range(row0, n_rows):
        w = _apply_writes(row, w, w_row, w_target, w_index, w_value, ctx, logf)
        if row < stand_rows:
            for k in range(6):
                xs[k] = x_stand[k] - obs[O_XP + k]
            a[:] = np.dot(K, xs)
        else:
            if keep:
                kept[row, :] = obs
            t0 = _clock_gettime_ns()
            code, iterations = command(row, obs, ctx, cargs, a, xw, grf)
            t1 = _clock_gettime_ns()
            if code == ESCAPE:
                counters[C_OUTCOME] = ESCAPED
                counters[C_ROW] = row
                counters[C_PHYSICS] += physics
                return
            ns_log[row] = t1 - t0
            code_log[row] = code
            iter_log[row] = iterations
            for k in range(6):
                xw_log[row, k] = xw[k]
                grf_log[row, k] = grf[k // 3, k % 3]
        for k in range(3):
            a_log[row, k] = a[k]
        taken, fell = step(pargs, x, cs, a, row, ctx, logf, obs)
        physics += taken
        if fell:
            counters[C_OUTCOME] = FELL
            counters[C_ROW] = row + 1
            counters[C_PHYSICS] += physics
            return
    counters[C_OUTCOME] = DONE
    counters[C_ROW] = n_rows
    counters[C_PHYSICS] += physics


# ---------------------------------------------------------------- the plants' steps, one signature
@_inline
def _hrom(pargs, x, cs, a, row, ctx, logf, obs):  # pragma: no cover - compiled
    return step_hrom(x, cs, a, row, ctx, logf, obs)


@_inline
def _hrom_limited(pargs, x, cs, a, row, ctx, logf, obs):  # pragma: no cover - compiled
    return step_hrom_limited(x, cs, a, row, ctx, logf, obs)


@_inline
def _mujoco(pargs, x, cs, a, row, ctx, logf, obs):  # pragma: no cover - compiled
    mj, qpos, qvel, ctrl, sens, contact, first, sliding = pargs
    return step_mujoco(mj, qpos, qvel, ctrl, sens, contact, first, sliding, x, cs, a, row, ctx, logf, obs)


@_inline
def _mujoco_limited(pargs, x, cs, a, row, ctx, logf, obs):  # pragma: no cover - compiled
    mj, qpos, qvel, ctrl, sens, contact, first, sliding, servo, frc_c, frc_p, frc_b = pargs
    return step_mujoco_limited(mj, qpos, qvel, ctrl, sens, contact, first, sliding, servo, frc_c, frc_p, frc_b, x, cs,
                               a, row, ctx, logf, obs)


# ---------------------------------------------------------------- one episode per (plant, family)


@_jit
def episode_hrom_none(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_hrom, pargs, cmd_none, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_hrom_erg(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_hrom, pargs, cmd_erg, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_hrom_dsm(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_hrom, pargs, cmd_dsm, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_hrom_qp(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_hrom, pargs, cmd_qp, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_hrom_mpc(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_hrom, pargs, cmd_mpc, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_hrom_limited_none(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_hrom_limited, pargs, cmd_none, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_hrom_limited_erg(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_hrom_limited, pargs, cmd_erg, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_hrom_limited_dsm(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_hrom_limited, pargs, cmd_dsm, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_hrom_limited_qp(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_hrom_limited, pargs, cmd_qp, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_hrom_limited_mpc(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_hrom_limited, pargs, cmd_mpc, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_mujoco_none(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_mujoco, pargs, cmd_none, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_mujoco_erg(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_mujoco, pargs, cmd_erg, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_mujoco_dsm(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_mujoco, pargs, cmd_dsm, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_mujoco_qp(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_mujoco, pargs, cmd_qp, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_mujoco_mpc(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_mujoco, pargs, cmd_mpc, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_mujoco_limited_none(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_mujoco_limited, pargs, cmd_none, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_mujoco_limited_erg(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_mujoco_limited, pargs, cmd_erg, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_mujoco_limited_dsm(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_mujoco_limited, pargs, cmd_dsm, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_mujoco_limited_qp(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_mujoco_limited, pargs, cmd_qp, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


@_jit
def episode_mujoco_limited_mpc(pargs, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows, writes,
        logs, counters):  # pragma: no cover - compiled
    _episode(_mujoco_limited, pargs, cmd_mpc, cargs, x, cs, ctx, logf, obs, K, x_stand, row0, n_rows, stand_rows,
             writes, logs, counters)


PLANT_KERNELS = ("hrom", "hrom_limited", "mujoco", "mujoco_limited")
"""The plants' step kernels an episode can call (:attr:`bench.loop.seam.PlantLoop.kernel`)."""
FAMILIES = ("none", "erg", "dsm", "qp", "mpc")
"""The enforcer families with a compiled step (:mod:`bench.loop.episode` says which enforcer is which)."""
EPISODES = {(plant, family): globals()[f"episode_{plant}_{family}"] for plant in PLANT_KERNELS for family in FAMILIES}
"""The compiled episode of each ``(plant kernel, enforcer family)``."""
