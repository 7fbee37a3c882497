"""What a robustness map summarises per cell: the enforcer every other is paired with, and the cell metrics.

Declared here, below both the map's tables (:mod:`bench.runs.robust.cells`, which compute them) and its report
(:mod:`bench.report.robust`, which names them), so that the two cannot disagree.
"""

from __future__ import annotations

#: The enforcer every other is compared with, pair by pair (exact McNemar test on the same draws).
BASELINE = "none"

#: Metrics summarised per cell by median and quartiles.
CELL_METRICS: tuple[str, ...] = (
    "sliding_distance_m", "friction_limit_steps", "model_violation_steps", "speed_rmse_mps")
