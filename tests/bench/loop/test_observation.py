"""The enforcer's observation of a walking row (bench.loop.observation): views of the step's buffer, the run's
constants read-only, and the constants taken only when they are constant."""

from __future__ import annotations

import numpy as np
import pytest

from bench.loop.buffers import N_OBS, O_FEET, O_MU, O_RATE, O_XP, OBSERVATION
from bench.loop.observation import SCHEDULE_PAIRS, observation_maker
from bench.scenario import Scenario, load_scenario


def _observe(sc: Scenario, phase: int = 1):
    buf = np.arange(N_OBS, dtype=float)
    observation = observation_maker(sc, np.array(sc.K, dtype=float), sc.friction_faces)
    return observation(1000, phase, buf), buf


def test_the_arrays_are_views_of_the_buffer_and_the_constants_read_only():
    sc = load_scenario("short")
    obs, buf = _observe(sc)
    assert obs.time_s == 1000 * sc.control_dt_s
    assert np.shares_memory(obs.x_p, buf) and obs.x_p.tolist() == buf[O_XP:O_XP + 6].tolist()
    np.testing.assert_array_equal(obs.stance_feet, buf[O_FEET:O_FEET + 6].reshape(2, 3))
    assert obs.schedule_feet.shape == (4, 2, 3) and obs.schedule_pairs == SCHEDULE_PAIRS[1]
    assert obs.stance_pair == (1, 2) and obs.schedule_pairs[1] == (0, 3)
    for constant in (obs.K, obs.surface_normal, obs.x_r_rate):
        with pytest.raises(ValueError, match="read-only"):
            constant[0] = 1.0
    # no speed change, no "under_feet": the rate and the coefficient are the constants, not the buffer's
    assert not np.shares_memory(obs.x_r_rate, buf) and obs.x_r_rate.tolist() == [sc.speed_mps, 0, 0, 0, 0, 0]
    assert obs.mu_s == sc.model_mu != buf[O_MU]
    assert OBSERVATION.field_size("schedule_times_s") == len(obs.schedule_times_s)


def test_a_speed_change_and_under_feet_are_read_from_the_buffer():
    sc = load_scenario("short").with_overrides({"model.friction": "under_feet"})
    sped = Scenario.from_dict({"scenario": {"base": "short", "name": "obs_test"}, "model": {"friction": "under_feet"},
                               "events": [{"type": "speed", "t_s": 0.6, "speed_mps": 0.3}]}, source="<t>")
    obs, buf = _observe(sc, phase=0)
    assert obs.mu_s == buf[O_MU] and obs.stance_pair == (0, 3)
    obs, buf = _observe(sped)
    assert np.shares_memory(obs.x_r_rate, buf) and obs.x_r_rate.tolist() == buf[O_RATE:O_RATE + 6].tolist()
