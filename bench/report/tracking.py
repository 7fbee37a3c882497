"""The report's path-tracking table: how each enforcer followed a curved reference (issue 21).

A comparison whose scenario steers (``[target] path`` other than the straight line, a lateral speed or a yaw rate;
:attr:`plant.path.PathParams.steering`) gets this table under its summary: per enforcer, the cross-track error (RMS
and largest), the heading error, the progress along the path and the mean speed along it, beside the sliding and
the friction constraint's binding (:mod:`bench.analysis.path_metrics`). Every column is a declared metric of
:mod:`bench.analysis.metrics` (tested), all of them in ``summary.csv``.
"""

from __future__ import annotations

import pandas as pd

from bench.report.tables import markdown_table

PATH_HEADERS: dict[str, str] = {
    "enforcer": "enforcer",
    "fell": "fell",
    "cross_track_rms_m": "cross-track RMS [m]",
    "cross_track_max_m": "cross-track max [m]",
    "heading_error_rms_deg": "heading error RMS [deg]",
    "path_progress_m": "progress along the path [m]",
    "path_speed_mps": "speed along the path [m/s]",
    "friction_limit_steps": "friction-limit steps",
    "sliding_distance_m": "sliding [m]",
}
"""The path table's columns (declared metrics) and their headers."""


def path_section(summary: pd.DataFrame, steering: bool) -> list[str]:
    """The lines of ``### Following the path`` (empty unless the scenario ``steering``): what the columns mean, then
    the table of :data:`PATH_HEADERS` over the runs that completed."""
    if not steering:
        return []
    ok = summary[summary["status"] == "ok"] if "status" in summary.columns else summary
    shown = ok[[c for c in PATH_HEADERS if c in ok.columns]]
    return [
        "### Following the path",
        "",
        "The body against the reference along the path, in the reference's frame (its tangent and normal): the "
        "cross-track error, the yaw minus the heading reference, the body's velocity along the tangent "
        "integrated (progress) and over the walking time (docs/gait.md, \"Paths and heading\").",
        "",
        markdown_table(shown, PATH_HEADERS),
        "",
    ]
