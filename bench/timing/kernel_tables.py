"""The tables of ``grfbench time --kernel`` from an :class:`bench.timing.kernel_layers.EmbeddedTiming`.

* :func:`kernel_table`: the kernel layer, ns per call (median, p99, max), net of the pass-through floor,
  ratios to the ERG;
* :func:`layers_table`: kernel, solver-internal and Python call side by side [us];
* :func:`split_table`: build versus solve, in the kernel and in the Python call;
* :func:`worst_case_table`: the per-step counts over the whole run (active-set steps, recovery passes),
  the measured maxima, the cost per active-set step and the time the iteration limit allows;
* :func:`deadline_table`: what a 100 us / 1 ms deadline means for each enforcer;
* :func:`erg_operation_count`: the ERG's fixed work per step (rows x dimension).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from bench.timing.kernel_layers import DEADLINES_US, FLOOR_LABEL, REFERENCE_LABEL, EmbeddedTiming, median_ns
from governors.erg_constants import RECOVER_PASSES
from governors.tip import N_ROWS

STATE_DIM = 6
"""Dimension of the ERG's reference ``x_w`` (and of ``x_p``, ``x_r``)."""
INPUT_DIM = 3
"""Dimension of the commanded acceleration ``a``."""


def _iteration_limit(label: str) -> float:
    """The iteration limit of the enforcer's solver as configured here (NaN where not known)."""
    if label == "qp:gi_numba":
        from governors.qp.backends.gi_numba import GI_MAX_ITER
        return float(GI_MAX_ITER)
    if label == "mpc:gi_numba":
        from governors.mpc.backends.gi_numba import GI_MAX_ITER
        return float(GI_MAX_ITER)
    if label in ("qp", "qp:osqp"):
        from governors.qp.problem import QpSettings
        return float(QpSettings().max_iter)
    return math.nan


def _pct(values: np.ndarray, q: float) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.percentile(v, q)) if v.size else math.nan


def _ratio(a: float, b: float) -> float:
    return a / b if b and math.isfinite(b) and b > 0 else math.nan


def kernel_table(et: EmbeddedTiming) -> pd.DataFrame:
    """One row per kernel: calls, median / p99 / max [ns], ``net_median_ns`` (median minus the floor's
    median), the median, net and p99 ratios to the ERG, and what the per-step count is."""
    floor = median_ns(et.kernel[FLOOR_LABEL].ns) if FLOOR_LABEL in et.kernel else math.nan
    ref = et.kernel.get(REFERENCE_LABEL)
    ref_med = median_ns(ref.ns) if ref is not None else math.nan
    ref_p99 = _pct(ref.ns, 99) if ref is not None else math.nan
    rows = []
    for label, s in et.kernel.items():
        med = median_ns(s.ns)
        p99 = _pct(s.ns, 99)
        net = med - floor if math.isfinite(floor) else math.nan
        rows.append({
            "enforcer": label, "calls": int(s.ns.size), "median_ns": med, "p99_ns": p99, "max_ns": float(s.ns.max()),
            "net_median_ns": net, "median_ratio_to_erg": _ratio(med, ref_med),
            "net_ratio_to_erg": _ratio(net, ref_med - floor) if label != FLOOR_LABEL else math.nan,
            "p99_ratio_to_erg": _ratio(p99, ref_p99), "count": et.count_names.get(label, ""),
        })
    return pd.DataFrame(rows)


