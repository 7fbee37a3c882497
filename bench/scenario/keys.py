"""What a scenario file may hold, declared as data: its sections and keys, their defaults and how each is checked.

The file format is described in docs/harness.md ("Scenario files"). Here it is declared once, for the code:

* :data:`SECTIONS`: every section and its keys (an unknown section or key is refused);
* :data:`DEFAULTS`: the defaults of the keys the scenario reads itself; ``None`` marks a default derived from
  another key (:data:`DERIVED_DEFAULTS`);
* :data:`SECTION_CLASSES`: the sections that are the fields of a plant dataclass, which holds their defaults
  and checks them;
* :data:`KEYS`: how every other plain key is checked (its kind, range or allowed values) and which attribute of
  :class:`~bench.scenario.model.Scenario` holds it, walked in order by :func:`bench.scenario.validate.checked_keys`.

``[randomize]``, ``[[events]]``, ``[model]`` (beliefs) and ``[sensing]`` are checked by their parsers
(:mod:`bench.scenario.randomize`, :mod:`bench.scenario.events`); the checks that relate several keys are the
named rules of :mod:`bench.scenario.validate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from bench.scenario.randomize import RANDOMIZE_DEFAULTS
from governors.tip import DEFAULT_WORKSPACE_PREVIEW_S, PYRAMID_FACE_COUNTS
from plant.gait import GaitParams
from plant.mujoco.params import MujocoParams
from plant.params import ActuatorParams, GroundParams, HuskyParams
from plant.path import PathParams

PATH_DEFAULTS: dict[str, Any] = {f.name: list(f.default) if isinstance(f.default, tuple) else f.default
                                 for f in fields(PathParams)}
"""The path keys of ``[target]`` (``path``, ``radius_m``, ``waypoints_m``, ``lateral_speed_mps``, ``yaw_rate_dps``,
``heading``) and their defaults, those of :class:`plant.path.PathParams`, which checks them (docs/gait.md)."""

DEFAULTS: dict[str, dict[str, Any]] = {
    "controller": {"kp": [0.0, 15.0, 20.0], "kd": [5.0, 5.0, 0.0], "u_min_N": 1.0},
    "target": {"speed_mps": 0.2, "height_m": None, **PATH_DEFAULTS},
    "run": {"n_steps": 20, "physics_dt_s": 1e-4, "control_period_steps": 1, "min_height_m": 0.3,
            "max_height_m": 0.8, "max_tilt_deg": 30.0, "seed": 0, "loop": "auto"},
    "initial": {"height_m": None, "preload": True, "com_offset_m": [0.0, 0.0, 0.0]},
    "randomize": RANDOMIZE_DEFAULTS,
    "model": {"pyramid": "outer", "pyramid_faces": 4, "mass": None, "mu_s": None, "friction": "nominal",
              "constraints": ["unilateral", "friction"], "force_max_N": math.inf,
              "workspace_preview_s": DEFAULT_WORKSPACE_PREVIEW_S},
    "plant": {"backend": "hrom"},
    "report": {"notes": [], "unbound_note": ""},
    "sensing": {"position_m": 0.0, "velocity_mps": 0.0, "attitude_rad": 0.0, "angular_velocity_rps": 0.0},
}
"""Defaults of the keys the scenario reads itself (the only place they are declared); ``None``: derived
(:data:`DERIVED_DEFAULTS`); ``[randomize]`` is declared with its parser
(:data:`bench.scenario.randomize.RANDOMIZE_DEFAULTS`). The other sections' defaults are those of the plant
dataclasses they feed (:data:`SECTION_CLASSES`). Sources: docs/harness.md."""

DERIVED_DEFAULTS: dict[str, str] = {
    "initial.height_m": "robot.leg_length",
    "target.height_m": "initial.height_m",
    "model.mass": "robot.mass",
    "model.mu_s": "ground.mu_s",
}
"""The keys whose default (``None`` in :data:`DEFAULTS`) is the value of another key: the initial height is the
leg length, the target height the initial height, and what the enforcers believe (``[model]``) the truth."""

SECTION_CLASSES: dict[str, type] = {
    "robot": HuskyParams,
    "ground": GroundParams,
    "gait": GaitParams,
    "mujoco": MujocoParams,
}
"""Sections whose keys are the fields of a plant dataclass: it declares their defaults and checks their values."""

OPTIONAL_SECTION_CLASSES: dict[str, type] = {
    "actuators": ActuatorParams,
}
"""Sections whose keys are the fields of a plant dataclass that exists only where the file has the table:
``[actuators]`` (:class:`plant.params.ActuatorParams`, docs/plant.md 2d) makes ``Scenario.actuators``, None
without it."""

PYRAMIDS = ("outer", "inner")
"""Values of ``[model] pyramid``: the TIP rows' friction pyramid around the cone of radius mu_s, or inside it."""

