"""Running a map: a trial that failed is run again by a rerun (never journalled as done), and the result is the
map a run without the failure gives."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from bench.analysis.metrics import SUMMARY_KEYS
from bench.loop.enforcers import EnforcerSpec
from bench.runs import robust
from bench.runs.robust import journal
from bench.runs.robust.cells import records_from_frame
from bench.scenario import load_scenario

RANDOM = {"randomize.com_offset_m": [0.0, 0.03, 0.0]}
FAILURES: dict[tuple[str, float], int] = {}
"""(enforcer, mu_s) -> how many more of its trials raise MemoryError (then they run)."""
CALLS: list[str] = []


@dataclass(frozen=True)
class FakeResult:
    summary: dict
    wall_time_s: float


def flaky_run(scenario, enforcer):
    """A closed loop in microseconds that fails, as a crowded machine's MemoryError would, where :data:`FAILURES`
    says."""
    CALLS.append(enforcer.name)
    where = (enforcer.name, round(float(scenario.ground.mu_s), 6))
    if FAILURES.get(where, 0) > 0:
        FAILURES[where] -= 1
        raise MemoryError("injected: the machine ran short")
    dy = float(scenario.initial_com_offset_m[1])
    summary = {key: math.nan for key in SUMMARY_KEYS}
    summary.update(fell=abs(dy) > 0.1 * scenario.ground.mu_s, fell_reason="", sliding_distance_m=abs(dy) * 10,
                   friction_limit_steps=0, model_violation_steps=0, speed_rmse_mps=abs(dy), compute_median_us=1.0)
    return FakeResult(summary, 0.001)


def _plan():
    scenario = load_scenario("short").with_overrides(RANDOM)
    return robust.make_plan(scenario=scenario, scenario_arg="short", overrides=RANDOM, vary=["ground.mu_s=0.1,0.2"],
                            enforcers=[EnforcerSpec("none", "none"), EnforcerSpec("erg", "erg")], trials=3,
                            runner=flaky_run)


def _tables(out):
    trials = pd.read_parquet(out / robust.TRIALS_PARQUET).drop(columns=list(robust.TIMING_COLUMNS))
    return trials, (out / robust.CELLS_CSV).read_text()


def test_failed_trials_run_again_on_a_rerun_and_give_the_map_without_failures(tmp_path):
    FAILURES.clear()
    robust.run_robust(_plan(), tmp_path / "ref", figures=False)
    FAILURES.update({("erg", 0.2): 3})
    out = tmp_path / "R"
    first = robust.run_robust(_plan(), out, figures=False, batch=2)
    assert (first.ran, first.failed) == (12, 3)
    report = (out / "report.md").read_text()
    CALLS.clear()
    second = robust.run_robust(_plan(), out, figures=False)
    assert (second.ran, second.reused, second.failed) == (3, 9, 0) and CALLS == ["erg"] * 3
    assert (first.retried, second.retried) == (0, 3)
    assert "3 of 12 trials failed to run" in report
    assert "run the command again to retry them" in robust.describe_outcome(first, out)
    assert "(3 of them failed before)" in robust.describe_outcome(second, out)
    reference, rerun = _tables(tmp_path / "ref"), _tables(out)
    pd.testing.assert_frame_equal(reference[0], rerun[0])
    assert reference[1] == rerun[1]
    CALLS.clear()
    assert robust.run_robust(_plan(), out, figures=False).ran == 0 and CALLS == []


def test_a_journalled_failure_never_hides_the_same_trial_that_ran(tmp_path):
    FAILURES.clear()
    out = tmp_path / "R"
    FAILURES.update({("none", 0.1): 3})
    robust.run_robust(_plan(), out, figures=False)
    plan = _plan()
    assert robust.run_robust(plan, out, figures=False).ran == 3  # the three failed run again: now all are ok
    records = records_from_frame(pd.read_parquet(out / robust.TRIALS_PARQUET))
    stale = [{**r, "status": "failed", "error": "MemoryError: old", "summary": {}} for r in records.values()]
    written = journal.write_records(out, stale)  # a stale failure of every trial beside the table, read last:
    written.rename(written.with_name("zzzz-last.json"))  # journal files are read in name order
    CALLS.clear()
    again = robust.run_robust(plan, out, figures=False)
    assert (again.ran, again.failed) == (0, 0) and CALLS == []
