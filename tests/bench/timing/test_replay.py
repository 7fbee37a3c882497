"""bench/timing/replay.py: the fair (replay) timer feeds the same sequence to every enforcer, interleaved."""

from __future__ import annotations

import gc
import time

import numpy as np
import pytest

from bench.timing.replay import replay_timing, subsample, synthetic_observations, timing_table
from governors.base import Command
from governors.none import NoEnforcer
from plant.exceptions import InputError


class Recorder(NoEnforcer):
    """Records what it is fed: resets and the times of the observations, plus a shared event list."""

    def __init__(self, label: str, events: list):
        self.label = label
        self.events = events
        self.resets: list[float] = []
        self.seen: list[float] = []
        self.gc_enabled_in_calls: set[bool] = set()

    def reset(self, obs):
        self.resets.append(obs.time_s)
        self.seen.append("reset")

    def command(self, obs):
        self.seen.append(obs.time_s)
        self.events.append(self.label)
        self.gc_enabled_in_calls.add(gc.isenabled())
        return super().command(obs)


class BusyWait(NoEnforcer):
    """Spins for a fixed time per call."""

    def __init__(self, spin_s: float):
        self.spin_s = spin_s

    def command(self, obs):
        end = time.perf_counter() + self.spin_s
        while time.perf_counter() < end:
            pass
        return Command(a=np.zeros(3))


def test_timing_table_statistics_match_numpy_and_ratios_are_to_the_reference():
    erg = np.array([1000, 2000, 3000, 4000, 100000], dtype=np.int64)
    qp = 10 * erg
    table = timing_table({"erg": erg, "qp": qp}, reference="erg").set_index("enforcer")
    assert table.loc["erg", "median_us"] == pytest.approx(3.0)
    assert table.loc["qp", "median_us"] == pytest.approx(30.0)
    assert table.loc["qp", "p99_us"] == pytest.approx(np.percentile(qp, 99) / 1e3)
    assert table.loc["qp", "max_us"] == pytest.approx(1000.0)
    assert table.loc["qp", "median_ratio_to_ref"] == pytest.approx(10.0)
    assert table.loc["qp", "p99_ratio_to_ref"] == pytest.approx(10.0)
    assert table.loc["erg", "median_ratio_to_ref"] == pytest.approx(1.0)
    no_ref = timing_table({"qp": qp}, reference="erg")
    assert np.isnan(no_ref.loc[0, "median_ratio_to_ref"])


def test_every_enforcer_sees_the_whole_sequence_in_order_every_repetition():
    obs = synthetic_observations(230)
    events: list = []
    made = {}

    def factory(label):
        def make():
            made[label] = Recorder(label, events)
            return made[label]

        return make

    result = replay_timing(obs, {"erg": factory("erg"), "qp": factory("qp")}, repetitions=3, block_size=40, warmup=7)
    times = [o.time_s for o in obs]
    for label in ("erg", "qp"):
        rec = made[label]
        assert rec.resets == [obs[0].time_s] * 4  # warm-up reset + one per repetition
        warm = rec.seen[: 1 + 7]
        assert warm == ["reset"] + times[:7]
        rest = rec.seen[8:]
        assert rest == (["reset"] + times) * 3
        assert result.call_ns[label].shape == (3 * len(obs),)
        assert np.all(result.call_ns[label] > 0)
    assert result.n_observations == 230 and result.repetitions == 3 and result.errors == {}


def test_blocks_are_interleaved_with_rotating_order():
    obs = synthetic_observations(120)
    events: list = []
    labels = ("a", "b", "c")
    replay_timing(obs, {k: (lambda k=k: Recorder(k, events)) for k in labels}, repetitions=1, block_size=20, warmup=0)
    runs = [events[i] for i in range(0, len(events), 20)]  # one entry per (block, enforcer) turn
    assert all(len(set(events[i : i + 20])) == 1 for i in range(0, len(events), 20))
    firsts = runs[::3]
    assert firsts == ["a", "b", "c", "a", "b", "c"]  # the order rotates from block to block
    assert len(runs) == 6 * 3


def test_gc_is_off_inside_timing_blocks_and_restored_after():
    events: list = []
    rec = {}

    def make():
        rec["r"] = Recorder("erg", events)
        return rec["r"]

    assert gc.isenabled()
    replay_timing(synthetic_observations(50), {"erg": make}, repetitions=1, block_size=10, warmup=0)
    assert rec["r"].gc_enabled_in_calls == {False}
    assert gc.isenabled()


class HeapWatcher(NoEnforcer):
    """Records, at every call, how many objects are frozen and leaves one reference cycle behind."""

    def __init__(self):
        self.frozen_in_calls: set[int] = set()

    def command(self, obs):
        self.frozen_in_calls.add(gc.get_freeze_count())
        cycle: list = []
        cycle.append(cycle)  # garbage only the collector frees
        return super().command(obs)


