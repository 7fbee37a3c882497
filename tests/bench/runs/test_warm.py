"""bench.runs.warm: one shortened run per enforcer, here, before local workers start; never a substituted runner."""

from __future__ import annotations

import pytest

import bench.loop.run
from bench.runs import warm
from bench.runs.executors import ProcessExecutor, SerialExecutor
from bench.scenario import load_scenario


@pytest.fixture
def harness_calls(monkeypatch):
    """The harness replaced by a recorder (what warm_cache runs: scenario and enforcer), and a fresh warmed set."""
    calls = []
    monkeypatch.setattr(bench.loop.run, "run", lambda scenario, enforcer: calls.append((scenario, enforcer)))
    monkeypatch.setattr(warm, "_WARMED", set())
    return calls


def test_one_shortened_run_per_enforcer_and_none_again(harness_calls):
    sc = load_scenario("short")
    runs = [warm.WarmRun("none", {}, sc, {"ground.mu_s": 0.4}), warm.WarmRun("none", {}, sc, {"ground.mu_s": 0.5}),
            warm.WarmRun("erg", {"alpha_r": 50.0}, sc)]
    warm.warm_cache(runs)
    assert [enforcer.name for _, enforcer in harness_calls] == ["none", "erg"]
    first, _ = harness_calls[0]
    assert first.n_steps == 1 and first.ground.mu_s == 0.4  # the trial's overrides, then the shortening
    assert harness_calls[1][1].alpha_r == 50.0
    assert warm.warm_cache(runs) == 0.0 and len(harness_calls) == 2  # warmed once per process


def test_a_substituted_runner_is_never_called(harness_calls):
    called = []
    assert warm.warm_cache([warm.WarmRun("none", {}, load_scenario("short"), runner=called.append)]) == 0.0
    assert called == [] and harness_calls == []


def test_a_failing_warm_up_is_skipped_with_a_warning(monkeypatch, capsys):
    monkeypatch.setattr(warm, "_WARMED", set())

    def broken(scenario, enforcer):
        raise RuntimeError("injected")

    monkeypatch.setattr(bench.loop.run, "run", broken)
    warm.warm_cache([warm.WarmRun("none", {}, load_scenario("short"))])
    assert warm._WARMED == set()  # tried again next time
    err = capsys.readouterr().err.splitlines()
    assert err == ["grfbench: warning: the warm-up run of none failed (RuntimeError: injected); its workers compile "
                   "its kernels themselves"]


def test_only_local_workers_share_the_cache():
    assert not SerialExecutor().shares_cache
    assert ProcessExecutor(2).shares_cache


def test_a_warm_up_keeps_a_late_event_inside_the_run(harness_calls, capsys):
    late = {"events[0].t_s": 2.48}  # a push map's drawn push time: after one walking step's end
    warm.warm_cache([warm.WarmRun("none", {}, load_scenario("push_lateral"), late)])
    assert capsys.readouterr().err == ""  # it failed (a warning line) with one walking step
    (scenario, _), = harness_calls
    assert scenario.events[0].t_s == 2.48 and scenario.events[0].end_s < scenario.duration_s
    assert scenario.n_steps == 9  # the fewest whole steps that hold it, not the scenario's 20


def test_a_warm_up_is_one_step_without_events_and_never_longer_than_the_scenario():
    assert warm.warm_scenario(load_scenario("paper")).n_steps == 1
    short = load_scenario("push_lateral").with_overrides({"run.n_steps": 8, "events[0].t_s": 2.45})
    assert short.events[0].end_s > short.duration_s  # a push may outlast the run; the warm-up stays within it
    assert warm.warm_scenario(short).n_steps == 8


def test_a_warm_up_keeps_a_randomised_push_window_inside_the_run(harness_calls, capsys):
    """A push map's scenario (``[randomize] push_t_s`` 0.125 s): the shortened run must hold the push at its latest
    drawn start too, or the scenario refuses the window and the warm-up is skipped (the workers compile)."""
    windowed = load_scenario("push_lateral").with_overrides({"randomize.push_t_s": 0.125})
    warm.warm_cache([warm.WarmRun("none", {}, windowed)])
    assert capsys.readouterr().err == ""
    (scenario, _), = harness_calls
    assert scenario.events[0].end_s + 0.125 <= scenario.duration_s
    assert scenario.n_steps == 10  # 2.6 + 0.1 + 0.125 s: ten steps after the standing phase, not the scenario's 20
