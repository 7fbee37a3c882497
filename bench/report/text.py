"""The report's text: ``report.md`` (in the manner of qpbenchmark's reports) from the tables and the metadata.

Nothing here is specific to one scenario: what a report says about its scenario comes from the scenario
recorded in the metadata (its ``[report]`` table: ``notes``, ``unbound_note``; its ground parameters, for
what the friction columns measure) or from the results (whether the constraint bound).
"""

from __future__ import annotations

import tomllib
from typing import Any, Mapping, Sequence

import pandas as pd

from bench.loop.enforcers import REFERENCE_ENFORCER
from bench.report.limits import limits_section
from bench.report.tables import SUMMARY_HEADERS, SWEEP_METRICS, TIMING_HEADERS, format_value, markdown_table
from bench.report.tracking import path_section
from bench.scenario import Scenario
from bench.store.files import SWEEP_CSV
from plant.exceptions import InputError
from plant.params import GroundParams


def provenance_rows(metadata: Mapping[str, Any]) -> list[tuple[str, str]]:
    """The first rows of every report's header (name, value): version, date, CPU, revision, Python."""
    return [
        ("grfbench version", metadata.get("grfbench_version", "unknown")),
        ("Date (UTC)", metadata.get("date_utc", "unknown")),
        ("CPU", f"{metadata.get('cpu', 'unknown')} ({metadata.get('cpu_count', '?')} logical cores)"),
        ("Git revision", metadata.get("git_revision", "unknown")),
        ("Python", metadata.get("python", "unknown")),
    ]


def header_table(metadata: Mapping[str, Any], mu_s: float | None) -> str:
    """The report's header: version, date, machine, revision, scenario, plant, overrides, package versions."""
    packages = metadata.get("packages", {})
    scenario = scenario_of(metadata)
    mujoco = scenario is not None and scenario.plant_backend == "mujoco"
    rows = provenance_rows(metadata) + [
        ("Platform", metadata.get("platform", "unknown")),
        ("Scenario", f"`{metadata.get('scenario', '?')}`" + (f" (mu_s = {mu_s:g})" if mu_s is not None else "")),
        ("Plant", "MuJoCo (docs/mujoco.md)" if mujoco else "HROM (docs/plant.md)"),
    ]
    overrides = metadata.get("overrides") or {}
    if overrides:
        rows.append(("Overrides", ", ".join(f"`{k}={v}`" for k, v in overrides.items())))
    rows += [(name, version) for name, version in packages.items()]
    lines = ["| | |", "|:--|:--|"] + [f"| {k} | {str(v).replace('|', '/')} |" for k, v in rows]
    return "\n".join(lines)


KNOWN_LIMITATIONS = (
    "Timings were taken on the machine named in the header, which may be shared and loaded: "
    "absolute microseconds vary between runs; the ratios of the fair-timing table, measured "
    "interleaved in one process, are the robust figures.",
    "Per-call times include the Python call overhead and the enforcer's own wrapper code "
    "(building the constraint rows, copying arrays), not only the solver; the solver-internal "
    "time is in `solver_internal_median_us` of summary.csv where the solver reports it.",
    "In-loop times (summary table) come from different closed loops, one per enforcer; only "
    "the replayed timing feeds every enforcer the same observations. The replayed sequence "
    "is the reference enforcer's run (the ERG's when it is available), subsampled evenly "
    "when longer than the replay cap, so every enforcer is timed on states the ERG produced.",
    "The model constraint values (`h_r`, `h_w`) are those of the TIP model, computed by the "
    "harness for every enforcer alike; the actual violation is measured on the plant's "
    "contact forces, which the TIP model does not describe exactly (leg dynamics, compliant "
    "ground, four-foot phases).",
    "The plant is the paper's HROM (massless legs, compliant ground, Stribeck friction), or with "
    "`[plant] backend = \"mujoco\"` the same robot on MuJoCo (docs/mujoco.md); results say nothing about "
    "a real robot.",
    "Almost all actual-violation steps are the `u_z >= u_min` row in the first milliseconds after a "
    "touchdown, while the new stance foot's normal force builds up; they occur alike for every enforcer and "
    "are not friction-pyramid violations. Compare `sliding` and `friction-limit steps` for the friction side.",
)

