"""``report.md`` of ``grfbench time --kernel``: the embedded cost of each enforcer, from its tables.

Every number comes from the tables (:mod:`bench.timing.kernel_tables`, stored as CSV beside the report); the
sentences that interpret them (the ERG target, the deadlines) are computed from the same tables.
"""

from __future__ import annotations

from typing import Any, Mapping

import pandas as pd

from bench.report.tables import format_value, markdown_table
from bench.report.text import header_table
from bench.timing.kernel_layers import DEADLINES_US

ERG_TARGET_US = 0.5
"""The ERG kernel's target median (issue 14) [us]."""
ASSUMED_GHZ = 2.6
"""The clock the flop comparison assumes [GHz]: the nominal clock ``/proc/cpuinfo`` reports on the host of the
committed reports (a turbo clock would make the bound smaller, the kernel's distance from it larger)."""

KERNEL_HEADERS = {
    "enforcer": "enforcer", "calls": "calls", "median_ns": "median [ns]", "p99_ns": "p99 [ns]", "max_ns": "max [ns]",
    "net_median_ns": "net median [ns]", "median_ratio_to_erg": "median / ERG", "net_ratio_to_erg": "net / ERG net",
    "p99_ratio_to_erg": "p99 / ERG", "count": "per-step count",
}
LAYERS_HEADERS = {
    "enforcer": "enforcer", "kernel_median_us": "kernel [us]", "solver_internal_median_us": "solver-internal [us]",
    "python_call_median_us": "Python call [us]", "python_call_p99_us": "Python call p99 [us]",
    "kernel_share_of_call": "kernel / call", "kernel_ratio_to_erg": "kernel / ERG", "python_ratio_to_erg": "call / ERG",
}
SPLIT_HEADERS = {
    "enforcer": "enforcer", "layer": "layer", "build_median_us": "build [us]", "solve_median_us": "solve [us]",
    "solver_internal_median_us": "solver-internal [us]", "total_median_us": "total [us]", "solve_is": "solve is",
}
WORST_HEADERS = {
    "enforcer": "enforcer", "run_calls": "steps", "count": "count", "count_median": "median", "count_p99_9": "p99.9",
    "count_max": "max", "count_limit": "limit", "fallbacks": "fallbacks",
    "kernel_at_max_count_us": "kernel at max count [us]", "kernel_p99_9_us": "kernel p99.9 [us]",
    "kernel_max_us": "kernel max [us]", "python_call_max_us": "call max [us]", "per_step_ns": "per step [ns]",
    "time_at_limit_us": "at the limit [us]",
}


def _deadline_headers(deadlines: pd.DataFrame) -> dict[str, str]:
    headers = {"enforcer": "enforcer", "layer": "layer", "median_us": "median [us]", "p99_9_us": "p99.9 [us]",
               "max_us": "max [us]"}
    for column in deadlines.columns:
        if column.startswith("over_"):
            headers[column] = f"calls over {column.removeprefix('over_')}"
        if column.startswith("headroom_"):
            headers[column] = f"{column.removeprefix('headroom_')} / p99.9"
    return headers


def erg_target_sentence(kernel: pd.DataFrame, multiply_adds: int | None = None) -> str:
    """How far the ERG kernel's median is from :data:`ERG_TARGET_US`, gross and net of the floor; with
    ``multiply_adds`` (the step's fixed work, :func:`bench.timing.kernel_tables.erg_operation_count`) also the
    arithmetic rate that median implies [flop/ns] and the time one multiply-add per cycle at ``ASSUMED_GHZ``
    would take, i.e. how far the kernel is from its flop count."""
    rows = kernel.set_index("enforcer")
    if "erg" not in rows.index:
        return "No ERG kernel was timed."
    gross = float(rows.loc["erg", "median_ns"]) / 1e3
    net = float(rows.loc["erg", "net_median_ns"]) / 1e3
    verdict = "meets" if gross <= ERG_TARGET_US else "misses"
    text = (f"The ERG kernel's median is {gross:.3f} us per step ({net:.3f} us net of the pass-through floor): it "
            f"{verdict} the {ERG_TARGET_US:g} us target by {abs(ERG_TARGET_US - gross):.3f} us "
            f"({100.0 * gross / ERG_TARGET_US:.0f} % of the target).")
    if multiply_adds:
        flops = 2 * int(multiply_adds)
        bound_us = multiply_adds / (ASSUMED_GHZ * 1e3)
        text += (f" Its fixed work is {multiply_adds} multiply-adds ({flops} flops): {flops / (net * 1e3):.2f} flop/ns "
                 f"net, {net / bound_us:.1f} times the {bound_us:.3f} us of one scalar multiply-add per cycle at "
                 f"{ASSUMED_GHZ:g} GHz (the rest is the branches, divisions, square roots and memory traffic of the "
                 "row loops, not arithmetic).")
    return text


def deadline_sentences(worst: pd.DataFrame, deadlines: pd.DataFrame, deadlines_us: tuple[float, ...]) -> list[str]:
    """What the deadlines mean, from the tables: per layer the largest p99.9, the calls over each deadline,
    and for the active-set kernels the time their iteration limit allows."""
    out = []
    for layer, group in deadlines.groupby("layer", sort=False):
        worst_p = group.loc[group["p99_9_us"].idxmax()]
        over = {d: int(group[f"over_{d:g}us"].sum()) for d in deadlines_us}
        out.append(f"{layer} layer: the largest p99.9 is `{worst_p['enforcer']}`'s "
                   f"{format_value(worst_p['p99_9_us'])} us; "
                   + ", ".join(f"{n} of {int(group['calls'].sum())} timed calls over {d:g} us" for d, n in over.items())
                   + ".")
    if not worst.empty and "time_at_limit_us" in worst:
        for record in worst.dropna(subset=["time_at_limit_us"]).to_dict("records"):
            fits = [f"{d:g} us" for d in deadlines_us if record["time_at_limit_us"] <= d]
            out.append(f"`{record['enforcer']}` at its iteration limit ({format_value(record['count_limit'])} steps of "
                       f"{format_value(record['per_step_ns'])} ns): "
                       f"about {format_value(record['time_at_limit_us'])} us "
                       f"(the run's largest count was {format_value(record['count_max'])}); "
                       + (f"within {' and '.join(fits)}." if fits else "over every deadline here."))
    return out


