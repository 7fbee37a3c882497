"""The hostile observations of the enforcer contract: each a valid observation with one field broken.

``command`` is documented never to raise, and the compiled kernels read their arrays without bounds checks: so
wrongly shaped or typed arrays, NaN/inf, and ``mass``/``mu_s`` out of range must give a finite acceleration with
``fallback=True`` and a status naming the field (:func:`bench.contract.checks.check_hostile_observations`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from governors.base import Observation

OK_STATUSES = ("ok", "solved", "recovered")
"""Statuses that say a command is a normal one: never the status of a command on a hostile observation."""


def _with(obs: Observation, **changes) -> Observation:
    return dataclasses.replace(obs, **changes)


def hostile_observations(obs: Observation) -> list[tuple[str, Observation, str]]:
    """``(case, bad observation, field the status must name)`` for each hostile case, made from the valid ``obs``.

    The cases: NaN in ``x_p``, inf in ``x_r``, NaN in ``K``; ``mass`` 0 and NaN; ``mu_s`` -1; ``stance_feet`` of
    shapes (1, 3), (2, 2), (6,); ``x_p`` of shapes (5,), (6, 1); ``x_r`` a list; ``K`` of shapes (3, 5), (2, 6)
    and ``None``.
    """
    nan6 = obs.x_p.copy()
    nan6[2] = np.nan
    inf_r = obs.x_r.copy()
    inf_r[4] = np.inf
    nan_K = np.array(obs.K)
    nan_K[1, 3] = np.nan
    return [
        ("x_p NaN", _with(obs, x_p=nan6), "x_p"),
        ("x_r inf", _with(obs, x_r=inf_r), "x_r"),
        ("K NaN", _with(obs, K=nan_K), "K"),
        ("mass 0", _with(obs, mass=0.0), "mass"),
        ("mass NaN", _with(obs, mass=float("nan")), "mass"),
        ("mu_s -1", _with(obs, mu_s=-1.0), "mu_s"),
        ("stance_feet (1, 3)", _with(obs, stance_feet=obs.stance_feet[:1].copy()), "stance_feet"),
        ("stance_feet (2, 2)", _with(obs, stance_feet=obs.stance_feet[:, :2].copy()), "stance_feet"),
        ("stance_feet (6,)", _with(obs, stance_feet=obs.stance_feet.ravel().copy()), "stance_feet"),
        ("x_p (5,)", _with(obs, x_p=obs.x_p[:5].copy()), "x_p"),
        ("x_p (6, 1)", _with(obs, x_p=obs.x_p.reshape(6, 1).copy()), "x_p"),
        ("x_r list", _with(obs, x_r=list(obs.x_r)), "x_r"),
        ("K (3, 5)", _with(obs, K=np.array(obs.K)[:, :5].copy()), "K"),
        ("K (2, 6)", _with(obs, K=np.array(obs.K)[:2].copy()), "K"),
        ("K None", _with(obs, K=None), "K"),
    ]


def coincident_feet(obs: Observation) -> Observation:
    """``obs`` with both stance feet at the front foot's position (a degenerate support; the schedule's first entry
    too)."""
    feet = np.repeat(obs.stance_feet[:1], 2, axis=0)
    return _with(obs, stance_feet=feet, schedule_feet=np.concatenate([feet[None], obs.schedule_feet[1:]]))
