"""The ``[randomize]`` scenario table: what one trial of ``grfbench robust`` draws, and the draws themselves.

A robustness map runs many *trials* per cell of a grid (docs/benchmark.md, "Robustness maps"). What varies
from one trial to the next is declared in the scenario::

    [randomize]
    com_offset_m = [0.0, 0.02, 0.0]   # half-widths of a uniform draw added to initial.com_offset_m [m]

Every randomised quantity is realised as an ordinary scenario key (here ``initial.com_offset_m``), so a
trial is the scenario with a few ``--set`` overrides and can be rerun alone with ``grfbench run``. A plain
``run`` / ``compare`` / ``sweep`` ignores the table: it runs the nominal scenario.

Common random numbers: the draws of trial ``k`` of a cell depend only on ``(seed, cell, k)``, never on
the enforcer, so every enforcer meets the same disturbances, and a paired comparison (McNemar) is
possible. Each randomised quantity has its own random stream (:data:`STREAMS`, append-only), so declaring
one more quantity leaves the draws of the others unchanged; the cell enters through the text of its
coordinates (:func:`cell_key`), so adding values to a grid leaves the draws of the existing cells unchanged.

Slots reserved for the stress-scenario events (docs/benchmark.md): the push time within a window, the
push direction within a cone and the sensor-noise seed take the next stream indices.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from plant.exceptions import ScenarioError

#: Random stream of each randomised quantity: the index is part of its seed, so never reorder or reuse one.
STREAMS: dict[str, int] = {"com_offset_m": 0}

#: The keys of ``[randomize]``, in the order of their streams.
RANDOMIZE_KEYS: tuple[str, ...] = tuple(sorted(STREAMS, key=STREAMS.get))

#: Their defaults (nothing drawn): the ``[randomize]`` entry of :data:`bench.scenario.DEFAULTS`.
RANDOMIZE_DEFAULTS: dict[str, Any] = {"com_offset_m": [0.0, 0.0, 0.0]}


@dataclass(frozen=True)
class Randomize:
    """The parsed ``[randomize]`` table (every width zero: nothing is drawn).

    Attributes
    ----------
    com_offset_m : tuple of 3 floats
        Half-widths ``(w_x, w_y, w_z)`` [m] of the uniform draw ``U(-w, w)`` added, per axis, to the
        scenario's ``initial.com_offset_m`` (the body's initial displacement from its standing pose above
        the feet, world frame).
    """

    com_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def active(self) -> bool:
        """True when a trial draws anything."""
        return any(w > 0.0 for w in self.com_offset_m)

    def describe(self) -> list[str]:
        """One line per randomised quantity, for reports."""
        lines = []
        if any(w > 0.0 for w in self.com_offset_m):
            widths = ", ".join(f"{w:g}" for w in self.com_offset_m)
            lines.append(f"initial CoM offset: nominal `initial.com_offset_m` + U(-w, w) per axis, w = [{widths}] m")
        return lines

    def to_table(self) -> dict[str, Any]:
        """The table as it would be written in TOML (only non-default keys)."""
        out: dict[str, Any] = {}
        if any(w > 0.0 for w in self.com_offset_m):
            out["com_offset_m"] = list(self.com_offset_m)
        return out


def parse_randomize(source: str, table: Mapping[str, Any]) -> Randomize:
    """Validate a ``[randomize]`` table.

    Raises
    ------
    ScenarioError
        Naming ``randomize.KEY`` for an unknown key or a bad value (widths are finite and >= 0).
    """
    for key in table:
        if key not in STREAMS:
            raise ScenarioError(source, f"randomize.{key}", table[key], f"a key of [randomize], one of: {', '.join(RANDOMIZE_KEYS)}")
    widths = table.get("com_offset_m", [0.0, 0.0, 0.0])
    if isinstance(widths, np.ndarray):
        widths = widths.tolist()
    if not isinstance(widths, (list, tuple)) or len(widths) != 3:
        raise ScenarioError(source, "randomize.com_offset_m", widths, "a list of 3 half-widths >= 0 [m]")
    checked = []
    for i, w in enumerate(widths):
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w < 0.0:
            raise ScenarioError(source, f"randomize.com_offset_m[{i}]", w, "a finite half-width >= 0 [m]")
        checked.append(float(w))
    return Randomize(com_offset_m=(checked[0], checked[1], checked[2]))


# ------------------------------------------------------------------ the draws
def cell_key(coordinates: Mapping[str, Any]) -> str:
    """The canonical text of a cell's coordinates, e.g. ``"ground.mu_s=0.1;target.speed_mps=0.3"`` (keys sorted)."""
    return ";".join(f"{k}={_canonical_number(v)}" for k, v in sorted(coordinates.items()))


def _canonical_number(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))


def trial_entropy(seed: int, cell: str, trial: int) -> list[int]:
    """The entropy of trial ``trial`` of cell ``cell`` (:func:`cell_key`) under ``seed``: ``[seed, hash(cell), trial]``."""
    digest = int.from_bytes(hashlib.sha256(cell.encode("utf-8")).digest()[:16], "big")
    return [int(seed), digest, int(trial)]


def stream(seed: int, cell: str, trial: int, name: str) -> np.random.Generator:
    """The random generator of quantity ``name`` (a :data:`STREAMS` key) for one trial: PCG64 seeded by
    ``SeedSequence(trial_entropy(...), spawn_key=(STREAMS[name],))``."""
    sequence = np.random.SeedSequence(trial_entropy(seed, cell, trial), spawn_key=(STREAMS[name],))
    return np.random.Generator(np.random.PCG64(sequence))


def draw_trial(scenario: Any, seed: int, cell: str, trial: int) -> dict[str, Any]:
    """The scenario overrides of one trial (empty when the scenario randomises nothing).

    Parameters
    ----------
    scenario : Scenario
        The cell's scenario (the base scenario with the cell's coordinates applied): supplies the
        ``[randomize]`` table (``scenario.randomize``) and the nominal values the draws are added to.
    seed : int
        The run's seed (``--seed``), >= 0.
    cell : str
        :func:`cell_key` of the cell.
    trial : int
        Trial index within the cell, >= 0.

    Returns
    -------
    dict
        Dotted scenario key -> value, e.g. ``{"initial.com_offset_m": [0.0, 0.0123, 0.0]}``.
    """
    spec: Randomize = scenario.randomize
    out: dict[str, Any] = {}
    widths = np.asarray(spec.com_offset_m, dtype=float)
    if np.any(widths > 0.0):
        rng = stream(seed, cell, trial, "com_offset_m")
        unit = rng.uniform(-1.0, 1.0, size=3)
        nominal = np.asarray(scenario.initial_com_offset_m, dtype=float)
        out["initial.com_offset_m"] = [float(v) for v in nominal + unit * widths]
    return out
