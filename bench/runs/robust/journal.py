"""The journal of a robustness map in progress: every finished batch of trials, one atomic file each.

``DIR/journal/<digest>.json`` holds the records of one finished task (:mod:`bench.runs.robust.trial`), written
by the command (never by a worker) the moment the task's result arrives, to a temporary name and renamed
into place: a file is complete or absent, so an interrupt or a kill loses at most the trials in flight.
When every trial is done their rows go to ``trials.parquet`` and the journal is removed; a rerun reads
both (the trials of a previous definition that still apply are reused by fingerprint).
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from bench.store.atomic import atomic_write_json

JOURNAL_DIR = "journal"
JOURNAL_FORMAT = 1


def journal_dir(out: str | Path) -> Path:
    """The journal directory of result directory ``out``."""
    return Path(out) / JOURNAL_DIR


def write_records(out: str | Path, records: Sequence[Mapping[str, Any]]) -> Path | None:
    """Write one batch of finished trial records atomically; returns the file (None for no records)."""
    if not records:
        return None
    ids = "\n".join(sorted(str(r["trial_id"]) for r in records))
    where = journal_dir(out)
    where.mkdir(parents=True, exist_ok=True)
    path = where / f"{hashlib.sha256(ids.encode('utf-8')).hexdigest()[:24]}.json"
    atomic_write_json(path, {"format": JOURNAL_FORMAT, "records": list(records)})
    return path


def read_records(out: str | Path) -> tuple[list[dict[str, Any]], list[Path]]:
    """Every record of the journal, and the files that could not be read (their trials simply rerun)."""
    records: list[dict[str, Any]] = []
    unreadable: list[Path] = []
    where = journal_dir(out)
    for path in sorted(where.glob("*.json")) if where.is_dir() else ():
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            batch = data["records"] if data.get("format") == JOURNAL_FORMAT else None
            if not isinstance(batch, list) or not all(isinstance(r, dict) and "trial_id" in r for r in batch):
                raise ValueError("not a journal file")
        except (OSError, ValueError, KeyError, AttributeError):
            unreadable.append(path)
            continue
        records.extend(batch)
    return records, unreadable


def clear(out: str | Path) -> None:
    """Remove the journal (after its records are in ``trials.parquet``)."""
    shutil.rmtree(journal_dir(out), ignore_errors=True)


def by_id(records: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Records keyed by trial id (a later record of the same id replaces an earlier one)."""
    return {str(r["trial_id"]): dict(r) for r in records}