def layers_table(et: EmbeddedTiming) -> pd.DataFrame:
    """One row per enforcer: the kernel median, the solver-internal median and the Python call's median
    and p99 [us], the kernel's share of the Python call, and the kernel and Python-call ratios to the ERG."""
    py_ref = median_ns(et.python_call_ns.get(REFERENCE_LABEL, np.array([]))) / 1e3
    k_ref = median_ns(et.kernel[REFERENCE_LABEL].ns) / 1e3 if REFERENCE_LABEL in et.kernel else math.nan
    rows = []
    for label in et.labels:
        k = median_ns(et.kernel[label].ns) / 1e3 if label in et.kernel else math.nan
        calls = et.python_call_ns.get(label, np.array([]))
        py = median_ns(calls) / 1e3
        internal = median_ns(et.run_python[label].internal_us) if label in et.run_python else math.nan
        rows.append({
            "enforcer": label, "kernel_median_us": k, "solver_internal_median_us": internal,
            "python_call_median_us": py, "python_call_p99_us": _pct(calls, 99) / 1e3,
            "kernel_share_of_call": _ratio(k, py), "kernel_ratio_to_erg": _ratio(k, k_ref),
            "python_ratio_to_erg": _ratio(py, py_ref),
        })
    return pd.DataFrame(rows)


def split_table(et: EmbeddedTiming) -> pd.DataFrame:
    """Build versus solve [us] (medians): the kernel split loop, and the Python call's solver call against
    the rest of ``command`` (``build = total - solve`` per call), with the solver-internal median."""
    rows = []
    for label, (build, solve) in et.split.items():
        rows.append({"enforcer": label, "layer": "kernel", "build_median_us": median_ns(build) / 1e3,
                     "solve_median_us": median_ns(solve) / 1e3, "solver_internal_median_us": math.nan,
                     "total_median_us": median_ns(build + solve) / 1e3, "solve_is": "active set + outputs (compiled)"})
    for label, r in et.run_python.items():
        if not r.solve_method:
            continue
        ok = np.isfinite(r.solve_ns)
        build = r.total_ns[ok] - r.solve_ns[ok]
        rows.append({"enforcer": label, "layer": "python call", "build_median_us": median_ns(build) / 1e3,
                     "solve_median_us": median_ns(r.solve_ns[ok]) / 1e3,
                     "solver_internal_median_us": median_ns(r.internal_us[ok]),
                     "total_median_us": median_ns(r.total_ns[ok]) / 1e3,
                     "solve_is": f"backend.{r.solve_method}()"})
    return pd.DataFrame(rows)


def step_cost_fit(counts: np.ndarray, ns: np.ndarray, min_calls: int = 5, min_counts: int = 3) -> tuple[float, float]:
    """``(base_ns, per_step_ns)``: least squares through the median time of each count seen at least
    ``min_calls`` times. NaN, NaN with fewer than ``min_counts`` such counts or a slope that is not positive:
    two counts (0 and 1 active-set steps, say) mix the cost of a step with that of the observations that took
    it, and a negative cost per step would extrapolate to a negative time at the iteration limit."""
    counts = np.asarray(counts)
    values, n = np.unique(counts, return_counts=True)
    keep = values[n >= min_calls]
    if keep.size < min_counts:
        return math.nan, math.nan
    med = np.array([np.median(ns[counts == c]) for c in keep], dtype=float)
    slope, base = np.polyfit(keep.astype(float), med, 1)
    if not slope > 0.0:
        return math.nan, math.nan
    return float(base), float(slope)


