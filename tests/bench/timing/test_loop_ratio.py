"""bench/timing/loop_ratio.py: the ratios it prints are the issue's, from the medians it measured."""

from __future__ import annotations

import pytest

from bench.timing import loop_ratio


def test_ratios_are_the_loops_over_the_bare_steps():
    us = {"HROM.step": 4.0, "HROM.step_into": 3.0, "mj_step": 8.0, "paper/none compiled": 5.0,
          "paper/erg compiled": 6.0, "paper/none python": 15.0, "paper/erg python": 16.0,
          "mujoco paper/none compiled": 10.0, "mujoco paper/none python": 24.0}
    r = loop_ratio.ratios(us)
    assert r["paper/none compiled / HROM.step"] == pytest.approx(1.25)
    assert r["paper/erg compiled / HROM.step"] == pytest.approx(1.5)
    assert r["mujoco paper/none compiled / mj_step"] == pytest.approx(1.25)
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
