"""``grfbench scale``'s figures and ``report.md``: time against constraint rows and MPC horizon, log-log,
with the fitted exponents, and the pyramid consistency checks (:mod:`bench.timing.scaling`)."""

from __future__ import annotations

from typing import Any, Mapping

import pandas as pd

from bench.report.figures import _finish, _pyplot
from bench.report.tables import format_value, markdown_table
from bench.report.text import header_table

LAYERS = ("kernel", "python call")


def _exponent(fits: pd.DataFrame, axis: str, label: str, layer: str) -> float:
    hit = fits[(fits["axis"] == axis) & (fits["enforcer"] == label) & (fits["layer"] == layer)]
    return float(hit["exponent"].iloc[0]) if len(hit) else float("nan")


def figure_scaling(timing: pd.DataFrame, fits: pd.DataFrame, axis: str, title: str):
    """One panel per layer: median time per call [us] against rows (pyramid axis: outer solid, inner dashed)
    or against N (horizon axis), log-log, one line per enforcer with its exponent in the legend."""
    plt = _pyplot()
    data = timing[timing["axis"] == axis]
    fig, axes = plt.subplots(1, len(LAYERS), figsize=(12, 4.5), squeeze=False)
    x_col = "horizon" if axis == "horizon" else "rows"
    for ax, layer in zip(axes[0], LAYERS):
        part = data[data["layer"] == layer]
        for label, g in part.groupby("enforcer", sort=False):
            k = _exponent(fits, axis, label, layer)
            if axis == "pyramid":
                line = None
                for kind, style in (("outer", "-o"), ("inner", "--s")):
                    h = g[g["pyramid"] == kind].sort_values("rows")
                    if len(h):
                        kw = {"color": line.get_color()} if line is not None else {}
                        (line,) = ax.plot(h["rows"], h["median_us"], style, ms=4, **kw,
                                          label=f"{label} (exponent {k:.2f})" if kind == "outer" else None)
            else:
                h = g.sort_values(x_col)
                ax.plot(h[x_col], h["median_us"], "-o", ms=4, label=f"{label} (exponent {k:.2f})")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel({"horizon": "MPC horizon N", "mixed": "mixed rows per stance pair (faces, unilateral, bound)"}
                      .get(axis, "constraint rows per stance pair (MPC: per stage)"))
        ax.set_ylabel("median time per step [us]")
        ax.set_title(f"{layer} layer" + (" (solid: outer, dashed: inner)" if axis == "pyramid" else ""))
        ticks = sorted(data[x_col].dropna().unique())
        ax.set_xticks(ticks)
        ax.set_xticklabels([f"{t:g}" for t in ticks])
        if axis == "mixed":
            ax.set_xticks([], minor=True)
        ax.grid(alpha=0.3, which="both")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    return _finish(fig, title)


def _pivot(timing: pd.DataFrame, axis: str, layer: str) -> pd.DataFrame:
    part = timing[(timing["axis"] == axis) & (timing["layer"] == layer)]
    if part.empty:
        return pd.DataFrame()
    if axis in ("pyramid", "mixed"):
        part = part.assign(config=[f"{kind} {int(n)} ({int(r)} rows)" for kind, n, r in
                                   zip(part["pyramid"], part["faces"], part["rows"])])
    else:
        part = part.assign(config=[f"N = {int(n)} ({int(r)} rows)" for n, r in zip(part["horizon"], part["rows"])])
    table = part.pivot_table(index="enforcer", columns="config", values="median_us", sort=False)
    return table.reset_index()


