"""The fall test, written once (bench.loop.falls): each reason code decided by the compiled check, in order, worded
as ``summary["fell_reason"]`` has always said it, and the step kernels stop exactly where it says."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bench
from bench.loop import falls
from bench.loop.buffers import N_LOGF, N_OBS, X_NSUB
from bench.loop.hrom import step_hrom
from bench.loop.plan import RowPlan, pack_context
from bench.loop.seam import initial_state
from bench.scenario import load_scenario
from governors.base import Command
from plant import gait_fast as gf
from plant.exceptions import InputError
from plant.hrom import HROM
from plant.state import I_POS, I_ROT


def _standing(name: str):
    """Scenario ``name``, its standing state and its run context (the reference at the origin)."""
    sc = load_scenario(name)
    x = initial_state(HROM(sc.husky, sc.ground, backend="fast"), sc)
    ctx = pack_context(sc, np.zeros(3), RowPlan.of(sc), None)
    return sc, x, ctx


def _tilted(x: np.ndarray, roll_rad: float, pitch_rad: float) -> np.ndarray:
    """``x`` with the body's attitude ``R = R_y(pitch) R_x(roll)`` (ZYX angles, no yaw)."""
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    rot = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]]) @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s],
                                                                                 [0.0, s, c]])
    out = x.copy()
    out[I_ROT:I_ROT + 9] = rot.ravel()
    return out


def _at_height(x: np.ndarray, z_m: float) -> np.ndarray:
    out = x.copy()
    out[I_POS + 2] = z_m
    return out


def _cases(x: np.ndarray):
    """(state, expected code, expected message) of every reason on ``short`` (bounds 0.3 m, 0.8 m, 30.0 deg)."""
    non_finite = x.copy()
    non_finite[5] = np.nan
    low_and_tilted = _tilted(_at_height(x, 0.25), math.radians(45.0), 0.1)
    return [
        (x, falls.IN_BOUNDS, ""),
        (non_finite, falls.NON_FINITE, "non-finite state"),
        (_at_height(x, 0.2871), falls.TOO_LOW, "body height 0.287 m below 0.3 m"),
        (_at_height(x, 0.8123), falls.TOO_HIGH, "body height 0.812 m above 0.8 m"),
        (_tilted(x, math.radians(-35.31), math.radians(4.04)), falls.TILTED,
         "tilt (roll -35.3, pitch 4.0 deg) beyond 30.0 deg"),
        (_tilted(x, math.radians(2.0), math.radians(31.5)), falls.TILTED,
         "tilt (roll 2.0, pitch 31.5 deg) beyond 30.0 deg"),
        (low_and_tilted, falls.TOO_LOW, "body height 0.250 m below 0.3 m"),  # the height is checked first
    ]


def test_each_reason_code_is_decided_and_worded_as_the_summary_says():
    sc, x, ctx = _standing("short")
    assert (sc.min_height_m, sc.max_height_m, sc.max_tilt_deg) == (0.3, 0.8, 30.0)
    seen = set()
    for state, code, message in _cases(x):
        decided = falls.fall_check(state, ctx)
        assert decided[0] == code, message
        assert falls.fall_message(*decided, sc) == falls.fall_reason(state, ctx, sc) == message
        seen.add(code)
    assert seen == set(falls.FALL_CODES)
    assert math.isnan(falls.fall_check(x, ctx)[1])


def test_the_values_of_each_code():
    sc, x, ctx = _standing("short")
    code, z, other = falls.fall_check(_at_height(x, 0.2871), ctx)
    assert (code, z) == (falls.TOO_LOW, 0.2871) and math.isnan(other)
    code, roll, pitch = falls.fall_check(_tilted(x, 0.7, -0.2), ctx)
    assert code == falls.TILTED and roll == pytest.approx(0.7, abs=1e-12) and pitch == pytest.approx(-0.2, abs=1e-12)
    with pytest.raises(InputError, match="fall code"):
        falls.fall_message(7, 0.0, 0.0, sc)


def test_on_a_slope_the_height_is_measured_from_the_surface():
    sc, x, ctx = _standing("slope_up")
    ahead = x.copy()
    ahead[I_POS] = 1.0  # 1 m up the slope: the surface is tan(10 deg) m higher
    surface_m = math.tan(math.radians(sc.ground.slope_deg))
    ahead[I_POS + 2] = surface_m + 0.29
    code, z, _ = falls.fall_check(ahead, ctx)
    assert code == falls.TOO_LOW and z == pytest.approx(0.29, abs=1e-12)
    assert falls.fall_reason(ahead, ctx, sc) == "body height 0.290 m below 0.3 m"
    ahead[I_POS + 2] = surface_m + 0.5
    assert falls.fall_check(ahead, ctx)[0] == falls.IN_BOUNDS  # world z 0.68 m: in bounds above the surface


def test_the_step_kernel_stops_exactly_where_the_check_says():
    """The HROM's step (no physics steps) reports a fall for every out-of-bounds state and for none other."""
    sc, x, ctx = _standing("short")
    warm = ctx.copy()
    warm[X_NSUB] = 0
    logf = np.full((RowPlan.of(sc).n_rows, N_LOGF), np.nan)
    for state, code, _ in _cases(x):
        taken, fell = step_hrom(state.copy(), np.zeros(gf.N_CS), np.zeros(3), 0, warm, logf, np.empty(N_OBS))
        assert (taken, fell) == (0, code != falls.IN_BOUNDS)


class _Kicker:
    """Commands an absurd sideways acceleration: the robot must fall."""

    name = "kicker"

    def reset(self, obs):
        pass

    def command(self, obs):
        return Command(a=np.array([0.0, 60.0, 0.0]))


def test_a_fallen_runs_reason_is_the_check_of_its_last_state():
    result = bench.run("short", _Kicker())
    s = result.summary
    assert s["fell"] is True
    assert s["fell_reason"].startswith(("tilt (roll", "body height"))
    last = result.log.iloc[-1]
    assert s["fell_time_s"] == pytest.approx(last["time_s"] + result.scenario.control_dt_s)