def _total_multiply_adds(ops: pd.DataFrame) -> int | None:
    """The ``total_multiply_adds`` entry of the ERG operation table, or None."""
    match = ops.loc[ops["item"] == "total_multiply_adds", "value"] if "item" in ops else []
    return int(match.iloc[0]) if len(match) else None


def kernel_markdown(tables: Mapping[str, pd.DataFrame], metadata: Mapping[str, Any]) -> str:
    """The whole ``report.md`` of a kernel timing."""
    protocol = metadata.get("timing_protocol", {})
    kernel, layers, split = tables["kernel"], tables["layers"], tables["split"]
    worst, deadlines, ops = tables["worst_case"], tables["deadlines"], tables["erg_operations"]
    lines = [
        "# grfbench embedded cost: kernel, solver-internal and Python-call time",
        "",
        f"Generated by `{metadata.get('command', 'grfbench time --kernel')}`.",
        "",
        header_table(metadata, metadata.get("mu_s")),
        "",
        f"Replayed: {protocol.get('observations', '?')} observations of the `{protocol.get('recorded_with', '?')}` run "
        f"(evenly subsampled), {protocol.get('repetitions', '?')} repetitions, "
        f"blocks of {protocol.get('block_size', '?')}, "
        f"interleaved (the replay protocol of docs/benchmark.md); the per-run counts, the Python-call split and the "
        f"solver-internal times over {protocol.get('run_observations', '?')} observations of the run.",
        "",
        *([f"Rows: {protocol['rows']}.", ""] if protocol.get("rows") else []),
        "## Kernel layer: the compiled step, no Python",
        "",
        "Each enforcer's compiled step timed call by call inside one compiled loop over the replayed observations "
        "(`clock_gettime(CLOCK_MONOTONIC)` read from the compiled code before and after each step). The "
        "pass-through `none` (`a = K (x_r - x_p)`) is the floor: the loop, the two clock reads and reading the "
        "observation; `net` subtracts its median.",
        "",
        markdown_table(kernel[[c for c in KERNEL_HEADERS if c in kernel.columns]], KERNEL_HEADERS),
        "",
        erg_target_sentence(kernel, _total_multiply_adds(ops)),
        "",
        "## Three layers side by side",
        "",
        "Kernel: the compiled step above. Solver-internal: the time the solver reports for its own C code "
        "(OSQP `solve_time + polish_time`, DAQP `solve_time`, CasADi `t_wall_solver`; `–` where the solver reports "
        "none, e.g. OSQP through CasADi). Python call: `enforcer.command(obs)` as the control loop calls it "
        "(`grfbench time`).",
        "",
        markdown_table(layers[[c for c in LAYERS_HEADERS if c in layers.columns]], LAYERS_HEADERS),
        "",
        "## Build versus solve",
        "",
        "Kernel rows: the compiled step with a third clock read between the problem's assembly (input check, TIP "
        "rows, Hessian inverse or condensed linear term) and the solve (active set and outputs). Python-call rows: "
        "the backend's solver call timed inside `command` (`solve is`), `build` = the rest of the call; the "
        "instrumented call is slower than the clean one by the timer around the solver call.",
        "",
        markdown_table(split[[c for c in SPLIT_HEADERS if c in split.columns]], SPLIT_HEADERS),
        "",
        "## Worst case",
        "",
        "Per-step counts over the whole run: active-set steps of the compiled dual active sets, recovery passes of "
        "`erg_recover` (0: none needed, 1-4 min-norm passes, 5: the ray step toward the interior point), the "
        "iterations the other solvers report (0 throughout where a backend reports none, e.g. OSQP through CasADi, "
        "`mpc`). `per step` is the least-squares slope of the kernel's median time "
        "against its count, `at the limit` the kernel time that slope gives at the solver's iteration limit. The "
        "maxima are single calls on a shared machine: a preemption shows up there, not in the medians.",
        "",
        markdown_table(worst[[c for c in WORST_HEADERS if c in worst.columns]], WORST_HEADERS),
        "",
        "The ERG's work per step is fixed (no iteration): the multiply-adds of its row loops "
        f"({int(ops.loc[ops['item'] == 'rows_x_dimension', 'value'].iloc[0])} = rows x dimension of `J_r`):",
        "",
        markdown_table(ops, {"item": "loop", "value": "multiply-adds"}),
        "",
        "## Real-time deadlines (100 us, 1 ms)",
        "",
        "A deadline is met when every call finishes within it; a general-purpose OS preempts a process now and "
        "then (the maxima of milliseconds, `none` included), so the p99.9 and the per-path medians above are "
        "the figures an embedded build would see, the maxima what this host adds.",
        "",
        markdown_table(deadlines[[c for c in _deadline_headers(deadlines) if c in deadlines.columns]],
                       _deadline_headers(deadlines)),
        "",
        *[f"* {s}" for s in deadline_sentences(worst, deadlines, DEADLINES_US)],
        "",
    ]
    return "\n".join(lines)
