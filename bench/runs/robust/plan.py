"""The plan of a robustness map: the varied keys, the cells of their grid, and every trial with its draws.

A *cell* is one point of the grid of one or two varied scenario keys (``--vary``); a *trial* is one
closed-loop run of one enforcer in one cell, with the scenario overrides drawn for trial ``k`` of that
cell (:func:`bench.scenario.randomize.draw_trial`: the same for every enforcer, common random numbers). Everything
here is decided before anything runs, so bad input fails up front and nothing is written.

A trial's fingerprint hashes everything that determines its numbers: the scenario text (after ``--set``),
the cell's coordinates, its draws, the enforcer (label, registry name, options) and the fingerprinted
sources that determine a closed-loop run (:func:`bench.store.fingerprint.closed_loop_digest`: a change to the
statistics alone rewrites the tables without rerunning a trial). A finished trial whose fingerprint matches is never
run again, so an interrupted map resumes, a longer ``--trials`` or a grid with more values reuses what is
done, and a code change reruns everything.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

from bench.runs import sweep as _sweep
from bench.runs.robust.success import SuccessRule
from bench.scenario import randomize as _randomize
from bench.scenario.memory import available_memory_bytes
from bench.store.fingerprint import closed_loop_digest
from plant.exceptions import InputError, ScenarioError

MAX_VARIED_KEYS = 2
"""One varied key (a success curve) or two (a map)."""

MAX_TRIALS_TOTAL = 1_000_000
"""Cells x trials x enforcers of one command."""

MAX_CELLS = 100_000
"""Cells of one map (the product of the ``--vary`` lengths), checked before any value is resolved. Planning builds and
validates every cell's scenario, measured at 0.23-0.71 ms per cell on this 2-core machine as its load varies (10,000
cells of ``short`` in 2.3-7.1 s, 76 MB more resident memory): 100,000 cells are up to a minute of planning before the
first trial, and their scenarios about 100,000 x :data:`PLAN_BYTES_PER_CELL` = 0.8 GB; the 10^6 cells the trial cap
allows would be 4-12 min and 8 GB with nothing to show (a 316 x 316 map is the largest square one)."""

PLAN_BYTES_PER_CELL = 8_200
"""Peak memory one cell costs [bytes]: its validated scenario and coordinates (tracemalloc over the plan of 2,000
cells of ``short``, one trial each: 16.4 MB)."""

PLAN_BYTES_PER_TRIAL = 4_900
"""Peak memory one trial costs over the whole command [bytes]: its planned draws and fingerprint (760, tracemalloc
over the plan of 2,000 trials) and its record, row of ``trials.parquet`` and share of the tables (4,100, over
the run of the same 2,000 trials)."""

REFERENCE_RATE_STEPS_PER_S = 50_000.0
"""Physics steps per second assumed for a closed-loop run when sizing task batches (the cheapest enforcers
run 40,000-100,000 on this machine under load; docs/benchmark.md)."""


@dataclass(frozen=True)
class Axis:
    """One varied key: its full dotted scenario key and its values (in grid order)."""

    key: str
    values: tuple[Any, ...]


@dataclass(frozen=True)
class Cell:
    """One point of the grid.

    Attributes
    ----------
    index : int
        Position in grid order (the first axis varies slowest).
    coordinates : dict
        Varied key -> value, in axis order.
    key : str
        :func:`bench.scenario.randomize.cell_key` of the coordinates (what the draws depend on).
    scenario : Scenario
        The base scenario with the coordinates applied.
    """

    index: int
    coordinates: dict[str, Any]
    key: str
    scenario: Any = field(repr=False)


@dataclass(frozen=True)
class Trial:
    """One closed-loop run: enforcer ``label`` in cell ``cell``, trial ``trial``, with the drawn ``overrides``.

    ``scenario`` is the cell's scenario (the draws are applied where the trial runs); ``runner`` replaces
    :func:`bench.run` (tests; must be picklable for other processes).
    """

    trial_id: str
    cell: int
    trial: int
    label: str
    name: str
    options: dict[str, Any]
    overrides: dict[str, Any]
    fingerprint: str
    scenario: Any = field(repr=False)
    runner: Callable[..., Any] | None = field(default=None, repr=False)


@dataclass(frozen=True)
class Plan:
    """Everything ``grfbench robust`` will run, resolved and validated.

    Attributes
    ----------
    scenario_arg : str
        The scenario as given (name or path).
    scenario : Scenario
        The base scenario (``--set`` applied).
    overrides : dict
        The ``--set`` overrides.
    axes : tuple of Axis
    cells : tuple of Cell
    enforcers : tuple
        Enforcer specs (``label``, ``name``, ``options``), in the order given.
    trials_per_cell : int
    seed : int
    success : SuccessRule
    trials : tuple of Trial
        Grid order: cell, then trial index, then enforcer.
    """

    scenario_arg: str
    scenario: Any = field(repr=False)
    overrides: dict[str, Any] = field(default_factory=dict)
    axes: tuple[Axis, ...] = ()
    cells: tuple[Cell, ...] = field(default=(), repr=False)
    enforcers: tuple[Any, ...] = ()
    trials_per_cell: int = 1
    seed: int = 0
    success: SuccessRule = field(default_factory=SuccessRule)
    trials: tuple[Trial, ...] = field(default=(), repr=False)

    @property
    def keys(self) -> tuple[str, ...]:
        """The varied keys, in axis order (also the coordinate columns of the tables)."""
        return tuple(a.key for a in self.axes)

    @property
    def labels(self) -> tuple[str, ...]:
        """Enforcer labels in the order given."""
        return tuple(s.label for s in self.enforcers)

    def definition(self) -> dict[str, Any]:
        """What, beside the scenario text and the enforcers, defines the result (metadata ``robust``; fingerprinted)."""
        return {
            "vary": [{"key": a.key, "values": list(a.values)} for a in self.axes],
            "trials": self.trials_per_cell,
            "seed": self.seed,
            "success": self.success.extra,
        }

    def physics_steps_per_trial(self) -> int:
        """Physics steps of the longest cell's run (stand + walk), for sizing batches."""
        steps = [round(c.scenario.duration_s / c.scenario.physics_dt_s) for c in self.cells]
        return int(max(steps)) if steps else 0