def worst_case_table(et: EmbeddedTiming) -> pd.DataFrame:
    """Per enforcer, over the whole recorded run: the per-step count (active-set steps or recovery passes
    for the kernels; the solver's reported iterations in the Python call; none for the fixed-work ERG and
    the pass-through) median / p99.9 / max, its limit, the fallbacks, the kernel's median time on the steps
    with the largest count seen (the costliest path the run took, robust to a preemption, unlike the max),
    the largest kernel and Python-call times of the timed replay, and for the active-set kernels the fitted
    cost per step and the time at the iteration limit (``base + limit * per_step``)."""
    rows = []
    for label in et.labels:
        kernel = et.run_kernel.get(label)
        py = et.run_python.get(label)
        if kernel is not None:
            counts = kernel.count
            source = f"kernel: {et.count_names[label]}" if et.count_names.get(label) else "kernel: fixed work"
        elif py is not None:
            counts, source = py.iterations, "solver iterations (reported)"
        else:
            continue
        counts = np.asarray(counts)
        base, per_step = (step_cost_fit(kernel.count, kernel.ns) if kernel is not None
                          and et.count_names.get(label) == "active-set steps" else (math.nan, math.nan))
        limit = float(RECOVER_PASSES + 1) if label == "erg_recover" else _iteration_limit(label)
        at_max = (float(np.median(kernel.ns[counts == counts.max()])) / 1e3 if kernel is not None and counts.size
                  else math.nan)
        timed = et.kernel.get(label)
        calls = et.python_call_ns.get(label, np.array([]))
        rows.append({
            "enforcer": label, "run_calls": int(counts.size), "count": source,
            "count_median": _pct(counts, 50), "count_p99_9": _pct(counts, 99.9), "count_max": float(counts.max()),
            "count_limit": limit, "fallbacks": int(py.fallback.sum()) if py is not None else 0,
            "kernel_at_max_count_us": at_max,
            "kernel_p99_9_us": _pct(timed.ns, 99.9) / 1e3 if timed is not None else math.nan,
            "kernel_max_us": float(timed.ns.max()) / 1e3 if timed is not None else math.nan,
            "python_call_max_us": float(np.max(calls)) / 1e3 if np.size(calls) else math.nan,
            "per_step_ns": per_step, "time_at_limit_us": (base + limit * per_step) / 1e3 if math.isfinite(per_step)
            and math.isfinite(limit) else math.nan,
        })
    return pd.DataFrame(rows)


def deadline_table(et: EmbeddedTiming, deadlines_us: tuple[float, ...] = DEADLINES_US) -> pd.DataFrame:
    """Per enforcer and layer (kernel, Python call): the median, p99.9 and largest time seen [us], the calls
    over each deadline, and the deadline's headroom over the p99.9 (``deadline / p99.9``)."""
    rows = []
    for label in et.labels:
        for layer, ns in (("kernel", et.kernel[label].ns if label in et.kernel else None),
                          ("python call", et.python_call_ns.get(label))):
            if ns is None or not np.size(ns):
                continue
            us = np.asarray(ns, dtype=float) / 1e3
            p999 = float(np.percentile(us, 99.9))
            row = {"enforcer": label, "layer": layer, "calls": int(us.size), "median_us": float(np.median(us)),
                   "p99_9_us": p999, "max_us": float(us.max())}
            for d in deadlines_us:
                row[f"over_{d:g}us"] = int(np.count_nonzero(us > d))
                row[f"headroom_{d:g}us"] = d / p999
            rows.append(row)
    return pd.DataFrame(rows)


def erg_operation_count(n_rows: int = N_ROWS, dim: int = STATE_DIM, n_input: int = INPUT_DIM) -> dict[str, int]:
    """The multiply-adds of one ERG step's fixed loops (no active row; the kernel's loops in
    governors/erg_fast.py and governors/tip_fast.py): the rows on the reference ``J_r = J_a K`` and their
    offsets, ``h_r`` and ``h_w`` for Algorithm 1, ``a = K (x_w - x_p)``, the TIP forces, ``h_w`` at the
    result; plus the input check. The Gram-Schmidt of the violated rows and the recovery add at most
    ``dim`` basis rows, ``RECOVER_PASSES`` min-norm passes and one ray step: bounded, no iteration."""
    counts = {
        "rows_x_dimension": n_rows * dim,
        "J_r = J_a K": n_rows * dim * n_input,
        "d_r": n_rows * dim,
        "h_r, h_w": 2 * n_rows * dim,
        "a = K (x_w - x_p)": n_input * dim,
        "TIP forces": 2 * n_input * n_input,
        "h_w of the result": n_rows * dim,
        "input check": 2 * dim + n_input * dim + 2 * n_input,
    }
    counts["total_multiply_adds"] = sum(v for k, v in counts.items() if k != "rows_x_dimension")
    return counts
