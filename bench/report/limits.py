"""The report's limits table: each class of constraint the enforcers see, beside what the plant did at its limits.

A comparison whose scenario limits its actuators (``[actuators]``) or gives the enforcers rows beyond friction
(``[model] constraints``) gets a second table under its summary (docs/benchmark.md, "Limits"): per enforcer, the
model constraint at the applied command split by row class (steps below ``-1e-4 N`` and the largest violation),
and the plant-level consequence: control steps with an actuator saturated (leg force yield, rate or acceleration
limit), steps with a joint at its stop, the largest axial leg force, sliding and falls. Every column is a
declared metric of :mod:`bench.analysis.metrics` (tested), all of them in ``summary.csv``.
"""

from __future__ import annotations

import pandas as pd

from bench.report.tables import markdown_table

LIMITS_HEADERS: dict[str, str] = {
    "enforcer": "enforcer",
    "fell": "fell",
    "model_violation_steps_friction": "friction viol. steps",
    "model_violation_max_friction_N": "friction viol. max [N]",
    "model_violation_steps_unilateral": "unilateral viol. steps",
    "model_violation_max_unilateral_N": "unilateral viol. max [N]",
    "model_violation_steps_force_bound": "force-bound viol. steps",
    "model_violation_max_force_bound_N": "force-bound viol. max [N]",
    "model_violation_steps_workspace": "workspace viol. steps",
    "model_violation_max_workspace_N": "workspace viol. max [N]",
    "actuator_saturated_steps": "actuator saturated steps",
    "actuator_saturated_fraction": "saturated share of the walk",
    "joint_stop_steps": "joint-stop steps",
    "leg_force_peak_N": "leg force peak [N]",
    "sliding_distance_m": "sliding [m]",
    "distance_m": "distance [m]",
}
"""The limits table's columns (declared metrics) and their headers."""

_PLANT_LIMIT_COLUMNS = ("actuator_saturated_steps", "joint_stop_steps")
_BOUND_COLUMN = "model_violation_steps_force_bound"


def _any_positive(summary: pd.DataFrame, column: str) -> bool:
    if column not in summary.columns:
        return False
    values = pd.to_numeric(summary[column], errors="coerce")
    return bool((values > 0).any())


def has_limits(summary: pd.DataFrame, actuators_limited: bool = False) -> bool:
    """Whether a comparison's report shows the limits table: the scenario limits its actuators
    (``actuators_limited``), a run hit a plant limit, or the force-bound rows were on (the column is not all
    missing)."""
    if actuators_limited or any(_any_positive(summary, c) for c in _PLANT_LIMIT_COLUMNS):
        return True
    if _BOUND_COLUMN not in summary.columns:
        return False
    return bool(pd.to_numeric(summary[_BOUND_COLUMN], errors="coerce").notna().any())


def limits_section(summary: pd.DataFrame, actuators_limited: bool = False) -> list[str]:
    """The lines of ``### Limits`` (empty when :func:`has_limits` is false): what the columns mean, then the
    table of :data:`LIMITS_HEADERS` over the runs that completed."""
    if not has_limits(summary, actuators_limited):
        return []
    ok = summary[summary["status"] == "ok"] if "status" in summary.columns else summary
    shown = ok[[c for c in LIMITS_HEADERS if c in ok.columns]]
    out = [
        "### Limits",
        "",
        "The TIP model constraint at the applied command by row class (a step counts below -1e-4 N; `–`: the "
        "class is off), beside the plant at its limits: control steps with an actuator saturated (a leg "
        "yielding at its force limit, a joint rate or acceleration clipped), steps with a joint on its stop, "
        "the largest axial leg force over the walk (docs/plant.md 2d).",
        "",
        markdown_table(shown, LIMITS_HEADERS),
        "",
    ]
    return out
