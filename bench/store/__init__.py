"""Result files: the summary table's declared schema, atomic writes and locks, logs, metadata and fingerprints.

* :mod:`bench.store.results`: ``summary.csv``, ``logs/*.parquet``, ``metadata.json``, written atomically;
* :mod:`bench.store.fingerprint`: the hash of everything that determines a result's numbers.
"""
