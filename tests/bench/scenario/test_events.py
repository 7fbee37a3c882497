"""``[[events]]``: a rule that relates several entries names the entry (``events[k].field``) as written in the file."""

from __future__ import annotations

import pytest

from bench.scenario.events import parse_events
from plant.exceptions import ScenarioError


def _refusal(entries: list[dict], body_mass_kg: float = 4.3) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        parse_events("s.toml", entries, walk_start_s=0.5, end_s=10.0, body_mass_kg=body_mass_kg)
    return info.value


def test_a_payload_that_leaves_no_mass_names_its_entry_and_its_mass():
    error = _refusal([{"type": "payload", "t_s": 3.0, "mass_kg": -4.0},
                      {"type": "payload", "t_s": 1.0, "mass_kg": -1.0},
                      {"type": "speed", "t_s": 2.0, "speed_mps": 0.1}])
    assert error.key == "events[0].mass_kg" and error.value == -4.0, str(error)


def test_overlapping_speed_changes_name_the_later_entry_and_the_other():
    error = _refusal([{"type": "speed", "t_s": 4.0, "speed_mps": 0.3},
                      {"type": "speed", "t_s": 3.0, "speed_mps": 0.1, "ramp_s": 2.0}])
    assert error.key == "events[0].t_s" and error.value == 4.0, str(error)
    assert "do not overlap (this one starts inside the ramp of events[1]" in str(error)


def test_events_come_back_in_time_order():
    events = parse_events("s.toml", [{"type": "speed", "t_s": 4.0, "speed_mps": 0.3},
                                     {"type": "payload", "t_s": 1.0, "mass_kg": 1.0}], walk_start_s=0.5, end_s=10.0)
    assert [e.kind for e in events] == ["payload", "speed"]
