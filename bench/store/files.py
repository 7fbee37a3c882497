"""The files of a result directory, by name: one place that says what a grfbench output holds.

A result directory (the ``--out`` of ``grfbench compare``, ``sweep``, ``time``) holds :data:`METADATA_FILE`
(:mod:`bench.store.metadata`: what produced it; its presence marks the directory as a grfbench output) and, by
command, :data:`SUMMARY_CSV` (:class:`bench.store.summary.ResultsTable`), ``logs/<enforcer>.parquet``
(:func:`bench.store.logs.write_log`), :data:`TIMING_CSV` and :data:`TIMING_SAMPLES` (the replay timing, read by
:func:`bench.store.logs.read_timing_csv`) and :data:`SWEEP_CSV` (a sweep's table).
"""

from __future__ import annotations

#: Marker file that identifies a directory written by grfbench (safe to replace wholesale).
METADATA_FILE = "metadata.json"

#: The other files of a result directory: the summary table, the replay table and its samples, a sweep's table.
SUMMARY_CSV = "summary.csv"
TIMING_CSV = "timing.csv"
TIMING_SAMPLES = "timing_samples.parquet"
SWEEP_CSV = "sweep.csv"