def scenario_of(metadata: Mapping[str, Any]) -> Scenario | None:
    """The scenario recorded in the metadata (``scenario_toml``, resolved), or None when absent or unreadable."""
    text = str(metadata.get("scenario_toml", "") or "")
    if not text:
        return None
    try:
        return Scenario.from_dict(tomllib.loads(text), source="metadata.json scenario_toml")
    except (tomllib.TOMLDecodeError, InputError):
        return None


def _value(number: float | None, unit: str, digits: int = 6) -> str:
    """`` = 8e+04 N/m`` style suffix for a named parameter, '' when unknown."""
    return "" if number is None else f" = {number:.{digits}g} {unit}"


def contact_model_note(ground: GroundParams | None, plant_backend: str = "hrom") -> str:
    """What the friction columns measure under the plant's friction law, with the ground's own values.

    ``ground``: the scenario's ground parameters (None, unknown: the default law, stick-slip, without values);
    ``plant_backend``: ``"mujoco"`` for the MuJoCo plant (its own contact model).
    """
    if plant_backend == "mujoco":
        return (
            "The plant is MuJoCo (docs/mujoco.md): the same robot, controller and enforcers, MuJoCo's own contact "
            f"(soft normal, elliptic Coulomb cone of radius `mu_s`{'' if ground is None else f' = {ground.mu_s:g}'}, "
            "noslip). `sliding` is the distance the contact points of loaded stance feet (`u_z >= u_min`) moved over "
            "the floor; a stance foot slides when its contact point moves faster than 1 mm/s while loaded. The cone "
            "is isotropic, so the per-axis `max friction ratio` stays at or below `mu_s` even when a foot slides; "
            "`actual violation` steps are then the `u_min` row only."
        )
    if ground is not None and ground.model == "regularised":
        below = "" if ground is None else f" ({100.0 * (1.0 - ground.mu_c / ground.mu_s):.3g} % below `mu_s u_z`)"
        return (
            "The plant's friction sign is regularised (`tanh(v / v_eps)`"
            f"{'' if ground is None else ', `v_eps`' + _value(ground.v_eps, 'm/s')}, "
            "the first milestone's model, kept for "
            "reproducing earlier figures; docs/plant.md 2). Two consequences: a stance foot under any tangential "
            "load creeps at a few mm/s, so `foot motion` and `sliding` are never zero (under this law `sliding` is "
            "the loaded stance feet's horizontal path: creep included); and the plant's tangential force saturates "
            f"near `mu_c u_z`{below}, so an excess friction demand shows up as sliding, not as a "
            "friction ratio above `mu_s`. `friction-limit steps` counts steps with a loaded stance foot faster than "
            "`v_eps` along an axis."
        )
    return (
        "The plant's friction is stick-slip (docs/plant.md 2b): a foot below the static limit `mu_s u_z` "
        f"sticks to an anchor point through a stiff pad (`k_t`{_value(None if ground is None else ground.k_t, 'N/m')}, "
        f"`d_t`{_value(None if ground is None else ground.d_t, 'N s/m', 4)}, not in the paper; the report's metrics "
        "change little with `k_t`, docs/plant.md 2b), so it does not creep. `sliding` is the distance the "
        "anchors of loaded stance feet (`u_z >= u_min`) were dragged over the ground: real sliding. "
        "`friction-limit steps` counts control steps where a loaded stance foot slides (the plant-level "
        "friction violation); `max friction ratio` is the largest actual `max(|u_x|, |u_y|)/u_z` of a loaded "
        "stance foot (at most `mu_s` while sticking; a sliding foot adds the viscous term). `scuff` is the "
        "anchor drag of every other foot on the ground (touchdown below `u_min`, swing feet still touching at "
        "lift-off), the same for every enforcer up to the gait. `foot motion` is the earlier `slip` metric, the "
        "stance feet's horizontal speed integrated over time: it also counts the pads' elastic motion and "
        "touchdown scuffs, so it is never zero."
    )


