"""The outcome of one closed-loop run (:func:`bench.loop.run.run`)."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from bench.scenario import Scenario


@dataclass(frozen=True)
class Result:
    """Outcome of one closed-loop run.

    Attributes
    ----------
    log : pandas.DataFrame or None
        One row per control step, columns and dtypes of :mod:`bench.analysis.schema`; None for a run made with
        ``keep_log=False`` (:func:`bench.loop.run.run`: the summary alone).
    summary : dict
        :func:`bench.analysis.metrics.summarize` of the log (walking phase).
    scenario : Scenario
        The scenario as run (after overrides).
    enforcer_name : str
    observations : list of Observation or None
        Every observation given to the enforcer (``record_observations=True``).
    wall_time_s : float
        Wall-clock time of the loop [s].
    """

    log: pd.DataFrame | None
    summary: dict
    scenario: Scenario
    enforcer_name: str
    observations: list | None
    wall_time_s: float


@dataclass(frozen=True)
class LoopOutcome:
    """What the loop did.

    Attributes
    ----------
    n_rows : int
        Control rows run (all of them, or up to and including the one that fell).
    physics_steps : int
        Physics steps taken.
    fell : bool
        The state left the scenario's bounds.
    wall_time_s : float
        Wall-clock time of the loop [s].
    observations : list of Observation or None
        Every observation given to the enforcer, if recorded.
    """

    n_rows: int
    physics_steps: int
    fell: bool
    wall_time_s: float
    observations: list | None
