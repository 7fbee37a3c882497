"""The ``force_limited`` scenario on MuJoCo (docs/mujoco.md section 8): it runs, its legs saturate on a share of the
walking steps comparable to the HROM's, and the leg force it logs stays at the limit. Whole runs: slow."""

from __future__ import annotations

import pytest

import bench

SHARE_RATIO = (0.5, 2.0)
"""The MuJoCo saturated share over the HROM's (measured 0.567 / 0.388 = 1.46: MuJoCo's unlimited leg forces exceed
the limit on 28 % of the walking steps, the HROM's on 20 %)."""
PEAK_TOLERANCE = 0.01
"""The logged leg force peak above the limit on MuJoCo, relative (measured 0.43 %: the foot link and the slide's
armature between the servo and the floor; the HROM holds it to rounding)."""


@pytest.mark.slow
def test_force_limited_saturates_on_mujoco_on_a_share_comparable_to_the_hrom():
    hrom = bench.run("force_limited", "none").summary
    mujoco = bench.run("force_limited", "none", **{"plant.backend": "mujoco"}).summary
    f_max = bench.load_scenario("force_limited").actuators.leg_force_max_N
    for s in (hrom, mujoco):
        assert not s["fell"]
        assert s["actuator_saturated_fraction"] > 0.01 and s["joint_stop_steps"] == 0
    ratio = mujoco["actuator_saturated_fraction"] / hrom["actuator_saturated_fraction"]
    assert SHARE_RATIO[0] < ratio < SHARE_RATIO[1], (mujoco["actuator_saturated_fraction"],
                                                     hrom["actuator_saturated_fraction"])
    assert hrom["leg_force_peak_N"] == pytest.approx(f_max, rel=1e-9)
    assert f_max <= mujoco["leg_force_peak_N"] <= f_max * (1.0 + PEAK_TOLERANCE)
