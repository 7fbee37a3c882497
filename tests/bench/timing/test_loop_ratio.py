"""bench/timing/loop_ratio.py: the ratios it prints are the issue's, from the medians it measured."""

from __future__ import annotations

import pytest

from bench.timing import loop_ratio


def test_ratios_are_the_loops_over_the_bare_steps():
    us = {"HROM.step": 4.0, "HROM.step_into": 3.0, "mj_step": 8.0, "paper/none compiled": 5.0,
          "paper/erg compiled": 6.0, "paper/none python": 15.0, "paper/erg python": 16.0,
          "mujoco paper/none compiled": 10.0, "mujoco paper/none python": 24.0, "mj_step (run's states)": 6.25}
    r = loop_ratio.ratios(us)
    assert r["paper/none compiled / HROM.step"] == pytest.approx(1.25)
    assert r["paper/erg compiled / HROM.step"] == pytest.approx(1.5)
    assert r["mujoco paper/none compiled / mj_step"] == pytest.approx(1.25)
    assert r["mujoco paper/none compiled / mj_step (run's states)"] == pytest.approx(1.6)
    assert r["paper/none python / HROM.step"] == pytest.approx(3.75)
    assert set(loop_ratio.TARGETS) <= set(r)  # every target has its ratio
    assert loop_ratio.TARGETS == {"paper/none compiled / HROM.step": 1.5, "paper/erg compiled / HROM.step": 1.8,
                                  "mujoco paper/none compiled / mj_step": 1.3}


def test_each_case_names_the_loop_it_runs():
    loops = {case.name: case.overrides["run.loop"] for case in loop_ratio.CASES}
    assert all(name.endswith(loop) for name, loop in loops.items())


def test_bad_arguments_are_refused():
    with pytest.raises(SystemExit):
        loop_ratio.main(["--repeats", "0"])


def test_the_mujoco_states_are_the_runs_and_each_is_stepped_from_itself():
    """Every recorded state is a state of the run (standing first, the last ones walking), and timing a step from
    one sets it first: the same state stepped twice gives the same next state."""
    import mujoco
    import numpy as np

    plant, states = loop_ratio.run_mujoco_states(every_rows=5000)
    assert len(states) == 11  # rows 0, 5000, ..., 50000 of the 55,000
    assert len({s.tobytes() for s in states}) == len(states)
    times = loop_ratio._time_from_states(plant, states[3:4], 2)
    assert np.all(times > 0)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    after = np.empty_like(states[3])
    mujoco.mj_getState(plant.model, plant.data, after, spec)
    loop_ratio._time_from_states(plant, states[3:4], 1)
    again = np.empty_like(after)
    mujoco.mj_getState(plant.model, plant.data, again, spec)
    np.testing.assert_array_equal(after, again)
