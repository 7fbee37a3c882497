"""The fall test, written once: whether and why the state left the scenario's bounds.

:func:`fall_check` (compiled) decides, after every control step of every plant, and returns a reason code with
the values its message needs; :func:`fall_message` words a code for ``summary["fell_reason"]``. The bounds
(``[run] min_height_m``, ``max_height_m``, ``max_tilt_deg``) come from the run context, checked in this order:

============  =====================================================  ===========================
code          the state                                              values
============  =====================================================  ===========================
IN_BOUNDS     within every bound                                     --
NON_FINITE    has a non-finite entry                                 --
TOO_LOW       body height above the surface below ``min_height_m``   the height [m]
TOO_HIGH      body height above the surface above ``max_height_m``   the height [m]
TILTED        ``|roll|`` or ``|pitch|`` beyond ``max_tilt_deg``      roll, pitch [rad] (ZYX)
============  =====================================================  ===========================
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from bench.loop.buffers import X_GROUND, X_GROUND_END, X_MAXH, X_MINH, X_TILT
from bench.scenario import Scenario
from plant import gait_fast as gf
from plant import params_fast
from plant.exceptions import InputError
from plant.state import I_POS, STATE_SIZE

IN_BOUNDS = 0
NON_FINITE = 1
TOO_LOW = 2
TOO_HIGH = 3
TILTED = 4
FALL_CODES = (IN_BOUNDS, NON_FINITE, TOO_LOW, TOO_HIGH, TILTED)
"""Every code :func:`fall_check` returns, in the order it checks."""


@njit(cache=True)
def height_above_ground(x, ground):
    """Body CoM height above the surface below it [m] (world z on level ground); ``ground`` packed
    (:func:`plant.params_fast.pack_params`)."""
    z = x[I_POS + 2]
    if ground[params_fast.G_SIN] == 0.0:
        return z
    return z - x[I_POS] * (ground[params_fast.G_SIN] / ground[params_fast.G_COS])


@njit(cache=True)
def fall_check(x, ctx):
    """Whether the state ``x`` (HROM layout) left the bounds of the run context ``ctx``, and why.

    Returns
    -------
    (code, value_1, value_2) : (int, float, float)
        The first reason that holds (the module's table), with its values; NaN where a code has none.
    """
    for j in range(STATE_SIZE):
        if not math.isfinite(x[j]):
            return NON_FINITE, np.nan, np.nan
    z = height_above_ground(x, ctx[X_GROUND:X_GROUND_END])
    if z < ctx[X_MINH]:
        return TOO_LOW, z, np.nan
    if z > ctx[X_MAXH]:
        return TOO_HIGH, z, np.nan
    roll, pitch, _ = gf.euler_zyx(x)
    if abs(roll) > ctx[X_TILT] or abs(pitch) > ctx[X_TILT]:
        return TILTED, roll, pitch
    return IN_BOUNDS, np.nan, np.nan


def fall_message(code: int, value_1: float, value_2: float, sc: Scenario) -> str:
    """The words of :func:`fall_check`'s ``(code, value_1, value_2)`` for a run of scenario ``sc`` ('' in bounds).

    Raises
    ------
    InputError
        For a code not in :data:`FALL_CODES`.
    """
    if code == IN_BOUNDS:
        return ""
    if code == NON_FINITE:
        return "non-finite state"
    if code == TOO_LOW:
        return f"body height {value_1:.3f} m below {sc.min_height_m} m"
    if code == TOO_HIGH:
        return f"body height {value_1:.3f} m above {sc.max_height_m} m"
    if code == TILTED:
        return (f"tilt (roll {math.degrees(value_1):.1f}, pitch {math.degrees(value_2):.1f} deg) beyond "
                f"{sc.max_tilt_deg} deg")
    raise InputError("fall code", code, f"one of {FALL_CODES}")


def fall_reason(x: np.ndarray, ctx: np.ndarray, sc: Scenario) -> str:
    """Why the state ``x`` is out of the bounds of the run context ``ctx`` of scenario ``sc``, '' if it is not."""
    return fall_message(*fall_check(x, ctx), sc)