def consistency_lines(consistency: pd.DataFrame) -> list[str]:
    """The checks in words: the nesting order of the target's violations and every ratio bound (pass or fail)."""
    target = consistency[consistency["check"] == "target violated steps"]
    order = " <= ".join(f"{r['pyramid']} {r['faces']}: {int(r['value'])}" if r["pyramid"] != "cone"
                        else f"cone: {int(r['value'])}"
                        for r in target.to_dict("records"))
    nested = bool(target["ok"].all()) if len(target) else False
    lines = [f"Target forces (the unconstrained PD, the same for every enforcer), steps violating each set: {order}: "
             + ("in the nesting order (pass)." if nested else "NOT in the nesting order (FAIL).")]
    from bench.timing.scaling import FORCE_TOL_N

    ratios = consistency[consistency["check"] == "max friction ratio"]
    checked = ratios[ratios["ok"].notna()]
    failed = checked[checked["ok"] == False]  # noqa: E712 - a column of True/False/None
    lines.append(f"Enforcers that keep their rows, commanded forces on every step within every face of the pyramid to "
                 f"{FORCE_TOL_N:g} N (hence within its friction-ratio bound `|u_t| / u_z`, the corners' radius): "
                 f"{len(checked) - len(failed)} of {len(checked)} pass"
                 + ("." if failed.empty else ", FAIL: " + ", ".join(
                     f"{r['enforcer']} {r['pyramid']} {r['faces']} "
                     f"({format_value(r['value'])} > {format_value(r['bound'])})"
                     for r in failed.to_dict("records")) + "."))
    mixed = consistency[consistency["pyramid"] == "mixed"] if "pyramid" in consistency else consistency.iloc[0:0]
    if len(mixed):
        target = mixed[mixed["check"] == "target steps beyond F_max"]
        for r in target.to_dict("records"):
            lines.append(f"Mixed rows: the target exceeds F_max on {int(r['value'])} of {int(r['bound'])} steps "
                         + ("(the bound binds on part of them: pass)." if r["ok"] else "(FAIL: none or all)."))
        kept = mixed[mixed["check"] != "target steps beyond F_max"]
        bad = kept[kept["ok"] == False]  # noqa: E712
        lines.append(f"Mixed rows, strict enforcers on every step they claim: every friction face and force-bound row "
                     f"kept to {FORCE_TOL_N:g} N: {len(kept) - len(bad)} of {len(kept)} pass"
                     + ("." if bad.empty else ", FAIL: " + ", ".join(
                         f"{r['enforcer']} {r['faces']} faces {r['check']} {format_value(r['value'])}"
                         for r in bad.to_dict("records")) + "."))
    return lines


def mixed_headline(result: Any, layer: str = "kernel", label: str = "erg") -> str:
    """The mixed axis' headline: the ERG's median at 36 mixed rows as a ratio to its 10-row median (same run)."""
    from bench.timing.scaling import mixed_ratio_table

    table = mixed_ratio_table(result.timing)
    hit = table[(table["enforcer"] == label) & (table["layer"] == layer)] if len(table) else table
    if hit.empty or "ratio_36" not in hit:
        return f"No {label} {layer}-layer time at 36 mixed rows in this run."
    r = hit.iloc[0]
    f_max = getattr(result, "force_max_N", float("nan"))
    return (f"Headline: the {label} {layer} step costs {format_value(r['median_us_36'], 3)} us (median) at 36 mixed "
            f"rows (16 outer faces, unilateral and force bound per foot, F_max = {format_value(f_max, 4)} N) against "
            f"{format_value(r['median_us_10'], 3)} us at the paper's 10 rows in the same run: "
            f"{format_value(r['ratio_36'], 3)} x.")