def binding_note(summary: pd.DataFrame, unbound_note: str = "") -> list[str]:
    """One paragraph saying whether the model constraint bound at all (read off the ``none`` run).

    ``unbound_note`` (the scenario's ``[report] unbound_note``) is added when it never bound: how to make it bind.
    """
    rows = summary[(summary["enforcer"] == "none") & (summary["status"] == "ok")]
    if rows.empty or "model_violation_steps" not in rows.columns:
        return []
    steps = int(rows["model_violation_steps"].iloc[0])
    if steps == 0:
        text = ("**The constraint never binds here.** Without enforcement (`none`) the target reference never "
                "violates the TIP model constraint, so no enforcer has anything to enforce: their runs coincide up "
                "to solver tolerance, and only their cost differs.")
        return [f"{text} {unbound_note}".rstrip(), ""]
    return [
        f"Without enforcement (`none`) the target violates the TIP model constraint on {steps} control steps "
        f"(largest violation {format_value(float(rows['model_violation_max_N'].iloc[0]))} N): "
        "the enforcers have work to do.",
        "",
    ]


def build_markdown(
    *,
    metadata: Mapping[str, Any],
    summary: pd.DataFrame,
    timing: pd.DataFrame | None,
    figures: Sequence[tuple[str, str, str]] | None,
    mu_s: float | None,
    sweep: pd.DataFrame | None = None,
    sweep_parameter: str | None = None,
    timing_protocol: Mapping[str, Any] | None = None,
    animation: Sequence[str] = (),
) -> str:
    """The text of ``report.md``. ``figures`` lists ``(section title, file name, caption)``; None: skipped;
    ``animation``: the lines linking the result's animations (:func:`bench.report.animate.report_block`)."""
    scenario = scenario_of(metadata)
    kind = "sweep" if sweep is not None else "comparison"
    out = [f"# grfbench {kind}: scenario `{metadata.get('scenario', '?')}`", ""]
    command = metadata.get("command")
    if command:
        out += [f"Generated by `{command}`; do not edit by hand.", ""]
    out += [header_table(metadata, mu_s), ""]
    out += _contents(sweep is not None, timing is not None)
    out += ["## Summary", ""]
    if sweep is None:
        out += _summary_section(summary, scenario)
    else:
        out += _sweep_section(sweep, sweep_parameter)
    if timing is not None:
        out += _timing_section(timing, dict(timing_protocol or {}))
    out += ["## Figures", ""]
    if figures is None:
        out += ["(figures skipped: run `grfbench report DIR` to draw them)", ""]
    for section, name, caption in figures or ():
        out += [f"### {section}", "", f"![{caption}](figures/{name})", "", caption, ""]
    out += list(animation)
    out += ["## Known limitations", ""]
    contact = contact_model_note(scenario.ground if scenario is not None else None,
                                 scenario.plant_backend if scenario is not None else "hrom")
    out += [f"* {text}" for text in KNOWN_LIMITATIONS + (contact,)] + [""]
    out += _scenario_section(metadata.get("scenario_toml", ""))
    return "\n".join(out)


def _contents(has_sweep: bool, has_timing: bool) -> list[str]:
    """``## Contents``: a link to each section."""
    sections = ["Summary"] + (["Sweep"] if has_sweep else [])
    sections += ["Fair timing (replayed observations)"] if has_timing else []
    sections += ["Figures", "Known limitations", "Scenario file"]
    links = [f"* [{s}](#{s.lower().replace(' ', '-').replace('(', '').replace(')', '')})" for s in sections]
    return ["## Contents", ""] + links + [""]


