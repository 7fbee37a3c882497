"""Robustness maps (``grfbench robust``): success rates with confidence intervals over randomised trials.

:func:`make_plan` (:mod:`bench.robust.plan`) resolves the grid of one or two varied scenario keys, the
trials of every cell and their draws (:mod:`bench.randomize`, common random numbers); :func:`run_robust`
(:mod:`bench.robust.runner`) runs what is not done yet on an executor (:mod:`bench.executors`), journals
every finished batch (:mod:`bench.robust.journal`) and writes ``trials.parquet`` and ``cells.csv``
(:mod:`bench.robust.tables`, statistics in :mod:`bench.stats`) and the report (:mod:`bench.robust.report`).
"""

from .plan import Plan, make_plan
from .runner import CELLS_CSV, TRIALS_PARQUET, RobustOutcome, describe_outcome, run_robust
from .trial import TIMING_COLUMNS

__all__ = ["Plan", "make_plan", "run_robust", "RobustOutcome", "describe_outcome", "CELLS_CSV", "TRIALS_PARQUET",
           "TIMING_COLUMNS"]
