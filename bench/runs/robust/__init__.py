"""Robustness maps (``grfbench robust``): success rates with confidence intervals over randomised trials.

:func:`make_plan` (:mod:`bench.runs.robust.plan`) resolves the grid of one or two varied scenario keys, the
trials of every cell and their draws (:mod:`bench.scenario.randomize`, common random numbers); :func:`run_robust`
(:mod:`bench.runs.robust.runner`) runs what is not done yet on an executor (:mod:`bench.runs.executors`), journals
every finished batch (:mod:`bench.runs.robust.journal`) and writes ``trials.parquet`` and ``cells.csv``
(:mod:`bench.runs.robust.cells`, statistics in :mod:`bench.analysis.stats`) and the report (:mod:`bench.report.robust`).
"""

from bench.runs.robust.plan import Plan, make_plan
from bench.runs.robust.runner import CELLS_CSV, TRIALS_PARQUET, RobustOutcome, describe_outcome, run_robust
from bench.runs.robust.trial import TIMING_COLUMNS

__all__ = ["Plan", "make_plan", "run_robust", "RobustOutcome", "describe_outcome", "CELLS_CSV", "TRIALS_PARQUET",
           "TIMING_COLUMNS"]
