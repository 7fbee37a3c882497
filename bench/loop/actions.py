"""What the loop does at which control step: the scenario's events as actions on the plant's packed body.

A push sets the net external force on the CoM from its start row to its end row (``duration_s`` in whole control
steps; pushes may overlap: :class:`SetPush` at every row where the sum changes); a payload sets the plant's body
mass, the inertia scaled, at its start row (:class:`SetMass`). An action runs before its row's physics steps and
also corrects that row's logged value (the row was observed before the change, which acts over the row's physics
steps). Speed changes need no action: they are in the reference's speed profile (:mod:`bench.loop.plan`).
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from bench.loop.buffers import L_MASS, L_PUSH, X_BODY, X_BODY_END
from bench.scenario import Scenario
from bench.scenario import events as ev
from plant import params_fast
from plant.params import HuskyParams

Action = Callable[[np.ndarray, np.ndarray, int], None]
"""``action(ctx, logf, row)``: changes the plant's truth in the run context ``ctx`` and log row ``row``. Each
shipped action also says what it writes (``writes()``: ``(target, index, value)``, target :data:`TO_CONTEXT` or
:data:`TO_LOG`), which is how the compiled episode applies it (:meth:`EventActions.write_table`)."""

TO_CONTEXT, TO_LOG = 0, 1
"""Where a write goes: the run context (an index of ``ctx``) or the row's log (a column of ``logf[row]``)."""


@dataclass(frozen=True, eq=False)
class SetPush:
    """Set the net external force on the CoM to ``force_N`` (3,) [N], world frame, until set again."""

    force_N: np.ndarray

    def __call__(self, ctx: np.ndarray, logf: np.ndarray, row: int) -> None:
        params_fast.set_external_force(ctx[X_BODY:X_BODY_END], self.force_N)
        logf[row, L_PUSH:L_PUSH + 3] = self.force_N

    def writes(self) -> list[tuple[int, int, float]]:
        """The force into the packed body and into the row's ``push`` columns."""
        force = [float(f) for f in np.asarray(self.force_N, dtype=float)]
        return ([(TO_CONTEXT, X_BODY + params_fast.B_FORCE + k, f) for k, f in enumerate(force)]
                + [(TO_LOG, L_PUSH + k, f) for k, f in enumerate(force)])


@dataclass(frozen=True)
class SetMass:
    """Set the plant's body mass to ``mass_kg`` [kg], the inertia of ``husky`` scaled (payloads add up)."""

    husky: HuskyParams
    mass_kg: float

    def __call__(self, ctx: np.ndarray, logf: np.ndarray, row: int) -> None:
        params_fast.set_body_mass(ctx[X_BODY:X_BODY_END], self.husky, self.mass_kg)
        logf[row, L_MASS] = self.mass_kg

    def writes(self) -> list[tuple[int, int, float]]:
        """The mass and the scaled inertia into the packed body (what :func:`plant.params_fast.set_body_mass`
        writes, from the same scaled parameters) and the mass into the row's ``plant_mass`` column."""
        scaled = self.husky.with_mass(self.mass_kg)
        inertia = np.ravel(np.asarray(scaled.inertia, dtype=float))
        return ([(TO_CONTEXT, X_BODY + params_fast.B_MASS, float(scaled.mass))]
                + [(TO_CONTEXT, X_BODY + params_fast.B_INERTIA + k, float(v)) for k, v in enumerate(inertia)]
                + [(TO_LOG, L_MASS, float(self.mass_kg))])


@dataclass(frozen=True)
class EventActions:
    """The actions of a run by control row, each row's in the order they run.

    Attributes
    ----------
    by_row : mapping of int to tuple of Action
        Rows within the run that have actions.
    """

    by_row: Mapping[int, tuple[Action, ...]]

    @property
    def first_row(self) -> int:
        """The first row with actions, -1 if none."""
        return min(self.by_row, default=-1)

    def apply(self, row: int, ctx: np.ndarray, logf: np.ndarray) -> int:
        """Run row ``row``'s actions; return the next row with actions (-1 if none)."""
        for action in self.by_row.get(row, ()):
            action(ctx, logf, row)
        rows = sorted(self.by_row)
        later = bisect_right(rows, row)
        return rows[later] if later < len(rows) else -1

    def write_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """Every action's writes as four arrays, sorted by row and within a row in the order the actions run:
        ``(row int64, target int64, index int64, value float64)`` (the compiled episode's event table); None if
        an action does not say what it writes (the Python loop then runs it)."""
        table = []
        for row in sorted(self.by_row):
            for action in self.by_row[row]:
                writes = getattr(action, "writes", None)
                if writes is None:
                    return None
                table.extend((row, *w) for w in writes())
        rows = np.array([t[0] for t in table], dtype=np.int64)
        return (rows, np.array([t[1] for t in table], dtype=np.int64), np.array([t[2] for t in table], dtype=np.int64),
                np.array([t[3] for t in table], dtype=np.float64))


def event_actions(sc: Scenario, n_rows: int) -> EventActions:
    """The actions of the events of scenario ``sc`` within its ``n_rows`` control rows: at every row where the sum
    of the pushes in effect changes, that sum (:class:`SetPush`); at every payload's start, the mass with it and
    the payloads before it (:class:`SetMass`)."""
    dt_c = sc.control_dt_s
    by_row: dict[int, list[Action]] = {}
    pushes = [e for e in sc.events if e.kind == "push"]
    edges = sorted({ev.start_row(e, dt_c) for e in pushes} | {ev.end_row(e, dt_c) for e in pushes})
    for row in edges:
        if row >= n_rows:
            continue
        force = np.zeros(3)
        for e in pushes:
            if ev.start_row(e, dt_c) <= row < ev.end_row(e, dt_c):
                force += np.asarray(e.force_N)
        by_row.setdefault(row, []).append(SetPush(force))
    mass = sc.husky.mass
    for e in sc.events:
        if e.kind != "payload":
            continue
        mass += e.mass_kg
        row = ev.start_row(e, dt_c)
        if row < n_rows:
            by_row.setdefault(row, []).append(SetMass(sc.husky, mass))
    return EventActions({row: tuple(actions) for row, actions in by_row.items()})
