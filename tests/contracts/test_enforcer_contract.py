"""The enforcer contract, checked for every enforcer and backend the default comparison runs.

Properties that must hold for all of them (docs/design.md section 5): a finite body acceleration of shape (3,)
every step; where the target violates the TIP model constraint, a constraint enforcer applies a command that
satisfies it (to the solver tolerance); a degenerate observation (coincident stance feet) falls back and is
flagged, never raises; and every command is finite on the observations of every stress scenario (pushes, ice,
slopes, a payload, wrong beliefs, a speed step, sensor noise; bench/scenario/shipped).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import bench
import governors
from bench.loop.enforcers import default_enforcers
from bench.scenario import load_scenario
from bench.timing.replay import synthetic_observations
from governors import tip

LABELS = default_enforcers()
CONSTRAINT_ENFORCERS = [label for label in LABELS if label != "none"]
# The literal Algorithm 1 (`erg`) is left out of the feasibility property on purpose: when the constraint rows
# jump (here: noise on x_p at every step) an applied reference near the target becomes infeasible and every
# term of its update is proportional to x_r - x_w, so it stays infeasible (measured on this sequence: -1.69 N).
# That blind spot has its own tests in tests/governors/test_erg.py; `erg_recover` is the variant that closes it.
FEASIBLE_ENFORCERS = [label for label in CONSTRAINT_ENFORCERS if label != "erg"]
TOLERANCE_N = 1e-4


def make(label: str):
    name, _, solver = label.partition(":")
    return governors.make(name, **({"solver": solver} if solver else {}))


def applied_h(obs, command) -> np.ndarray:
    J_a, d_a = tip.acceleration_rows(obs.x_p[0:3], obs.stance_feet, obs.mass, obs.mu_s, obs.u_min)
    return J_a @ command.a + d_a


def target_h(obs) -> np.ndarray:
    return applied_h(obs, governors.make("none").command(obs))


@pytest.fixture(scope="module")
def slippery_sequence():
    """400 trot-like observations at mu_s = 0.05 on which the target violates the model often."""
    return synthetic_observations(400, dt_s=1e-3, mu_s=0.05, seed=3)


def test_the_slippery_sequence_exercises_the_constraint(slippery_sequence):
    violated = sum(target_h(obs).min() < -TOLERANCE_N for obs in slippery_sequence)
    assert violated > 50


@pytest.mark.parametrize("label", LABELS)
def test_every_command_is_a_finite_acceleration(label, slippery_sequence):
    enforcer = make(label)
    enforcer.reset(slippery_sequence[0])
    for obs in slippery_sequence:
        command = enforcer.command(obs)
        assert command.a.shape == (3,)
        assert np.all(np.isfinite(command.a))
        assert isinstance(command.status, str) and isinstance(command.fallback, bool)


@pytest.mark.parametrize("label", FEASIBLE_ENFORCERS)
def test_applied_command_satisfies_the_model_constraint(label, slippery_sequence):
    enforcer = make(label)
    enforcer.reset(slippery_sequence[0])
    worst = min(applied_h(obs, enforcer.command(obs)).min() for obs in slippery_sequence)
    assert worst >= -TOLERANCE_N, f"{label}: min h_w = {worst:.3g} N"


@pytest.mark.parametrize("label", CONSTRAINT_ENFORCERS)
def test_coincident_stance_feet_fall_back_and_are_flagged(label, slippery_sequence):
    enforcer = make(label)
    enforcer.reset(slippery_sequence[0])
    good = slippery_sequence[1]
    feet = np.repeat(good.stance_feet[:1], 2, axis=0)
    bad = dataclasses.replace(good, stance_feet=feet,
                              schedule_feet=np.concatenate([feet[None], good.schedule_feet[1:]]))
    command = enforcer.command(bad)
    assert command.fallback, f"{label}: status {command.status!r}"
    assert np.all(np.isfinite(command.a))
    # and it carries on normally afterwards
    assert np.all(np.isfinite(enforcer.command(slippery_sequence[2]).a))


# ------------------------------------------------------------------ every enforcer, every stress scenario
STRESS = ["push_lateral", "push_forward", "ice_patch", "ice_patch_blind", "slope_up", "slope_down", "payload",
          "overconfident", "sprint", "noisy"]


@pytest.fixture(scope="module")
def stress_observations():
    """About 120 observations per stress scenario, from a `none` run, taken around its events (or evenly).

    Each run stops a gait step after the last picked observation (0.2 s past its last event; 1 s of walking if it
    has none), which keeps the fixture's cost to what the test reads.
    """
    out = {}
    for name in STRESS:
        scenario = load_scenario(name)
        last_s = max([e.t_s for e in scenario.events], default=0.8) + 0.2
        steps = math.ceil((last_s - scenario.gait.stand_time_s) / scenario.gait.step_time_s) + 1
        result = bench.run(scenario.with_overrides({"run.n_steps": min(scenario.n_steps, max(steps, 1))}), "none",
                           record_observations=True)
        obs = result.observations
        times = np.array([o.time_s for o in obs])
        sc = result.scenario
        marks = [e.t_s for e in sc.events] or [float(times[len(times) // 2])]
        picked = set(np.linspace(0, len(obs) - 1, 40).astype(int))
        for t in marks:
            start = int(np.searchsorted(times, t))
            picked |= set(range(max(0, start - 20), min(len(obs), start + 2000), 25))
        out[name] = [obs[i] for i in sorted(picked)]
    return out


@pytest.mark.parametrize("label", default_enforcers())
def test_every_enforcer_stays_finite_on_every_stress_scenario(label, stress_observations):
    for name, observations in stress_observations.items():
        enforcer = make(label)
        enforcer.reset(observations[0])
        for obs in observations:
            command = enforcer.command(obs)
            assert command.a.shape == (3,) and np.all(np.isfinite(command.a)), (name, command.status)
            assert isinstance(command.status, str) and isinstance(command.fallback, bool)