def _summary_section(summary: pd.DataFrame, scenario: Scenario | None) -> list[str]:
    """The body of ``## Summary`` of a comparison: what the columns mean, the table, the scenario's notes and the
    failed runs."""
    out = [
        "One closed-loop run per enforcer on the same scenario. Model violation: control steps where the "
        "TIP model constraint at the applied command is negative (`min h_w < 0`); actual violation: steps "
        "where a stance foot's plant GRF leaves the friction pyramid or carries less than `u_min`; sliding: "
        "distance loaded stance feet slid over the ground; friction-limit steps: steps where a loaded stance "
        "foot slides (what each friction column measures: Known limitations). In-loop times are per enforcer call "
        "inside each enforcer's own closed loop (see the fair timing below for the like-for-like figures); the "
        "`loop` column says which loop ran it: `compiled` (the compiled episode: the time of the compiled step "
        "alone, read from compiled code, no Python call) or `python` (the `enforcer.command` call, Python and "
        "`Command` included), so the two kinds of row are not comparable (docs/harness.md, \"The two loops\"). "
        "All columns are in `summary.csv`.",
        "",
    ]
    shown = summary[[c for c in SUMMARY_HEADERS if c in summary.columns]]
    out += [markdown_table(shown, SUMMARY_HEADERS), ""]
    out += limits_section(summary, scenario is not None and scenario.actuators is not None)
    out += path_section(summary, scenario is not None and scenario.path.steering)
    out += binding_note(summary, scenario.unbound_note if scenario is not None else "")
    for note in scenario.report_notes if scenario is not None else ():
        out += [note, ""]
    failed = summary[summary["status"] != "ok"]
    if len(failed):
        out += ["Failed runs (recorded, the others went on):", ""]
        out += [f"* `{r.enforcer}`: {r.error}" for r in failed.itertuples()] + [""]
    return out


def _sweep_section(sweep: pd.DataFrame, sweep_parameter: str | None) -> list[str]:
    """The body of ``## Summary`` of a sweep and ``## Sweep``: one table per metric of :data:`SWEEP_METRICS`
    (a row per value, a column per enforcer), and the failed cases."""
    out = [f"{len(sweep)} cases: every enforcer at every value of `{sweep_parameter}`. All columns are in "
           f"`{SWEEP_CSV}`.", ""]
    out += ["## Sweep", ""]
    for metric, label in SWEEP_METRICS.items():
        label = label[0].upper() + label[1:]
        pivot = sweep.pivot_table(index=sweep_parameter, columns="enforcer", values=metric, aggfunc="first",
                                  dropna=False)
        pivot = pivot[[e for e in dict.fromkeys(sweep["enforcer"]) if e in pivot.columns]].reset_index()
        out += [f"### {label}", "", markdown_table(pivot), ""]
    failed = sweep[sweep["status"] != "ok"]
    if len(failed):
        out += ["Failed cases:", ""]
        out += [f"* `{r.enforcer}` at {sweep_parameter} = {format_value(getattr(r, sweep_parameter))}: {r.error}"
                for r in failed.itertuples()] + [""]
    return out


def _timing_section(timing: pd.DataFrame, p: Mapping[str, Any]) -> list[str]:
    """``## Fair timing (replayed observations)``: the protocol ``p``, the table and the enforcers that failed."""
    out = ["## Fair timing (replayed observations)", ""]
    out += [
        "The headline performance result. The observation sequence of one run "
        + (f"(the `{p.get('recorded_with')}` run, " if p.get("recorded_with") else "(")
        + f"{p.get('observations', '?')} observations) was fed to every enforcer in this one process, "
        f"interleaved in blocks of {p.get('block_size', '?')} observations, {p.get('repetitions', '?')} repetitions, "
        "each call timed alone (`perf_counter_ns`), garbage collector off inside blocks, after one untimed "
        f"warm-up block per enforcer. Ratios are to the `{p.get('recorded_with', REFERENCE_ENFORCER)}` median / p99.",
        "",
    ]
    out += [markdown_table(timing[[c for c in TIMING_HEADERS if c in timing.columns]], TIMING_HEADERS), ""]
    bad = timing[timing["status"] != "ok"]
    if len(bad):
        out += [f"* `{r.enforcer}` failed during the replay: {r.error}" for r in bad.itertuples()] + [""]
    return out


def _scenario_section(toml_text: str) -> list[str]:
    """``## Scenario file``: the recorded scenario TOML, folded."""
    out = ["## Scenario file", ""]
    if toml_text:
        out += ["<details><summary>scenario TOML</summary>", "", "```toml", toml_text.rstrip(), "```", "",
                "</details>", ""]
    else:
        out += ["(not recorded)", ""]
    return out

