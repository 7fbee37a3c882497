"""Disturbances, model mismatch and sensor noise of a scenario: ``[[events]]``, ``[model]``, ``[sensing]``.

The stress scenarios' additions (docs/harness.md, "Stress scenarios"), parsed and validated here so that
:mod:`bench.scenario` only calls :func:`parse_events`, :func:`parse_model` and :func:`parse_sensing`.
Every bad key or value raises :class:`~plant.exceptions.ScenarioError` naming the key
(``events[1].force_N``), the value and what is allowed.

* ``[[events]]``, each with ``type`` and ``t_s`` (time from the start of the run, the standing phase
  included) [s]:

  - ``push``: ``force_N = [fx, fy, fz]`` (world) on the body CoM for ``duration_s``;
  - ``speed``: the target speed becomes ``speed_mps`` (a step, or linearly over ``ramp_s``; walking only);
  - ``payload``: the plant's body mass grows by ``mass_kg`` (inertia scaled with it); the controller and
    the enforcers keep believing ``[model] mass``.

* ``[model]``: what the controller and the enforcers believe where it differs from the truth: ``mass`` [kg]
  and ``mu_s`` (defaults, in :data:`bench.scenario.DEFAULTS`: the true values at t = 0), ``friction = "nominal"``
  (``model.mu_s`` everywhere: the enforcers do not know a patch) or ``"under_feet"`` (the smaller true static
  coefficient under the two stance feet: a perfect friction estimator).

* ``[sensing]``: standard deviations of Gaussian noise on what the controller and the enforcers observe:
  ``position_m``, ``velocity_mps`` (the CoM), ``attitude_rad`` (a rotation vector), ``angular_velocity_rps``
  (body frame); drawn once per control step from ``[run] seed``. The plant and the log's true state are
  unaffected; the log also records the observed ``x_p``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from governors.tip import DEFAULT_WORKSPACE_PREVIEW_S
from plant.exceptions import ScenarioError

EVENT_TYPES = ("push", "speed", "payload")
"""The ``type`` values an ``[[events]]`` entry may have."""

FRICTION_BELIEFS = ("nominal", "under_feet")
"""The values of ``[model] friction``."""

MODEL_KEYS = ("mass", "mu_s", "friction", "pyramid", "pyramid_faces", "constraints", "force_max_N",
              "workspace_preview_s")
"""Keys of ``[model]`` (``pyramid``, the TIP rows' face coefficient, is validated by :mod:`bench.scenario`)."""
CONSTRAINT_CLASSES = ("unilateral", "friction", "force_bound", "workspace")
"""The row classes ``[model] constraints`` may list (docs/tip.md); ``unilateral`` and ``friction`` must both be on."""
REQUIRED_CONSTRAINTS = ("unilateral", "friction")
"""The row classes every run keeps (the paper's rows: the enforcers are built around them)."""
PLANNED_CONSTRAINTS: tuple[str, ...] = ()
"""Row classes planned but not built: refused with "not implemented yet"."""
DEFAULT_CONSTRAINTS = ("unilateral", "friction")
"""``[model] constraints`` by default: the paper's rows, as before the key existed."""

SENSING_KEYS = ("position_m", "velocity_mps", "attitude_rad", "angular_velocity_rps")

_EVENT_KEYS: dict[str, dict[str, bool]] = {  # key -> required
    "push": {"type": True, "t_s": True, "force_N": True, "duration_s": True},
    "speed": {"type": True, "t_s": True, "speed_mps": True, "ramp_s": False},
    "payload": {"type": True, "t_s": True, "mass_kg": True},
}


@dataclass(frozen=True)
class Event:
    """One scheduled disturbance.

    Attributes
    ----------
    kind : {"push", "speed", "payload"}
    t_s : float
        Start, from the start of the run [s].
    force_N : tuple of 3 floats
        ``push``: the world force on the CoM [N] (zeros otherwise).
    duration_s : float
        ``push``: how long it acts [s]; ``speed``: the ramp ``ramp_s`` [s] (0: a step); ``payload``: 0.
    speed_mps : float
        ``speed``: the new target speed [m/s] (NaN otherwise).
    mass_kg : float
        ``payload``: the mass added to the body [kg] (0 otherwise).
    """

    kind: str
    t_s: float
    force_N: tuple[float, float, float] = (0.0, 0.0, 0.0)
    duration_s: float = 0.0
    speed_mps: float = math.nan
    mass_kg: float = 0.0

    @property
    def end_s(self) -> float:
        """End of the event's transient [s]: the push's end, the speed ramp's end; a payload stays."""
        return self.t_s + self.duration_s

    def label(self) -> str:
        """A short description for figures and reports (``push [0, 30, 0] N 0.1 s``)."""
        if self.kind == "push":
            return f"push {[round(f, 3) for f in self.force_N]} N for {self.duration_s:g} s"
        if self.kind == "speed":
            ramp = f" over {self.duration_s:g} s" if self.duration_s > 0 else ""
            return f"speed to {self.speed_mps:g} m/s{ramp}"
        return f"payload +{self.mass_kg:g} kg"


@dataclass(frozen=True)
class ModelBelief:
    """What the controller and the enforcers believe (``[model]``).

    Attributes
    ----------
    mass_kg : float
        The mass in the enforcers' observation and the TIP rows [kg].
    mu_s : float
        The static friction coefficient they use with ``friction = "nominal"``.
    friction : {"nominal", "under_feet"}
        ``"nominal"``: ``mu_s`` everywhere; ``"under_feet"``: the smaller true coefficient under the two
        stance feet, per control step.
    constraints : tuple of str
        The TIP row classes the enforcers enforce (``[model] constraints``, of :data:`CONSTRAINT_CLASSES`; default
        ``("unilateral", "friction")``, the paper's rows).
    force_max_N : float
        The force bound along each stance leg's axis the model believes (``[model] force_max_N``) [N]; ``inf``
        without ``"force_bound"``.
    workspace_preview_s : float
        The preview time ``T`` of the workspace rows (``[model] workspace_preview_s``, default
        :data:`governors.tip.DEFAULT_WORKSPACE_PREVIEW_S`) [s]; read only with ``"workspace"`` (the rows then need
        the plant's ``[actuators]`` joint ranges, which the model believes).
    """

    mass_kg: float
    mu_s: float
    friction: str = "nominal"
    constraints: tuple[str, ...] = DEFAULT_CONSTRAINTS
    force_max_N: float = math.inf
    workspace_preview_s: float = DEFAULT_WORKSPACE_PREVIEW_S

    @property
    def under_feet(self) -> bool:
        """True for the perfect friction estimator."""
        return self.friction == "under_feet"

    @property
    def force_bound(self) -> bool:
        """True with the force-bound rows on (``[model] constraints`` holds ``"force_bound"``)."""
        return "force_bound" in self.constraints

    @property
    def workspace(self) -> bool:
        """True with the workspace rows on (``[model] constraints`` holds ``"workspace"``)."""
        return "workspace" in self.constraints


@dataclass(frozen=True)
class SensingNoise:
    """Standard deviations of the observation noise (``[sensing]``) and the seed (``[run] seed``).

    Attributes
    ----------
    position_m, velocity_mps : float
        CoM position [m] and velocity [m/s], per axis.
    attitude_rad : float
        Attitude, per axis of a rotation vector applied to the true attitude [rad].
    angular_velocity_rps : float
        Body angular velocity, per axis [rad/s].
    seed : int
        Seed of the noise generator (``numpy.random.default_rng``).
    """

    position_m: float = 0.0
    velocity_mps: float = 0.0
    attitude_rad: float = 0.0
    angular_velocity_rps: float = 0.0
    seed: int = 0

    @property
    def active(self) -> bool:
        """True if any standard deviation is above zero."""
        return any(v > 0.0 for v in (self.position_m, self.velocity_mps, self.attitude_rad, self.angular_velocity_rps))

    def draw(self, n_rows: int) -> np.ndarray:
        """The noise of ``n_rows`` control steps (n_rows, 12): position, velocity, attitude, angular velocity.

        Reproducible: the same seed gives the same array.
        """
        rng = np.random.default_rng(self.seed)
        std = np.repeat([self.position_m, self.velocity_mps, self.attitude_rad, self.angular_velocity_rps], 3)
        return rng.standard_normal((n_rows, 12)) * std


# ---------------------------------------------------------------- parsing
def _number(source: str, key: str, value: Any, *, minimum: float | None = None, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(source, key, value, "a finite number")
    value = float(value)
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        raise ScenarioError(source, key, value, f"a number {'>' if strict else '>='} {minimum:g}")
    return value


def parse_events(source: str, entries: Any, *, walk_start_s: float, end_s: float,
                 body_mass_kg: float = math.inf) -> tuple[Event, ...]:
    """Validate the ``[[events]]`` array and return the events in time order.

    Parameters
    ----------
    source : str
        The scenario file (for the messages).
    entries : list of tables, or None
        The ``events`` array of the TOML file.
    walk_start_s, end_s : float
        Start of walking and end of the run [s]: every event starts in ``[0, end_s)``, a speed change at or
        after ``walk_start_s``.
    body_mass_kg : float
        The plant's body mass [kg]: the payloads (which may be negative, a load dropped) must leave it > 0.
    """
    if entries is None:
        return ()
    if not isinstance(entries, list):
        raise ScenarioError(source, "events", entries, "an array of tables ([[events]] entries)")
    events = []
    for k, entry in enumerate(entries):
        where = f"events[{k}]"
        if not isinstance(entry, Mapping):
            raise ScenarioError(source, where, entry, "a table with type and t_s")
        kind = entry.get("type")
        if kind not in EVENT_TYPES:
            raise ScenarioError(source, f"{where}.type", kind, f"one of: {', '.join(EVENT_TYPES)}")
        allowed = _EVENT_KEYS[kind]
        for key in entry:
            if key not in allowed:
                raise ScenarioError(source, f"{where}.{key}", entry[key],
                                    f"a key of a {kind} event, one of: {', '.join(allowed)}")
        for key, required in allowed.items():
            if required and key not in entry:
                raise ScenarioError(source, f"{where}.{key}", None, f"a value (a {kind} event needs {key})")
        t = _number(source, f"{where}.t_s", entry["t_s"], minimum=0.0)
        if t >= end_s:
            raise ScenarioError(source, f"{where}.t_s", t, f"a time in [0, {end_s:g}) s (the run's duration)")
        if kind == "push":
            force = entry["force_N"]
            if not isinstance(force, list) or len(force) != 3:
                raise ScenarioError(source, f"{where}.force_N", force, "a list of 3 numbers [fx, fy, fz] (world) [N]")
            f = tuple(_number(source, f"{where}.force_N[{i}]", v) for i, v in enumerate(force))
            duration = _number(source, f"{where}.duration_s", entry["duration_s"], minimum=0.0, strict=True)
            events.append(Event("push", t, force_N=f, duration_s=duration))
        elif kind == "speed":
            if t < walk_start_s:
                raise ScenarioError(source, f"{where}.t_s", t,
                                    f"a time at or after the start of walking, {walk_start_s:g} s")
            speed = _number(source, f"{where}.speed_mps", entry["speed_mps"])
            ramp = _number(source, f"{where}.ramp_s", entry.get("ramp_s", 0.0), minimum=0.0)
            events.append(Event("speed", t, duration_s=ramp, speed_mps=speed))
        else:
            mass = _number(source, f"{where}.mass_kg", entry["mass_kg"])
            events.append(Event("payload", t, mass_kg=mass))
    order = sorted(range(len(events)), key=lambda k: events[k].t_s)  # stable: entries at one time keep their order
    _check_sequence(source, [(k, events[k]) for k in order], body_mass_kg)
    return tuple(events[k] for k in order)


def _check_sequence(source: str, timeline: list[tuple[int, Event]], body_mass_kg: float) -> None:
    """The rules that relate several ``[[events]]`` entries, ``timeline`` their (index in the file, event) in time
    order: the payloads leave the body mass > 0 kg, the speed changes do not overlap. A refusal names the entry
    (``events[k].mass_kg``, ``events[k].t_s``) and the other entry it conflicts with."""
    mass = body_mass_kg
    for k, e in timeline:
        mass += e.mass_kg
        if e.kind == "payload" and not mass > 0.0:
            raise ScenarioError(source, f"events[{k}].mass_kg", e.mass_kg,
                                f"payloads that leave the body mass > 0 kg (here {mass:g} kg)")
    speeds = [(k, e) for k, e in timeline if e.kind == "speed"]
    for (ka, a), (kb, b) in zip(speeds, speeds[1:]):
        if b.t_s < a.end_s:
            raise ScenarioError(source, f"events[{kb}].t_s", b.t_s,
                                f"speed changes that do not overlap (this one starts inside the ramp of events[{ka}], "
                                f"{a.t_s:g}-{a.end_s:g} s)")


def parse_model(source: str, table: Mapping[str, Any]) -> ModelBelief:
    """Validate ``[model]`` (the complete table: :data:`bench.scenario.DEFAULTS` merged in and ``mass``, ``mu_s``
    resolved to the truth where the file leaves them out)."""
    for key in table:
        if key not in MODEL_KEYS:
            raise ScenarioError(source, f"model.{key}", table[key],
                                f"a key of [model], one of: {', '.join(MODEL_KEYS)}")
    mass = _number(source, "model.mass", table["mass"], minimum=0.0, strict=True)
    mu = _number(source, "model.mu_s", table["mu_s"], minimum=0.0, strict=True)
    friction = table["friction"]
    if friction not in FRICTION_BELIEFS:
        raise ScenarioError(source, "model.friction", friction, f"one of: {', '.join(FRICTION_BELIEFS)}")
    constraints = parse_constraints(source, table.get("constraints", list(DEFAULT_CONSTRAINTS)))
    force_max = table.get("force_max_N", math.inf)  # inf (the default): not given
    unset = isinstance(force_max, float) and force_max == math.inf
    if "force_bound" in constraints:
        if unset:
            raise ScenarioError(source, "model.force_max_N", force_max,
                                'a finite force bound > 0 N (required with "force_bound" in model.constraints)')
        force_max = _number(source, "model.force_max_N", force_max, minimum=0.0, strict=True)
    else:
        if not unset:  # checked, unused without the row class
            _number(source, "model.force_max_N", force_max, minimum=0.0, strict=True)
        force_max = math.inf
    preview = table.get("workspace_preview_s", DEFAULT_WORKSPACE_PREVIEW_S)
    preview = _number(source, "model.workspace_preview_s", preview, minimum=0.0, strict=True)
    return ModelBelief(mass_kg=mass, mu_s=mu, friction=friction, constraints=constraints, force_max_N=force_max,
                       workspace_preview_s=preview)


def parse_constraints(source: str, value: Any) -> tuple[str, ...]:
    """``[model] constraints`` checked: a list of distinct row classes of :data:`CONSTRAINT_CLASSES` holding both
    :data:`REQUIRED_CONSTRAINTS`; returned in the order of :data:`CONSTRAINT_CLASSES`."""
    allowed = f"a list of distinct row classes of: {', '.join(CONSTRAINT_CLASSES)} (unilateral and friction required)"
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise ScenarioError(source, "model.constraints", value, allowed)
    for name in value:
        if name in PLANNED_CONSTRAINTS:
            raise ScenarioError(source, "model.constraints", list(value),
                                f'row classes implemented so far ("{name}" rows are not implemented yet): '
                                f"{', '.join(CONSTRAINT_CLASSES)}")
        if name not in CONSTRAINT_CLASSES:
            raise ScenarioError(source, "model.constraints", list(value), allowed)
    if len(set(value)) != len(value):
        raise ScenarioError(source, "model.constraints", list(value), allowed + ", each once")
    missing = [name for name in REQUIRED_CONSTRAINTS if name not in value]
    if missing:
        raise ScenarioError(source, "model.constraints", list(value),
                            f"lists that keep {' and '.join(REQUIRED_CONSTRAINTS)} (removing {', '.join(missing)} "
                            "is not supported: every enforcer is built around the paper's rows)")
    return tuple(name for name in CONSTRAINT_CLASSES if name in value)


def parse_sensing(source: str, table: Mapping[str, Any], seed: Any) -> SensingNoise:
    """Validate ``[sensing]`` (the complete table; standard deviations >= 0) and ``[run] seed`` (an integer >= 0)."""
    for key in table:
        if key not in SENSING_KEYS:
            raise ScenarioError(source, f"sensing.{key}", table[key],
                                f"a key of [sensing], one of: {', '.join(SENSING_KEYS)}")
    values = {key: _number(source, f"sensing.{key}", table[key], minimum=0.0) for key in SENSING_KEYS}
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(source, "run.seed", seed, "an integer >= 0")
    return SensingNoise(seed=int(seed), **values)


# ---------------------------------------------------------------- the timeline of a run
def event_column(events: tuple[Event, ...], n_rows: int, control_dt_s: float) -> np.ndarray:
    """Per control step, the index (in ``events``) of the event in effect, -1 for none (n_rows,) int16.

    In effect: a push while it acts, a speed change and a payload from their start on (they change the
    run for good); of several, the one that started last.
    """
    out = np.full(n_rows, -1, dtype=np.int16)
    for k, event in enumerate(events):
        start = start_row(event, control_dt_s)
        stop = end_row(event, control_dt_s) if event.kind == "push" else n_rows
        out[max(0, start):max(0, min(n_rows, stop))] = k
    return out


def start_row(event: Event, control_dt_s: float) -> int:
    """The control step at which the event starts (the first step whose start time is >= ``t_s``)."""
    return int(math.ceil(event.t_s / control_dt_s - 1e-9))


def end_row(event: Event, control_dt_s: float) -> int:
    """The first control step after a push (it acts over ``[start_row, end_row)``, ``duration_s`` rounded to
    whole control steps)."""
    return start_row(event, control_dt_s) + max(1, int(round(event.duration_s / control_dt_s)))