def test_the_heap_is_frozen_during_the_replay_and_unfrozen_after():
    watcher = HeapWatcher()
    assert gc.get_freeze_count() == 0
    replay_timing(synthetic_observations(60), {"erg": lambda: watcher}, repetitions=2, block_size=10, warmup=0)
    assert min(watcher.frozen_in_calls) > 0  # the long-lived heap left the collector's view
    assert gc.get_freeze_count() == 0 and gc.isenabled()


def test_the_heap_is_unfrozen_when_an_interrupt_ends_the_replay():
    class Interrupting(NoEnforcer):
        def command(self, obs):
            if obs.time_s > 0.02:
                raise KeyboardInterrupt
            return super().command(obs)

    with pytest.raises(KeyboardInterrupt):
        replay_timing(synthetic_observations(60), {"erg": Interrupting}, repetitions=1, block_size=10, warmup=0)
    assert gc.get_freeze_count() == 0 and gc.isenabled()


def test_someone_elses_frozen_objects_stay_frozen():
    gc.freeze()
    try:
        replay_timing(synthetic_observations(30), {"erg": NoEnforcer}, repetitions=1, block_size=10, warmup=0)
        assert gc.get_freeze_count() > 0  # not unfrozen by the replay (a few may have been freed since)
    finally:
        gc.unfreeze()


def test_without_disable_gc_nothing_is_frozen():
    watcher = HeapWatcher()
    replay_timing(synthetic_observations(30), {"erg": lambda: watcher}, repetitions=1, block_size=10, warmup=0,
                  disable_gc=False)
    assert watcher.frozen_in_calls == {0}


def test_a_slower_enforcer_is_measured_slower_by_about_its_cost():
    obs = synthetic_observations(200)
    result = replay_timing(obs, {"erg": NoEnforcer, "slow": lambda: BusyWait(100e-6)}, repetitions=2, block_size=25)
    table = result.table().set_index("enforcer")
    assert table.loc["slow", "median_us"] >= 100.0
    assert table.loc["slow", "median_ratio_to_ref"] > 5.0  # NoEnforcer costs a few us


def test_warmup_keeps_one_time_costs_out_of_the_calls():
    class CompileOnFirstCall(NoEnforcer):
        compiled = False

        def command(self, obs):
            if not self.compiled:
                time.sleep(0.05)
                self.compiled = True
            return super().command(obs)

    result = replay_timing(synthetic_observations(60), {"erg": CompileOnFirstCall}, repetitions=1, block_size=20)
    assert result.call_ns["erg"].max() < 40e6


def test_an_enforcer_that_raises_is_recorded_and_the_others_go_on():
    class Breaks(NoEnforcer):
        def command(self, obs):
            if obs.time_s >= 0.1:
                raise RuntimeError("solver exploded")
            return super().command(obs)

    def cannot_build():
        raise ValueError("no licence")

    obs = synthetic_observations(200)
    result = replay_timing(obs, {"erg": NoEnforcer, "bad": Breaks, "unbuildable": cannot_build}, repetitions=2,
                           block_size=30, warmup=0)
    assert result.call_ns["erg"].size == 400
    assert result.call_ns["bad"].size == 100  # the calls before t = 0.1 s
    assert result.call_ns["unbuildable"].size == 0
    table = result.table().set_index("enforcer")
    assert table.loc["bad", "status"] == "failed" and "solver exploded" in table.loc["bad", "error"]
    assert "no licence" in table.loc["unbuildable", "error"]
    assert table.loc["erg", "status"] == "ok"


@pytest.mark.parametrize(
    "kwargs, field",
    [({"repetitions": 0}, "repetitions"), ({"block_size": 0}, "block_size"), ({"repetitions": 1.5}, "repetitions")],
)
def test_bad_protocol_raises_input_error_naming_the_field(kwargs, field):
    with pytest.raises(InputError, match=field):
        replay_timing(synthetic_observations(5), {"erg": NoEnforcer}, **kwargs)


def test_empty_inputs_are_rejected():
    with pytest.raises(InputError, match="observations"):
        replay_timing([], {"erg": NoEnforcer})
    with pytest.raises(InputError, match="factories"):
        replay_timing(synthetic_observations(3), {})


def test_subsample_is_even_ordered_and_keeps_both_ends():
    obs = synthetic_observations(1000)
    sub = subsample(obs, 100)
    assert len(sub) == 100
    t = [o.time_s for o in sub]
    assert t[0] == obs[0].time_s and t[-1] == obs[-1].time_s
    assert np.all(np.diff(t) > 0)
    gaps = np.diff(t)
    assert gaps.max() - gaps.min() <= 1.5e-3  # even spacing up to one sample
    assert subsample(obs, None) == obs and subsample(obs[:10], 100) == obs[:10]


def test_samples_frame_is_long_form():
    result = replay_timing(synthetic_observations(40), {"erg": NoEnforcer, "none": NoEnforcer}, repetitions=1,
                           block_size=10)
    frame = result.samples_frame()
    assert list(frame.columns) == ["enforcer", "call_ns"]
    assert frame.groupby("enforcer").size().to_dict() == {"erg": 40, "none": 40}
