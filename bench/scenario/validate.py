"""Validating a scenario table: the declared keys walked by one function, then the rules that relate several keys.

:func:`scenario_fields` turns a resolved scenario table (its base chain merged in: :mod:`bench.scenario.load`)
into the checked values of a :class:`bench.scenario.model.Scenario`. In order:

1. the defaults are merged in (:data:`bench.scenario.keys.DEFAULTS`);
2. the plant dataclass sections are built (:data:`bench.scenario.keys.SECTION_CLASSES`: they check their fields);
3. :func:`checked_keys` walks :data:`bench.scenario.keys.KEYS` (kind, range, allowed values; a derived default,
   :data:`bench.scenario.keys.DERIVED_DEFAULTS`, is taken from the key it follows);
4. ``[randomize]``, ``[[events]]``, ``[model]`` and ``[sensing]`` are parsed by their own modules; the optional
   ``[actuators]`` (:data:`bench.scenario.keys.OPTIONAL_SECTION_CLASSES`) is built where the file has it;
5. the rules that relate several keys are checked: the CoM offset bound, the height bounds, the gait's timing
   against the control period, what the MuJoCo plant cannot do, and the log's memory (:mod:`bench.scenario.memory`).

Every refusal is a :class:`~plant.exceptions.ScenarioError` naming the file, the dotted key, the value and what
is allowed. The file format: docs/harness.md ("Scenario files").
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from bench.scenario.events import parse_events, parse_model, parse_sensing
from bench.scenario.keys import (
    DEFAULTS,
    DERIVED_DEFAULTS,
    KEYS,
    LIST_SECTIONS,
    MAX_COM_OFFSET_M,
    OPTIONAL_SECTION_CLASSES,
    OWN_TABLE,
    PATH_DEFAULTS,
    SECTION_CLASSES,
    SECTIONS,
    Key,
)
from bench.scenario.memory import check_log_fits
from bench.scenario.randomize import Randomize, parse_randomize
from bench.scenario.randomize import check_against as check_randomize
from plant.exceptions import InputError, ScenarioError
from plant.path import PathParams


# ---------------------------------------------------------------- the table's shape
def checked_tables(data: Any, source: str) -> dict:
    """A deep copy of ``data`` after checking it is a table of known sections of known keys."""
    if not isinstance(data, Mapping):
        raise ScenarioError(source, "<top level>", data, "a table of sections")
    data = copy.deepcopy(dict(data))
    for section, table in data.items():
        if section not in SECTIONS:
            raise ScenarioError(source, section, table, f"a section, one of: {', '.join(SECTIONS)}")
        if section in LIST_SECTIONS:
            continue  # an array of tables: its parser validates it
        if not isinstance(table, Mapping):
            raise ScenarioError(source, section, table, "a table")
        for key in table:
            if key not in SECTIONS[section]:
                raise ScenarioError(source, f"{section}.{key}", table[key],
                                    f"a key of [{section}], one of: {', '.join(SECTIONS[section])}")
    return data


# ---------------------------------------------------------------- the whole scenario
def scenario_fields(data: Mapping[str, Any], source: str) -> dict[str, Any]:
    """The checked values of a scenario from its resolved table (every attribute of
    :class:`bench.scenario.model.Scenario` but ``source``, ``data`` and ``bases``).

    Raises
    ------
    ScenarioError
        Naming ``source`` and the first key whose value is not allowed.
    """
    tables = _with_defaults(data, source)
    built = {section: build_section(source, section, cls, tables[section]) for section, cls in SECTION_CLASSES.items()}
    values = checked_keys(tables, source, built)
    husky, ground, gait = built["robot"], built["ground"], built["gait"]
    path = build_section(source, "target", PathParams, {key: tables["target"][key] for key in PATH_DEFAULTS})
    _check_path(source, path, ground)
    randomize = parse_randomize(source, tables["randomize"])
    _check_com_offset(source, values["initial.com_offset_m"], randomize)
    _check_heights(source, values["run.min_height_m"], values["run.max_height_m"])
    control_dt_s = values["run.physics_dt_s"] * values["run.control_period_steps"]
    _check_gait_timing(source, gait.step_time_s, gait.stand_time_s, control_dt_s)
    end_s = gait.stand_time_s + values["run.n_steps"] * gait.step_time_s
    optional = {section: build_section(source, section, cls, data[section]) if section in data else None
                for section, cls in OPTIONAL_SECTION_CLASSES.items()}
    if values["plant.backend"] == "mujoco":
        _check_mujoco(source, ground, data.get("events"), walk_start_s=gait.stand_time_s, end_s=end_s)
    events = parse_events(source, data.get("events"), walk_start_s=gait.stand_time_s, end_s=end_s,
                          body_mass_kg=husky.mass)
    beliefs = {key: _derived(f"model.{key}", value, values, built) for key, value in tables["model"].items()}
    model = parse_model(source, beliefs)
    _check_workspace(source, model, optional["actuators"], values["plant.backend"])
    sensing = parse_sensing(source, tables["sensing"], tables["run"]["seed"])
    check_randomize(source, randomize, events, data.get("events"), sensing, end_s=end_s)
    check_log_fits(source, values["run.n_steps"], gait.stand_time_s, gait.step_time_s, control_dt_s)
    K = np.hstack([np.diag(values["controller.kp"]), np.diag(values["controller.kd"])])
    K.setflags(write=False)
    plain = {key.attribute: values[key.name] for key in KEYS if key.attribute}
    return dict(plain, husky=husky, ground=ground, gait=gait, K=K, mujoco=built["mujoco"], randomize=randomize,
                events=events, model=model, sensing=sensing, actuators=optional["actuators"], path=path)


def _with_defaults(data: Mapping[str, Any], source: str) -> dict[str, dict]:
    """Every section of tables with :data:`~bench.scenario.keys.DEFAULTS` under the file's keys; the scenario's own
    table with its name (default: the file's name, ``"unnamed"`` for a table given in code) and description."""
    tables = {section: {**DEFAULTS.get(section, {}), **data.get(section, {})}
              for section in SECTIONS if section not in LIST_SECTIONS}
    own = {"name": Path(source).stem if source != "<dict>" else "unnamed", "description": ""}
    tables[OWN_TABLE] = {**own, **tables[OWN_TABLE]}
    return tables


# ---------------------------------------------------------------- the declared keys
def checked_keys(tables: Mapping[str, Mapping[str, Any]], source: str, built: Mapping[str, Any]) -> dict[str, Any]:
    """Walk :data:`~bench.scenario.keys.KEYS` in order: dotted key -> its checked value.

    ``tables`` holds every section with its defaults merged in, ``built`` the plant dataclasses of
    :data:`~bench.scenario.keys.SECTION_CLASSES` (a derived default may be one of their fields).
    """
    values: dict[str, Any] = {}
    for key in KEYS:
        section, name = key.name.split(".")
        values[key.name] = checked_value(source, key, _derived(key.name, tables[section][name], values, built))
    return values


def _derived(dotted: str, value: Any, values: Mapping[str, Any], built: Mapping[str, Any]) -> Any:
    """``value``, or where it is ``None`` and :data:`~bench.scenario.keys.DERIVED_DEFAULTS` names the key it follows,
    that key's value (checked already, or a field of a built dataclass)."""
    if value is not None or dotted not in DERIVED_DEFAULTS:
        return value
    source_key = DERIVED_DEFAULTS[dotted]
    section, name = source_key.split(".")
    return getattr(built[section], name) if section in built else values[source_key]


def checked_value(source: str, key: Key, value: Any) -> Any:
    """``value`` checked against ``key`` (:class:`~bench.scenario.keys.Key`) and in its Python type (float, int,
    read-only array, bool, str, tuple of str); :class:`ScenarioError` naming ``source`` and the key otherwise."""
    if key.kind == "number":
        number = _number(source, key.name, value, key.minimum, key.strict)
        if key.maximum is not None and (number > key.maximum or (key.maximum_strict and number == key.maximum)):
            raise ScenarioError(source, key.name, number, key.range_text)
        return number
    if key.kind == "integer":
        return _integer(source, key.name, value, int(key.minimum))
    if key.kind == "vector":
        vector = _vector(source, key.name, value, key.size, key.minimum)
        vector.setflags(write=False)
        return vector
    if key.kind == "flag":
        if not isinstance(value, bool):
            raise ScenarioError(source, key.name, value, "true or false")
        return value
    if key.kind == "choice":
        if not isinstance(value, str) or value not in key.allowed:
            raise ScenarioError(source, key.name, value, f"one of: {', '.join(key.allowed)}")
        return value
    if key.kind == "count":
        if isinstance(value, bool) or not isinstance(value, int) or value not in key.allowed:
            raise ScenarioError(source, key.name, value, f"one of {list(key.allowed)}")
        return int(value)
    if key.kind in ("text", "name"):
        if not isinstance(value, str) or (key.kind == "name" and not value):
            raise ScenarioError(source, key.name, value, "a non-empty string" if key.kind == "name" else "a string")
        return value
    if key.kind == "paragraphs":
        if not isinstance(value, list) or not all(isinstance(n, str) for n in value):
            raise ScenarioError(source, key.name, value, "a list of strings (paragraphs)")
        return tuple(value)
    raise InputError("Key.kind", key.kind, "number, integer, vector, flag, choice, count, text, name or paragraphs")


def _number(source: str, key: str, value: Any, minimum: float | None = None, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(source, key, value, "a finite number")
    value = float(value)
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        raise ScenarioError(source, key, value, f"a number {'>' if strict else '>='} {minimum}")
    return value


def _integer(source: str, key: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ScenarioError(source, key, value, f"an integer >= {minimum}")
    return int(value)


def _vector(source: str, key: str, value: Any, size: int, minimum: float | None) -> np.ndarray:
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != size:
        raise ScenarioError(source, key, value, f"a list of {size} numbers")
    return np.array([_number(source, f"{key}[{i}]", v, minimum) for i, v in enumerate(value)])


# ---------------------------------------------------------------- the plant dataclass sections
def build_section(source: str, section: str, cls: type, table: Mapping[str, Any]) -> Any:
    """The plant dataclass ``cls`` built from ``[section]`` (numeric lists as arrays); its own checks' InputError
    becomes a :class:`ScenarioError` naming ``section.key``."""
    kwargs = {}
    for key, value in table.items():
        if isinstance(value, list):
            value = np.asarray(value, dtype=float) if _numeric_list(value) else value
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except InputError as exc:
        raise _section_error(source, section, table, exc) from None
    except (TypeError, ValueError) as exc:
        raise ScenarioError(source, section, table, f"valid {cls.__name__} fields ({exc})") from None


def _section_error(source: str, section: str, table: Mapping[str, Any], exc: InputError) -> ScenarioError:
    """The :class:`ScenarioError` of a plant dataclass's refusal ``exc`` (field ``"Class.key"``, or inside an array
    of tables ``"Class.key[k].field"``): ``section.key`` and the file's value, or the indexed field
    (``ground.patches[0].mu_s``) and the value the dataclass names, never the whole array."""
    field = exc.field.split(".", 1)[-1]
    key = field.split("[", 1)[0]
    if field == key:
        return ScenarioError(source, f"{section}.{key}", table.get(key, exc.value), exc.allowed)
    return ScenarioError(source, f"{section}.{field}", exc.value, exc.allowed)


def _numeric_list(value: list) -> bool:
    try:
        np.asarray(value, dtype=float)
        return True
    except (TypeError, ValueError):
        return False


# ---------------------------------------------------------------- rules that relate several keys
def _check_com_offset(source: str, com_offset_m: np.ndarray, randomize: Randomize) -> None:
    """Nominal plus randomised CoM offset within :data:`~bench.scenario.keys.MAX_COM_OFFSET_M` per axis."""
    for i, (nominal, width) in enumerate(zip(com_offset_m, randomize.com_offset_m)):
        if abs(nominal) + width > MAX_COM_OFFSET_M:
            key = "initial.com_offset_m" if width == 0.0 else "randomize.com_offset_m"
            raise ScenarioError(source, f"{key}[{i}]", width if width else float(nominal),
                                f"|initial.com_offset_m| + randomize.com_offset_m <= {MAX_COM_OFFSET_M} m per axis")


def _check_heights(source: str, min_height_m: float, max_height_m: float) -> None:
    """The fall bounds' height band is not empty."""
    if max_height_m <= min_height_m:
        raise ScenarioError(source, "run.max_height_m", max_height_m,
                            f"a height above run.min_height_m = {min_height_m}")


def _check_gait_timing(source: str, step_time_s: float, stand_time_s: float, control_dt_s: float) -> None:
    """The trot step and the standing phase are whole numbers of control periods, and the run starts standing."""
    for key, value in (("gait.step_time_s", step_time_s), ("gait.stand_time_s", stand_time_s)):
        ratio = value / control_dt_s
        if abs(ratio - round(ratio)) > 1e-6:
            raise ScenarioError(source, key, value, f"a multiple of the control period {control_dt_s:g} s "
                                "(physics_dt_s x control_period_steps)")
    if stand_time_s <= 0.0:
        raise ScenarioError(source, "gait.stand_time_s", stand_time_s,
                            "a standing phase > 0 s (the run starts on four feet)")


def _check_path(source: str, path: PathParams, ground: Any) -> None:
    """A path other than today's straight line (``[target] path``, a lateral speed or a yaw rate) is walked on level
    ground only: refused on a slope. Both plants walk it (issue 21 phase 2): the reference, the heading placement
    and the attitude stabiliser's yaw term live in the run context and the shared controller
    (``plant.gait_fast.controller``), which the MuJoCo plant runs too (docs/mujoco.md)."""
    if not path.steering:
        return
    key = "target.path" if path.path != "line" else ("target.yaw_rate_dps" if path.yaw_rate_dps else
                                                     "target.lateral_speed_mps")
    value = getattr(path, key.split(".")[1])
    if ground.slope_deg != 0.0:
        raise ScenarioError(source, key, value, "\"line\" with no lateral speed or yaw rate on a slope "
                            "(ground.slope_deg != 0; the curved references are level: docs/gait.md)")


def _check_workspace(source: str, model: Any, actuators: Any, backend: str) -> None:
    """``"workspace"`` in ``[model] constraints`` needs the plant's joint ranges: an ``[actuators]`` table with finite
    ``leg_length_m``, ``hip_frontal_rad`` and ``hip_sagittal_rad`` (the model believes the plant's ranges; the
    rows are the HROM's: refused with ``plant.backend = "mujoco"``)."""
    if not model.workspace:
        return
    if backend == "mujoco":
        raise ScenarioError(source, "model.constraints", list(model.constraints),
                            'no "workspace" with plant.backend = "mujoco" (the workspace rows are wired for the HROM '
                            "only; MuJoCo takes the [actuators] limits themselves: docs/mujoco.md section 8)")
    allowed = ('an [actuators] table with finite leg_length_m, hip_frontal_rad and hip_sagittal_rad ranges (required '
               'with "workspace" in model.constraints: the rows keep the plant\'s joint ranges)')
    if actuators is None:
        raise ScenarioError(source, "actuators", None, allowed)
    for name in ("leg_length_m", "hip_frontal_rad", "hip_sagittal_rad"):
        low, high = getattr(actuators, name)
        if not (math.isfinite(low) and math.isfinite(high)):
            raise ScenarioError(source, f"actuators.{name}", [low, high], allowed)


def _check_mujoco(source: str, ground: Any, event_tables: Any, *, walk_start_s: float, end_s: float) -> None:
    """What the MuJoCo plant cannot do: the regularised friction law, the HROM's terrain (slope, patches), pushes
    and payloads (they act on the HROM's packed body)."""
    if not ground.stick_slip:
        raise ScenarioError(source, "ground.model", ground.model,
                            "\"stick_slip\" with plant.backend = \"mujoco\" (the friction laws are the HROM's; "
                            "MuJoCo has its own contact model, set in [mujoco])")
    for key, value, unset in (("ground.slope_deg", ground.slope_deg, 0.0), ("ground.patches", ground.patches, ())):
        if value != unset:
            raise ScenarioError(source, key, value, f"{unset!r} with plant.backend = \"mujoco\" (the HROM's terrain)")
    parse_events(source, event_tables, walk_start_s=walk_start_s, end_s=end_s)  # the entries are valid tables
    for k, entry in enumerate(event_tables or ()):
        if entry["type"] in ("push", "payload"):
            raise ScenarioError(source, f"events[{k}].type", entry["type"], "no push or payload events with "
                                "plant.backend = \"mujoco\" (they act on the HROM's packed body)")