def parse_vary(scenario: Any, texts: Sequence[str]) -> tuple[Axis, ...]:
    """Resolve one or two ``--vary KEY=START:STOP:STEP`` (or ``KEY=V1,V2``) against ``scenario``.

    Raises
    ------
    InputError
        Naming ``--vary``: none or more than two, a malformed grid, a key the scenario does not have
        (or an ambiguous bare key), a value it refuses, the same key twice, or a key of ``[scenario]``
        (the name and description change no number).
    """
    texts = list(texts)
    if not 1 <= len(texts) <= MAX_VARIED_KEYS:
        raise InputError("--vary", " ".join(texts) or "(none)", "one or two --vary KEY=START:STOP:STEP")
    grids = [_sweep.parse_grid(text, field="--vary") for text in texts]
    n_cells = math.prod(len(values) for _, values in grids)
    if n_cells > MAX_CELLS:
        raise InputError("--vary", " x ".join(f"{key} ({len(values)} values)" for key, values in grids),
                         f"at most {MAX_CELLS} cells in all (this grid has {n_cells}): planning validates every "
                         f"cell's scenario, up to 0.7 ms and {PLAN_BYTES_PER_CELL // 1000} kB each")
    axes = []
    for grid in grids:
        key, values = _sweep.resolve_grid(scenario, grid, field="--vary")
        if key.split(".", 1)[0] == "scenario":
            raise InputError("--vary", key, "a key that changes the run (not the scenario's name or description)")
        if any(a.key == key for a in axes):
            raise InputError("--vary", " ".join(texts), f"two different keys ({key} is given twice)")
        drawn = _drawn_keys(scenario)
        if key in drawn or any(key.startswith(d + "[") for d in drawn):
            raise InputError("--vary", key,
                             "a key that [randomize] does not draw "
                             f"({drawn[key.split('[')[0]] if key in drawn else ''}"
                             "every trial would overwrite the cell's value: "
                             "vary the nominal another way or drop the draw)")
        axes.append(Axis(key, tuple(values)))
    return tuple(axes)


def check_plan_fits(n_cells: int, n_trials: int, trials: int) -> None:
    """Refuse a map whose plan, records and tables would not fit in the memory available.

    Parameters
    ----------
    n_cells, n_trials : int
        Cells of the grid, and trials in all (cells x trials per cell x enforcers).
    trials : int
        ``--trials`` (for the message).

    Raises
    ------
    InputError
        Naming ``--trials``, the estimate (:data:`PLAN_BYTES_PER_CELL`, :data:`PLAN_BYTES_PER_TRIAL`) and the memory
        available (:func:`bench.scenario.memory.available_memory_bytes`).
    """
    need = n_cells * PLAN_BYTES_PER_CELL + n_trials * PLAN_BYTES_PER_TRIAL
    memory = available_memory_bytes()
    if need > memory:
        raise InputError("--trials", trials,
                         f"a map that fits in the {memory / 1e9:.3g} GB of memory available: {n_cells} cells x "
                         f"{PLAN_BYTES_PER_CELL} bytes + {n_trials} trials x {PLAN_BYTES_PER_TRIAL} bytes "
                         f"(plan, records and tables) = {need / 1e9:.3g} GB")


