"""The turning tests' scenario: `grippy` walking a circle, built as a table (tests of both plants share it)."""

from __future__ import annotations

from typing import Any

from bench.scenario import Scenario


def circle_scenario(name: str, n_steps: int, speed_mps: float, radius_m: float = 1.0, **extra: Any) -> Scenario:
    """`grippy` on a circle of ``radius_m`` [m] at ``speed_mps`` [m/s] for ``n_steps`` trot steps, the horizontal
    position gains isotropic (``kp = [15, 15, 20]``, as the shipped turning scenarios); ``extra``: dotted keys
    replaced (``"plant.backend": "mujoco"``, ``"target.path": "line"``: the radius is then dropped)."""
    table: dict[str, dict[str, Any]] = {
        "scenario": {"base": "grippy", "name": name}, "controller": {"kp": [15.0, 15.0, 20.0]},
        "target": {"speed_mps": speed_mps, "path": "circle", "radius_m": radius_m}, "run": {"n_steps": n_steps}}
    for dotted, value in extra.items():
        section, key = dotted.split(".")
        table.setdefault(section, {})[key] = value
    if table["target"]["path"] == "line":
        del table["target"]["radius_m"]
    return Scenario.from_dict(table, source="<test>")
