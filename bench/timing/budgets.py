"""Timing budgets: load ``bench/timing/budgets.toml`` and compare replayed call times against it.

The file has tiers (``fast`` for the default test run, ``strict`` for ``pytest -m slow``, and their
``kernel_`` twins for the compiled steps) and a ``[compile]`` table (the first-run compile budgets, below); each
tier gives the replay protocol (observations,
repetitions, block size), the layer it times (``call`` or ``kernel``), per-enforcer median / p99
time limits [us] and ratio limits between enforcers. :func:`check_budgets`
turns a :meth:`bench.timing.replay.ReplayTiming.table` into one :class:`BudgetCheck` per limit and
:func:`format_checks` prints them as a measured-vs-budget table. ``[compile]`` maps a workload of
:mod:`bench.timing.compile` (``import``, ``run:erg``, ``compare``, ...) to the most CPU seconds its first run on
an empty numba cache may spend compiling; :func:`check_compile` checks one measured figure against it.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import pandas as pd

from plant.exceptions import InputError

#: The budgets file shipped with the package (user-editable).
DEFAULT_BUDGETS_PATH = Path(__file__).with_name("budgets.toml")

_QUANTITIES = {"median": "median_us", "p99": "p99_us"}

LAYERS = ("call", "kernel")
"""What a tier times: the Python call of ``command`` or the compiled step in a compiled loop."""


@dataclass(frozen=True)
class RatioLimit:
    """``quantity(numerator) / quantity(denominator) <= max_ratio``."""

    numerator: str
    denominator: str
    quantity: str
    max_ratio: float


@dataclass(frozen=True)
class BudgetTier:
    """One tier of budgets and the replay protocol that measures it.

    Attributes
    ----------
    name : str
        ``"fast"`` or ``"strict"`` (any table name of the file).
    observations, repetitions, block_size : int
        Replay protocol (see :func:`bench.timing.replay.replay_timing`).
    limits : dict[str, dict[str, float]]
        Enforcer -> {"median_us": limit, "p99_us": limit} [us].
    ratios : tuple[RatioLimit, ...]
        Ratio limits.
    layer : str
        What is timed: ``"call"`` (default: ``enforcer.command`` from Python, :mod:`bench.timing.replay`) or
        ``"kernel"`` (the compiled step inside a compiled loop, :mod:`bench.timing.kernel_loops`;
        ``grfbench time --kernel``).
    """

    name: str
    observations: int
    repetitions: int
    block_size: int
    limits: dict[str, dict[str, float]]
    ratios: tuple[RatioLimit, ...]
    layer: str = "call"

    @property
    def enforcers(self) -> tuple[str, ...]:
        """Every enforcer a limit or ratio of this tier mentions, in file order."""
        names = list(self.limits)
        for ratio in self.ratios:
            for name in (ratio.numerator, ratio.denominator):
                if name not in names:
                    names.append(name)
        return tuple(names)


@dataclass(frozen=True)
class Budgets:
    """The whole budgets file: the scenario to record, its tiers, and the first-run compile budgets
    (``compile_cpu_s``: workload name -> most compile CPU seconds on an empty cache)."""

    scenario: str
    tiers: dict[str, BudgetTier]
    path: str
    compile_cpu_s: dict[str, float] = field(default_factory=dict)

    def tier(self, name: str) -> BudgetTier:
        """Return tier ``name``; :class:`InputError` listing the tiers if absent."""
        if name not in self.tiers:
            raise InputError(f"{self.path}: tier", name, f"one of {sorted(self.tiers)}")
        return self.tiers[name]


def load_budgets(path: str | Path | None = None) -> Budgets:
    """Read and validate a budgets file (default: the packaged ``bench/timing/budgets.toml``).

    Raises
    ------
    InputError
        Naming the file and key for a missing file, bad TOML, an unknown key or a bad value.
    """
    where = Path(path) if path is not None else DEFAULT_BUDGETS_PATH
    try:
        data = tomllib.loads(where.read_text())
    except OSError as exc:
        raise InputError("budgets file", str(where), f"a readable TOML file ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}", "(file)", f"valid TOML ({exc})") from None
    file = str(where)
    scenario = data.pop("scenario", "short")
    if not isinstance(scenario, str) or not scenario:
        raise InputError(f"{file}: scenario", scenario, "a scenario name or path")
    compile_table = data.pop("compile", {})
    if not isinstance(compile_table, dict):
        raise InputError(f"{file}: compile", compile_table, "a table [compile] of workload = CPU seconds")
    compile_cpu_s = {str(k): _positive(f"{file}: compile.{k}", v) for k, v in compile_table.items()}
    tiers = {}
    for name, body in data.items():
        if not isinstance(body, dict):
            raise InputError(f"{file}: {name}", body, "a table [<tier>] (top-level keys: scenario)")
        tiers[name] = _tier(file, name, body)
    if not tiers:
        raise InputError(f"{file}", "(no tiers)", "at least one tier table, e.g. [fast]")
    return Budgets(scenario=scenario, tiers=tiers, path=file, compile_cpu_s=compile_cpu_s)


def _tier(file: str, name: str, body: Mapping[str, Any]) -> BudgetTier:
    known = {"observations", "repetitions", "block_size", "limits", "ratios", "layer"}
    for key in body:
        if key not in known:
            raise InputError(f"{file}: {name}.{key}", body[key], f"one of the keys {sorted(known)}")
    ints = {}
    for key, default in (("observations", 400), ("repetitions", 3), ("block_size", 50)):
        value = body.get(key, default)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise InputError(f"{file}: {name}.{key}", value, "an integer >= 1")
        ints[key] = value
    limits: dict[str, dict[str, float]] = {}
    for enforcer, entry in dict(body.get("limits", {})).items():
        if not isinstance(entry, dict):
            raise InputError(f"{file}: {name}.limits.{enforcer}", entry, "a table with median_us and/or p99_us")
        limits[enforcer] = {}
        for key, value in entry.items():
            if key not in ("median_us", "p99_us"):
                raise InputError(f"{file}: {name}.limits.{enforcer}.{key}", value, "median_us or p99_us")
            limits[enforcer][key] = _positive(f"{file}: {name}.limits.{enforcer}.{key}", value)
    ratios = []
    for i, entry in enumerate(body.get("ratios", [])):
        where = f"{file}: {name}.ratios[{i}]"
        if not isinstance(entry, dict):
            raise InputError(where, entry, "a table with numerator, denominator, quantity, max")
        unknown = set(entry) - {"numerator", "denominator", "quantity", "max"}
        if unknown:
            raise InputError(f"{where}.{sorted(unknown)[0]}", entry[sorted(unknown)[0]],
                             "numerator, denominator, quantity or max")
        for key in ("numerator", "denominator"):
            if not isinstance(entry.get(key), str) or not entry.get(key):
                raise InputError(f"{where}.{key}", entry.get(key), "an enforcer name")
        quantity = entry.get("quantity", "median")
        if quantity not in _QUANTITIES:
            raise InputError(f"{where}.quantity", quantity, f"one of {sorted(_QUANTITIES)}")
        ratios.append(RatioLimit(entry["numerator"], entry["denominator"], quantity,
                                 _positive(f"{where}.max", entry.get("max"))))
    layer = body.get("layer", "call")
    if layer not in LAYERS:
        raise InputError(f"{file}: {name}.layer", layer, f"one of {list(LAYERS)}")
    return BudgetTier(name, ints["observations"], ints["repetitions"], ints["block_size"], limits, tuple(ratios), layer)


def _positive(field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise InputError(field, value, "a finite number > 0")
    return float(value)


@dataclass(frozen=True)
class BudgetCheck:
    """One limit against its measurement. ``status`` is "ok", "FAIL" or "skipped" (enforcer not measured)."""

    what: str
    measured: float
    budget: float
    unit: str
    status: str
    note: str = ""


def check_compile(budgets: Budgets, workload: str, measured_cpu_s: float) -> BudgetCheck:
    """The first-run compile time of ``workload`` [CPU s] against ``budgets.compile_cpu_s[workload]``.

    Raises
    ------
    InputError
        If the file has no compile budget for ``workload`` (naming the ones it has).
    """
    if workload not in budgets.compile_cpu_s:
        raise InputError(f"{budgets.path}: compile", workload, f"one of {sorted(budgets.compile_cpu_s)}")
    budget = budgets.compile_cpu_s[workload]
    status = "ok" if measured_cpu_s <= budget else "FAIL"
    return BudgetCheck(f"{workload}: first-run compile", float(measured_cpu_s), budget, "CPU s", status,
                       "on an empty numba cache (python -m bench.timing.compile)")


def check_budgets(timing: pd.DataFrame, tier: BudgetTier) -> list[BudgetCheck]:
    """Compare a timing table (:data:`bench.timing.replay.TIMING_COLUMNS`) with a tier's limits.

    An enforcer absent from ``timing`` (not available on this machine) is ``skipped``;
    one that failed during the replay is ``FAIL``.
    """
    rows = {str(r["enforcer"]): r for r in timing.to_dict("records")}
    checks: list[BudgetCheck] = []

    def measured(name: str, column: str) -> tuple[float, str]:
        if name not in rows:
            return math.nan, "skipped"
        if rows[name]["status"] != "ok":
            return math.nan, "FAIL"
        return float(rows[name][column]), ""

    for enforcer, entry in tier.limits.items():
        for key, limit in entry.items():
            value, state = measured(enforcer, key)
            label = f"{enforcer} {key.removesuffix('_us')}"
            note = rows[enforcer]["error"] if state == "FAIL" else ("not available" if state == "skipped" else "")
            checks.append(BudgetCheck(label, value, limit, "us", state or ("ok" if value <= limit else "FAIL"), note))
    for ratio in tier.ratios:
        column = _QUANTITIES[ratio.quantity]
        num, s1 = measured(ratio.numerator, column)
        den, s2 = measured(ratio.denominator, column)
        label = f"{ratio.numerator}/{ratio.denominator} {ratio.quantity}"
        state = "FAIL" if "FAIL" in (s1, s2) else ("skipped" if "skipped" in (s1, s2) else "")
        value = num / den if not state and den > 0 else math.nan
        checks.append(BudgetCheck(label, value, ratio.max_ratio, "x",
                                  state or ("ok" if value <= ratio.max_ratio else "FAIL")))
    return checks


def failures(checks: list[BudgetCheck]) -> list[BudgetCheck]:
    """The checks whose status is FAIL."""
    return [c for c in checks if c.status == "FAIL"]


def format_checks(checks: list[BudgetCheck], title: str = "timing budgets") -> str:
    """A plain-text table: what, measured, budget, status (and a note)."""
    header = ("what", "measured", "budget", "status", "note")
    lines = [
        (
            c.what,
            "n/a" if math.isnan(c.measured) else f"{c.measured:.3g} {c.unit}",
            f"<= {c.budget:.3g} {c.unit}",
            c.status,
            c.note[:60],
        )
        for c in checks
    ]
    widths = [max(len(h), *(len(r[i]) for r in lines)) if lines else len(h) for i, h in enumerate(header)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [title, fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    out += [fmt.format(*r).rstrip() for r in lines]
    return "\n".join(out)