def _drawn_keys(scenario: Any) -> dict[str, str]:
    """The scenario keys whose value a trial's draw replaces outright (not added to): ``run.seed`` under
    ``randomize.sensing_seed`` -> the ``[randomize]`` key that draws it."""
    out = {}
    if scenario.randomize.sensing_seed:
        out["run.seed"] = "randomize.sensing_seed draws run.seed; "
    return out


def trial_fingerprint(scenario_text: str, coordinates: Mapping[str, Any], overrides: Mapping[str, Any], label: str,
                      name: str, options: Mapping[str, Any], sources: str) -> str:
    """SHA-256 (16 hex digits) of everything that determines one trial's numbers."""
    blob = json.dumps({"scenario": scenario_text, "cell": dict(coordinates), "draws": dict(overrides), "label": label,
                       "name": name, "options": dict(options), "sources": sources}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()[:16]


def make_plan(*, scenario: Any, scenario_arg: str, overrides: Mapping[str, Any], vary: Sequence[str],
              enforcers: Sequence[Any], trials: int, seed: int = 0, success: str | None = None,
              runner: Callable[..., Any] | None = None) -> Plan:
    """Resolve and validate a robustness map (nothing runs, nothing is written).

    Parameters
    ----------
    scenario : Scenario
        The loaded scenario with the ``--set`` ``overrides`` applied.
    vary : sequence of str
        One or two ``--vary`` texts.
    enforcers : sequence of EnforcerSpec
        Each with ``label``, ``name`` and ``options``.
    trials : int
        Trials per cell and enforcer, >= 1; more than 1 needs a scenario that randomises something.
    seed : int
        >= 0; the draws of every trial derive from it (:mod:`bench.scenario.randomize`).
    success : str, optional
        ``--success`` expression (:mod:`bench.runs.robust.success`).

    Raises
    ------
    InputError
        Naming the option at fault (``--vary``, ``--trials``, ``--seed``, ``--success``, ``--enforcers``).
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise InputError("--trials", trials, "an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError("--seed", seed, "an integer >= 0")
    if not enforcers:
        raise InputError("--enforcers", "", "at least one enforcer")
    rule = SuccessRule(success or "")
    axes = parse_vary(scenario, vary)
    n_cells = 1
    for axis in axes:
        n_cells *= len(axis.values)
    total = n_cells * trials * len(enforcers)
    if total > MAX_TRIALS_TOTAL:
        raise InputError("--trials", trials,
                         f"at most {MAX_TRIALS_TOTAL} runs in all (cells x trials x enforcers = {total})")
    check_plan_fits(n_cells, total, trials)
    cells = []
    for index, values in enumerate(itertools.product(*(a.values for a in axes))):
        coordinates = {a.key: v for a, v in zip(axes, values)}
        try:
            cell_scenario = scenario.with_overrides(coordinates)
        except ScenarioError as exc:
            raise InputError("--vary", _randomize.cell_key(coordinates),
                             f"a combination the scenario accepts ({' '.join(str(exc).split())})") from None
        if trials > 1 and not cell_scenario.randomize.active:
            raise InputError("--trials", trials,
                             "1 for a scenario that randomises nothing (every trial would be the same run): "
                             "declare what a trial draws in its [randomize] table, "
                             "e.g. --set randomize.com_offset_m=[0.0,0.02,0.0]")
        cells.append(Cell(index, coordinates, _randomize.cell_key(coordinates), cell_scenario))
    text = scenario.to_toml_text()
    sources = closed_loop_digest()
    planned = []
    for cell in cells:
        for k in range(trials):
            draws = _randomize.draw_trial(cell.scenario, seed, cell.key, k)
            if k == 0 and draws:  # every draw lies inside bounds the scenario checked; build one to be sure
                try:
                    cell.scenario.with_overrides(draws)
                except ScenarioError as exc:
                    raise InputError("[randomize]", draws,
                                     f"draws the scenario accepts ({' '.join(str(exc).split())})") from None
            for spec in enforcers:
                planned.append(Trial(
                    trial_id=f"{cell.key}|{k}|{spec.label}", cell=cell.index, trial=k, label=spec.label, name=spec.name,
                    options=dict(spec.options), overrides=draws,
                    fingerprint=trial_fingerprint(text, cell.coordinates, draws, spec.label, spec.name, spec.options,
                                                  sources),
                    scenario=cell.scenario, runner=runner))
    return Plan(scenario_arg=scenario_arg, scenario=scenario, overrides=dict(overrides), axes=axes, cells=tuple(cells),
                enforcers=tuple(enforcers), trials_per_cell=trials, seed=seed, success=rule, trials=tuple(planned))
