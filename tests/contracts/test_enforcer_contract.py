"""The enforcer contract, checked for every enforcer and backend the default comparison runs.

Properties that must hold for all of them (docs/design.md section 5): a finite body acceleration of shape (3,)
every step; where the target violates the TIP model constraint, a constraint enforcer applies a command that
satisfies it (to the solver tolerance); a degenerate observation (coincident stance feet) falls back and is
flagged, never raises; and every command is finite on the observations of every stress scenario (pushes, ice,
slopes, a payload, wrong beliefs, a speed step, sensor noise; bench/scenario/shipped); two fresh instances give
identical commands, and a reset one a fresh one's.

The checks are the library's (bench/contract/checks.py), the ones ``grfbench check-enforcer`` runs on any enforcer;
here they run on every built-in enforcer and backend, with the project's own lists of which claim what.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import bench
import governors
from bench.contract import checks
from bench.loop.enforcers import default_enforcers
from bench.scenario import load_scenario

LABELS = default_enforcers()
CONSTRAINT_ENFORCERS = [label for label in LABELS if label != "none"]
# The literal Algorithm 1 (`erg`) is left out of the feasibility property on purpose: when the constraint rows
# jump (here: noise on x_p at every step) an applied reference near the target becomes infeasible and every
# term of its update is proportional to x_r - x_w, so it stays infeasible (measured on this sequence: -1.69 N).
# That blind spot has its own tests in tests/governors/test_erg.py; `erg_recover` is the variant that closes it.
FEASIBLE_ENFORCERS = [label for label in CONSTRAINT_ENFORCERS if label != "erg"]
TOLERANCE_N = checks.TOLERANCE_N
REPEAT_STEPS = 100
"""Observations of the determinism and reset checks here (a trot phase and a half: every enforcer's warm start and
carried state are exercised; the full 400 are ``check-enforcer``'s)."""


def make(label: str):
    name, _, solver = label.partition(":")
    return governors.make(name, **({"solver": solver} if solver else {}))


def factory(label: str):
    return lambda: make(label)


def target_h(obs) -> np.ndarray:
    return checks.applied_h(obs, governors.make("none").command(obs))


def assert_passed(*rows: checks.CheckResult) -> None:
    failed = [row for row in rows if row.outcome != checks.PASS]
    assert not failed, "\n" + checks.format_table(list(rows))


@pytest.fixture(scope="module")
def slippery_sequence():
    """400 trot-like observations at mu_s = 0.05 on which the target violates the model often."""
    return checks.slippery_sequence()


def test_the_slippery_sequence_exercises_the_constraint(slippery_sequence):
    violated = sum(target_h(obs).min() < -TOLERANCE_N for obs in slippery_sequence)
    assert violated > 50


@pytest.mark.parametrize("label", LABELS)
def test_every_command_is_a_finite_acceleration(label, slippery_sequence):
    assert_passed(*checks.check_commands(factory(label), slippery_sequence))


@pytest.mark.parametrize("label", FEASIBLE_ENFORCERS)
def test_applied_command_satisfies_the_model_constraint(label, slippery_sequence):
    assert checks.claims_of(governors.enforcer_class(label))[0], f"{label} does not declare enforces_model_constraint"
    assert_passed(checks.check_model_constraint(factory(label), slippery_sequence, required=True))


def test_the_enforcers_that_do_not_keep_the_rows_do_not_claim_them():
    for label in ("none", "erg"):
        assert not checks.claims_of(governors.enforcer_class(label))[0], label


@pytest.mark.parametrize("label", CONSTRAINT_ENFORCERS)
def test_coincident_stance_feet_fall_back_and_are_flagged(label, slippery_sequence):
    assert checks.claims_of(governors.enforcer_class(label))[1], f"{label} declares reads_support False"
    assert_passed(checks.check_coincident_feet(factory(label), slippery_sequence, required=True))


@pytest.mark.parametrize("label", LABELS)
def test_fresh_instances_agree_and_a_reset_instance_is_a_fresh_one(label, slippery_sequence):
    sequence = slippery_sequence[:REPEAT_STEPS]
    assert_passed(checks.check_determinism(factory(label), sequence), checks.check_reset(factory(label), sequence))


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
        rows = checks.check_commands(factory(label), observations)
        assert all(row.outcome == checks.PASS for row in rows), (name, checks.format_table(rows))
