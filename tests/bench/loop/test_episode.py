"""The compiled episode (bench/loop/episode.py, episode_fast.py) against the Python loop (bench/loop/run.py): the same
log, every column but the timing ones, for every compiled enforcer and every kind of thing a scenario puts in the
loop (events, patches, slope, sensing noise, payload, speed changes, a path that steers, actuator limits, MuJoCo), the
rows the compiled step hands back to Python, and the choice of loop."""

from __future__ import annotations

import numpy as np
import pytest

import bench
from bench.loop.episode import FAMILY_OF_LABEL
from plant.exceptions import InputError
from tests.support.loops import both_loops, differing_columns, shortened

COMPILED = tuple(FAMILY_OF_LABEL)
"""Every enforcer label with a compiled episode."""

CASES = [
    *(("paper", label, {}) for label in COMPILED),
    ("push_lateral", "erg", {}),  # a push: the event table's force writes
    ("push_lateral", "qp:gi_numba", {}),
    ("payload", "mpc:gi_numba", {}),  # a payload: mass and inertia writes
    ("payload", "erg_dsm", {}),
    ("ice_patch", "erg_recover", {}),  # friction patches (the observed coefficient is the model's)
    ("slope_up", "erg_cbf", {}),  # the surface frame
    ("slope_up", "qp:gi_numba", {}),
    ("noisy", "erg", {}),  # sensing noise (the observation from the noise table, the attitude reference reset)
    ("noisy", "mpc:gi_numba", {}),
    ("sprint", "mpc:gi_numba", {}),  # speed changes: the reference's rate read from the buffer
    ("turn", "erg_dsm", {}),  # a path that steers
    ("slippery", "none", {"model.friction": "under_feet"}),  # the coefficient under the feet, per row
    ("slippery", "erg", {"model.friction": "under_feet"}),
    ("limits_slippery", "erg", {"model.constraints": ["unilateral", "friction"]}),  # the actuator-limited HROM step
    ("paper", "erg", {"plant.backend": "mujoco"}),  # the MuJoCo step
    ("slippery", "qp:gi_numba", {"plant.backend": "mujoco"}),
]


@pytest.mark.parametrize("scenario, label, overrides", CASES,
                         ids=[f"{s}-{label}-{'-'.join(o) or 'plain'}" for s, label, o in CASES])
def test_compiled_episode_gives_the_python_loops_log(scenario, label, overrides):
    python, compiled = both_loops(shortened(scenario, **overrides), label)
    assert python.summary["loop"] == "python" and compiled.summary["loop"] == "compiled"
    assert differing_columns(python.log, compiled.log) == []
    assert (compiled.log["compute_ns"][compiled.log["stance_pair"] >= 0] > 0).all()  # every walking row timed
    assert python.summary["fell"] == compiled.summary["fell"]


@pytest.mark.slow
def test_rows_handed_to_python_give_its_fallbacks():
    """A long MPC horizon on 16-face pyramids under a 150 N push runs out of active-set steps (and meets infeasible
    plans): the episode hands those rows to the enforcer's ``command`` (its fallback chain, the previous plan
    from the episode's state, its status text) and the logs stay equal, fallbacks included."""
    sc = shortened("push_lateral", after_events_steps=0,
                   **{"model.pyramid_faces": 16, "events[0].force_magnitude_N": 150.0})
    python, compiled = both_loops(sc, "mpc:gi_numba", horizon=30)
    assert python.summary["fallbacks"] > 100  # measured: 1041 (541 out of steps, 500 infeasible)
    assert compiled.log["solver_status"].str.contains("fallback: previous plan").any()
    assert differing_columns(python.log, compiled.log) == []


def test_auto_takes_the_episode_where_it_can_and_says_so():
    sc = shortened("paper", min_steps=1)
    assert bench.run(sc, "erg").summary["loop"] == "compiled"
    assert bench.run(sc, "qp").summary["loop"] == "python"  # OSQP: no compiled step
    bound = shortened("force_limited", min_steps=1)
    assert bench.run(bound, "erg").summary["loop"] == "python"  # the force-bound rows: Python's


def test_compiled_refuses_what_it_cannot_run_naming_why():
    sc = shortened("paper", min_steps=1, **{"run.loop": "compiled"})
    with pytest.raises(InputError) as info:
        bench.run(sc, "qp")
    assert info.value.field == "run.loop" and "no compiled episode" in str(info.value)


def test_recorded_observations_are_the_python_loops():
    """The episode keeps each walking row's observation buffer: the observations a comparison replays are the
    same in both loops, field by field."""
    sc = shortened("paper", min_steps=1)
    python = bench.run(sc.with_overrides({"run.loop": "python"}), "erg", record_observations=True)
    compiled = bench.run(sc, "erg", record_observations=True)
    assert compiled.summary["loop"] == "compiled" and len(compiled.observations) == len(python.observations) > 0
    for p, c in zip(python.observations, compiled.observations):
        assert p.time_s == c.time_s and p.stance_pair == c.stance_pair and p.mu_s == c.mu_s
        for field in ("x_p", "x_r", "x_r_rate", "stance_feet", "schedule_times_s", "schedule_feet", "K"):
            assert np.array_equal(getattr(p, field), getattr(c, field)), field


def test_an_instance_is_known_by_its_name_and_solver():
    """``grfbench compare`` gives the loop enforcer instances (labelled by their ``name``, ``qp``): the episode
    knows ``qp:gi_numba`` by its solver."""
    import governors

    sc = shortened("paper", min_steps=1)
    assert bench.run(sc, governors.make("qp", solver="gi_numba")).summary["loop"] == "compiled"
    assert bench.run(sc, governors.make("mpc", solver="gi_numba")).summary["loop"] == "compiled"
    assert bench.run(sc, governors.make("qp", solver="osqp")).summary["loop"] == "python"


def test_loop_key_is_checked():
    with pytest.raises(InputError) as info:
        shortened("paper", **{"run.loop": "fast"})
    assert "run.loop" in str(info.value)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["paper", "grippy", "slippery", "ice_patch", "ice_patch_blind", "noisy",
                                      "overconfident", "payload", "push_forward", "push_lateral", "short", "slope_down",
                                      "slope_up", "sprint", "turn", "turn_slippery", "spin", "slalom", "figure_eight",
                                      "paper_placement"])
def test_every_shipped_scenario_full_length(scenario):
    """The whole matrix the issue names: every shipped scenario the episode takes, full length, every compiled
    enforcer (the limits scenarios' force-bound and workspace rows are Python's: test_auto_... above; so is the QP on
    a scenario with ``[model] friction = "under_feet"``, ``ice_patch``)."""
    sc = bench.scenario.load_scenario(scenario)
    for label in COMPILED:
        if label == "qp:gi_numba" and sc.model.under_feet:  # the QP re-sets its solver up as the friction changes:
            assert bench.run(sc, label).summary["loop"] == "python"  # Python's (compiled_family says so)
            continue
        python, compiled = both_loops(sc, label)
        assert differing_columns(python.log, compiled.log) == [], (scenario, label)
        assert np.isfinite(compiled.log["a_x"]).all() or compiled.summary["fell"]
