"""What a closed-loop log says: its schema, the per-run summary metrics, the statistics of robustness maps.

* :mod:`bench.analysis.schema`: the per-control-step log columns, declared once;
* :mod:`bench.analysis.metrics`: a run's summary (``summary.csv`` columns) from its log;
* :mod:`bench.analysis.stats`: binomial intervals, the exact McNemar test, quantiles, the 50 % crossing;
* :mod:`bench.analysis.maps`: what a robustness map summarises per cell.
"""