LOOPS = ("auto", "python", "compiled")
"""Values of ``[run] loop``: which closed loop runs the scenario (docs/harness.md, "The two loops"): ``auto`` the
compiled episode where the enforcer, plant and rows allow it, else the Python loop; ``compiled`` the compiled
episode or an error saying why it cannot; ``python`` the Python loop. Both give the same log but its timing columns.
"""

PLANT_BACKENDS = ("hrom", "mujoco")
"""Values of ``[plant] backend``: the stick-slip HROM (default) or MuJoCo (``plant.mujoco``, docs/mujoco.md)."""

OWN_TABLE = "scenario"
"""The section a file does not inherit from its base: its name, description and base."""

SECTIONS: dict[str, tuple[str, ...]] = {
    OWN_TABLE: ("name", "description", "base"),
    **{section: tuple(f.name for f in fields(cls)) for section, cls in SECTION_CLASSES.items()},
    **{section: tuple(f.name for f in fields(cls)) for section, cls in OPTIONAL_SECTION_CLASSES.items()},
    **{section: tuple(keys) for section, keys in DEFAULTS.items()},
    "events": (),
}
"""Every section and its keys: what a scenario file may hold."""

LIST_SECTIONS = ("events",)
"""Sections that are arrays of tables (``[[events]]``; validated by their parser, inherited as a whole)."""

MAX_COM_OFFSET_M = 0.1
"""Largest initial CoM offset per axis, nominal plus any randomised part [m]: a tenth of the hip width,
well inside the legs' reach from the standing pose."""


@dataclass(frozen=True)
class Key:
    """How one plain scenario key is checked.

    Attributes
    ----------
    name : str
        The dotted key (``"run.n_steps"``).
    kind : str
        What the value must be: ``"number"`` (finite), ``"integer"``, ``"vector"`` (``size`` finite numbers),
        ``"flag"`` (true or false), ``"choice"`` (a string of ``allowed``), ``"count"`` (an integer of
        ``allowed``), ``"text"`` (a string), ``"name"`` (a non-empty string) or ``"paragraphs"`` (a list of
        strings).
    minimum : float or None
        Smallest value of a number or an integer, or of each element of a vector.
    strict : bool
        The minimum itself is refused (``> minimum``).
    maximum : float or None
        Largest value of a number (checked after ``minimum``).
    maximum_strict : bool
        The maximum itself is refused (``< maximum``).
    range_text : str
        What the message says is allowed when the value is above ``maximum``.
    size : int
        Length of a vector.
    allowed : tuple
        The values of a choice or a count.
    attribute : str
        The :class:`~bench.scenario.model.Scenario` attribute that holds the checked value (``""``: none; the gains
        ``kp`` and ``kd`` make ``K``).
    """

    name: str
    kind: str
    minimum: float | None = None
    strict: bool = False
    maximum: float | None = None
    maximum_strict: bool = False
    range_text: str = ""
    size: int = 0
    allowed: tuple = ()
    attribute: str = ""


KEYS: tuple[Key, ...] = (
    Key("scenario.name", "name", attribute="name"),
    Key("scenario.description", "text", attribute="description"),
    Key("controller.kp", "vector", size=3, minimum=0.0),
    Key("controller.kd", "vector", size=3, minimum=0.0),
    Key("controller.u_min_N", "number", minimum=0.0, attribute="u_min_N"),
    Key("initial.height_m", "number", minimum=0.0, strict=True, attribute="initial_height_m"),
    Key("initial.preload", "flag", attribute="preload"),
    Key("initial.com_offset_m", "vector", size=3, attribute="initial_com_offset_m"),
    Key("target.speed_mps", "number", attribute="speed_mps"),
    Key("target.height_m", "number", minimum=0.0, strict=True, attribute="target_height_m"),
    Key("run.n_steps", "integer", minimum=1, attribute="n_steps"),
    Key("run.physics_dt_s", "number", minimum=0.0, strict=True, maximum=1e-2, range_text="a step in (0, 0.01] s",
        attribute="physics_dt_s"),
    Key("run.control_period_steps", "integer", minimum=1, attribute="control_period_steps"),
    Key("run.min_height_m", "number", minimum=0.0, attribute="min_height_m"),
    Key("run.max_height_m", "number", minimum=0.0, strict=True, attribute="max_height_m"),
    Key("run.max_tilt_deg", "number", minimum=0.0, strict=True, maximum=90.0, maximum_strict=True,
        range_text="an angle in (0, 90) deg", attribute="max_tilt_deg"),
    Key("model.pyramid", "choice", allowed=PYRAMIDS, attribute="pyramid"),
    Key("model.pyramid_faces", "count", allowed=PYRAMID_FACE_COUNTS, attribute="pyramid_faces"),
    Key("plant.backend", "choice", allowed=PLANT_BACKENDS, attribute="plant_backend"),
    Key("run.loop", "choice", allowed=LOOPS, attribute="loop"),
    Key("report.notes", "paragraphs", attribute="report_notes"),
    Key("report.unbound_note", "text", attribute="unbound_note"),
)
"""The plain keys the scenario reads itself, in the order they are checked (a key derived from another comes
after it)."""