def _mixed_lines(result: Any, figures: Mapping[str, str]) -> list[str]:
    from bench.timing.scaling import mixed_ratio_table

    table = mixed_ratio_table(result.timing)
    if table.empty:
        return []
    f_max = getattr(result, "force_max_N", float("nan"))
    headers = {"enforcer": "enforcer", "layer": "layer", "median_us_10": "10 rows (paper) [us]",
               "median_us_12": "12 mixed [us]", "ratio_12": "x 10-row", "median_us_20": "20 mixed [us]",
               "ratio_20": "x 10-row", "median_us_36": "36 mixed [us]", "ratio_36": "x 10-row"}
    headers = {k: v for k, v in headers.items() if k in table}
    return [
        "## Mixed rows (friction faces, unilateral, force bound)",
        "",
        "The same observations with the outer pyramids of 4, 8 and 16 faces and the force bound "
        "`F_max - n_leg . u >= 0` on: 12, 20 and 36 rows per stance pair of three kinds (faces + unilateral + bound "
        f"per foot). F_max = {format_value(f_max, 4)} N, the median over the observations of the target's largest TIP "
        "axial stance force (the bound binds the target on about half the steps). Each median against the same "
        "enforcer's median in the same layer at the paper's 10 rows (4 outer faces, no bound) of this run:",
        "",
        markdown_table(table[list(headers)], headers),
        "",
        mixed_headline(result),
        "",
        *([f"![Mixed rows]({figures['mixed']})", ""] if "mixed" in figures else []),
    ]


def scaling_markdown(result: Any, metadata: Mapping[str, Any], figures: Mapping[str, str]) -> str:
    """The whole ``report.md`` of a ``grfbench scale`` run."""
    protocol = metadata.get("timing_protocol", {})
    timing, fits, consistency = result.timing, result.fits, result.consistency
    ratios = consistency[consistency["check"] == "max friction ratio"].pivot_table(
        index="enforcer", columns=["pyramid", "faces"], values="value", sort=False)
    ratios.columns = [f"{kind} {n}" for kind, n in ratios.columns]
    bounds = consistency[consistency["check"] == "max friction ratio"].drop_duplicates(["pyramid", "faces"])
    lines = [
        "# grfbench scaling: cost against constraint rows and MPC horizon",
        "",
        f"Generated by `{metadata.get('command', 'grfbench scale')}`.",
        "",
        header_table(metadata, metadata.get("mu_s")),
        "",
        f"Replayed: {protocol.get('observations', '?')} observations of the `{protocol.get('recorded_with', '?')}` run "
        f"(four-face pyramid), {protocol.get('repetitions', '?')} repetitions, blocks of "
        f"{protocol.get('block_size', '?')}, interleaved within each configuration. "
        "Pyramid axis: the same observations "
        "with 4, 8 and 16 faces per foot, outer and inner (`governors.tip.pyramid_faces`: face normals and face "
        "coefficient), 10, 18 and 34 rows per stance pair (the MPC: per stage). Horizon axis: the MPC's N, "
        "10 N rows and 3 N variables. Exponent: the slope of log(median) against log(rows) or log(N).",
        "",
        "## Fitted exponents",
        "",
        markdown_table(fits, {"axis": "axis", "enforcer": "enforcer", "layer": "layer", "against": "against",
                              "exponent": "exponent", "points": "points"}),
        "",
    ]
    for axis, name in (("pyramid", "Constraint rows"), ("horizon", "MPC horizon")):
        if axis in figures:
            lines += [f"## {name}", "", f"![{name}]({figures[axis]})", ""]
        for layer in LAYERS:
            table = _pivot(timing, axis, layer)
            if not table.empty:
                lines += [f"Median time per step [us], {layer} layer:", "", markdown_table(table), ""]
    lines += _mixed_lines(result, figures)
    lines += [
        "## Consistency across pyramids",
        "",
        *[f"* {s}" for s in consistency_lines(consistency)],
        "",
        "Largest commanded friction ratio per pyramid (every enforcer; the literal `erg` is not expected to keep "
        "its rows on every step, docs/erg.md):",
        "",
        markdown_table(ratios.reset_index()),
        "",
        "Bounds: " + ", ".join(f"{r['pyramid']} {r['faces']}: {format_value(r['bound'], 4)}"
                               for r in bounds.to_dict("records"))
        + ".",
        "",
    ]
    return "\n".join(lines)


__all__ = ["figure_scaling", "scaling_markdown", "consistency_lines", "mixed_headline", "LAYERS"]
