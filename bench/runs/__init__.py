"""Runs of many closed loops, each written as one result directory: comparisons, sweeps, robustness maps and the
kernel-timing runs, and the executors that spread their tasks.

* :mod:`bench.runs.compare`: every enforcer on one scenario, replay timing, report (``grfbench run / compare``);
* :mod:`bench.runs.sweep`: every enforcer at every value of one parameter (``grfbench sweep``);
* :mod:`bench.runs.robust`: randomised trials on a grid, success rates with intervals (``grfbench robust``);
* :mod:`bench.runs.kernel`: ``grfbench time --kernel`` and ``grfbench scale``: record, measure, write;
* :mod:`bench.runs.executors`: serial, process pool or Dask.
"""
