"""Result files: the summary table's declared schema, atomic writes and locks, logs, metadata and fingerprints.

* :mod:`bench.store.files`: the names of a result directory's files;
* :mod:`bench.store.summary`: ``summary.csv``, its declared columns and :class:`~bench.store.summary.ResultsTable`;
* :mod:`bench.store.atomic`: atomic files and directories, the output lock, output-directory checks;
* :mod:`bench.store.logs`: ``logs/*.parquet`` and the checked readers of the stored tables;
* :mod:`bench.store.columns`: the stored tables' typed columns and their error;
* :mod:`bench.store.metadata`: ``metadata.json``, what produced a result (versions, CPU, git revision);
* :mod:`bench.store.fingerprint`: the hash of everything that determines a result's numbers.
"""
