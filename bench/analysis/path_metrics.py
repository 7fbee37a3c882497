"""Path-tracking metrics of a run (issue 21; docs/harness.md "Metrics"): how well the body followed the reference
along a path, computed from the walking rows of the log alone.

The frame is the reference's own: its unit tangent ``t = v_r / |v_r|`` (held from the last row where the reference
moved, +x before it moves: turning on the spot) and the left normal ``n``. With ``e = p - p_r`` (horizontal):

* ``cross_track_rms_m``, ``cross_track_max_m``: RMS and largest ``|e . n|`` [m];
* ``heading_error_rms_deg``: RMS of ``wrap(yaw - psi_r)`` [deg], ``psi_r`` the heading reference
  (``[target] heading = "tangent"``: the tangent's direction; ``"fixed"``: 0; both plus ``yaw_rate_dps`` times the
  walking time, :func:`plant.path.path_reference`);
* ``path_progress_m``: the body's velocity along the tangent integrated over the walk, ``sum(v . t) dt`` [m];
* ``path_speed_mps``: that over the walking time [m/s].

On a straight run (``[target] path = "line"``) the cross-track error is the lateral error ``p_y - xr_py``, the heading
error the yaw, the progress the forward distance.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from bench.analysis.columns import LogTable, column, columns, n_rows
from plant.path import PathParams

PATH_METRIC_KEYS = ("cross_track_rms_m", "cross_track_max_m", "heading_error_rms_deg", "path_progress_m",
                    "path_speed_mps")
"""The keys :func:`path_metrics` returns (declared in :data:`bench.analysis.metrics.METRICS`)."""

_WITHOUT_WALKING = {"cross_track_rms_m": float("nan"), "cross_track_max_m": float("nan"),
                    "heading_error_rms_deg": float("nan"), "path_progress_m": 0.0, "path_speed_mps": float("nan")}


def reference_tangent(walk: LogTable) -> np.ndarray:
    """The reference's unit tangent (n, 2) of every walking row: ``v_r / |v_r|``, held where the reference stands."""
    v = columns(walk, ["xr_vx", "xr_vy"])
    speed = np.hypot(v[:, 0], v[:, 1])
    moving = speed > 1e-9
    tangent = np.full(v.shape, np.nan)
    tangent[moving] = v[moving] / speed[moving, None]
    return pd.DataFrame(tangent).ffill().fillna({0: 1.0, 1: 0.0}).to_numpy()


def heading_reference(walk: LogTable, tangent: np.ndarray, path: PathParams, t_walk_s: float) -> np.ndarray:
    """The heading reference ``psi_r`` (n,) [rad] of the walking rows (module docstring)."""
    base = np.arctan2(tangent[:, 1], tangent[:, 0]) if path.heading == "tangent" else np.zeros(n_rows(walk))
    return base + math.radians(path.yaw_rate_dps) * (column(walk, "time_s") - t_walk_s)


def path_metrics(walk: LogTable, scenario: Any) -> dict[str, float]:
    """The path-tracking metrics (:data:`PATH_METRIC_KEYS`) of the walking rows ``walk`` of a run of ``scenario``
    (its ``path`` (:class:`plant.path.PathParams`, a straight line if it has none), ``gait.stand_time_s`` (the
    start of walking; if it has no ``gait``, the first walking row's time) and ``control_dt_s``)."""
    if n_rows(walk) == 0:
        return dict(_WITHOUT_WALKING)
    path = getattr(scenario, "path", PathParams())
    tangent = reference_tangent(walk)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    e = columns(walk, ["p_x", "p_y"]) - columns(walk, ["xr_px", "xr_py"])
    cross = np.abs(np.sum(e * normal, axis=1))
    gait = getattr(scenario, "gait", None)
    t_walk = float(gait.stand_time_s) if gait is not None else float(column(walk, "time_s")[0])
    psi_r = heading_reference(walk, tangent, path, t_walk)
    dpsi = column(walk, "yaw_rad") - psi_r
    dpsi = dpsi - 2.0 * np.pi * np.floor((dpsi + np.pi) / (2.0 * np.pi))
    along = np.sum(columns(walk, ["v_x", "v_y"]) * tangent, axis=1)
    dt = float(scenario.control_dt_s)
    progress = float(np.sum(along) * dt)
    return {"cross_track_rms_m": float(np.sqrt(np.mean(cross * cross))), "cross_track_max_m": float(np.max(cross)),
            "heading_error_rms_deg": math.degrees(float(np.sqrt(np.mean(dpsi * dpsi)))),
            "path_progress_m": progress, "path_speed_mps": progress / (n_rows(walk) * dt)}
