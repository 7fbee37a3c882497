"""The scenario: every parameter of a run, validated and frozen (:class:`Scenario`), and how to get one.

* :func:`load_scenario`: by name (``"paper"``), by path, or a :class:`Scenario` passed through;
* :meth:`Scenario.from_dict`: from a table (its ``[scenario] base`` resolved: :mod:`bench.scenario.load`; every key
  checked: :mod:`bench.scenario.validate`);
* :meth:`Scenario.with_overrides`: a copy with dotted keys replaced (``{"ground.mu_s": 0.3}``, one element of a
  list: ``{"initial.com_offset_m[1]": 0.02}``, :mod:`bench.scenario.overrides`), validated the same way.

A bad file, section, key or value raises :class:`~plant.exceptions.ScenarioError` naming the file and the key.
The file format, the defaults and the inheritance: docs/harness.md ("Scenario files").
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from bench.scenario.events import Event, ModelBelief, SensingNoise
from bench.scenario.keys import DEFAULTS, LIST_SECTIONS, SECTIONS
from bench.scenario.load import read_table, resolved_table, scenario_path
from bench.scenario.overrides import is_indexed, set_indexed
from bench.scenario.randomize import Randomize
from bench.scenario.toml_io import dumps_toml
from bench.scenario.validate import scenario_fields
from plant.exceptions import ScenarioError
from plant.gait import GaitParams
from plant.mujoco.params import MujocoParams
from plant.params import ActuatorParams, GroundParams, HuskyParams
from plant.path import PathParams


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    name : str
    description : str
    source : str
        File path it was read from, or ``"<dict>"``.
    data : dict
        The (nested) table, resolved (every key of the base chain merged in, no ``base``) and after
        overrides; :meth:`to_toml_text` writes it back.
    husky : HuskyParams
    ground : GroundParams
    gait : GaitParams
    K : ndarray (3, 6)
        Body PD gains ``[diag(kp), diag(kd)]`` [1/s^2, 1/s].
    u_min_N : float
        Minimum normal force per stance foot the constraints use [N].
    speed_mps : float
        Target forward speed [m/s].
    target_height_m : float
        Target body height [m].
    initial_height_m : float
        Initial body height [m].
    preload : bool
        Initial legs preloaded by the static penetration (feet carry the weight at t = 0).
    n_steps : int
        Walking steps.
    physics_dt_s : float
        Physics (RK4) step [s].
    control_period_steps : int
        Physics steps per control step (enforcer call).
    min_height_m, max_height_m, max_tilt_deg : float
        Fall bounds: the run stops and is marked fell outside them (the height measured from the surface
        below the CoM on a slope).
    pyramid : str
        ``[model] pyramid``: ``"outer"`` (faces touching the cone of radius ``mu_s``) or ``"inner"`` (the polygon
        inscribed in it; four faces at ``mu_s / sqrt(2)``).
    plant_backend : str
        The plant: ``"hrom"`` (the stick-slip HROM) or ``"mujoco"`` (:class:`plant.mujoco.MujocoPlant`).
    mujoco : MujocoParams
        The MuJoCo plant's options (used with ``plant_backend = "mujoco"``).
    report_notes : tuple of str
        ``[report] notes``: paragraphs the report adds under its summary table.
    unbound_note : str
        ``[report] unbound_note``: added to the report's "the constraint never binds here" paragraph.
    bases : tuple of str
        The files this scenario inherits from, nearest first (empty: a scenario of its own).
    pyramid_faces : int
        ``[model] pyramid_faces``: faces per foot of the TIP rows' friction pyramid (4, 8 or 16).
    events : tuple of Event
        ``[[events]]`` in time order (:mod:`bench.scenario.events`).
    model : ModelBelief
        ``[model]``: what the controller and the enforcers believe (default: the truth at t = 0).
    sensing : SensingNoise
        ``[sensing]`` and ``[run] seed``: the observation noise (default: none).
    actuators : ActuatorParams or None
        ``[actuators]``: the legs' actuator limits (docs/plant.md 2d); None without the table (no limits).
    path : PathParams
        The path keys of ``[target]`` (:class:`plant.path.PathParams`; default: the straight line along +x).
    loop : str
        ``[run] loop``: ``"auto"``, ``"python"`` or ``"compiled"`` (:data:`bench.scenario.keys.LOOPS`).

    initial_com_offset_m : ndarray (3,)
        Initial displacement of the body from its standing pose, feet left where they stand [m].
    randomize : Randomize
        The ``[randomize]`` table: what a robustness trial draws (:mod:`bench.scenario.randomize`).

    Every attribute is read from the table (:meth:`from_dict`, :func:`bench.scenario.validate.scenario_fields`);
    the defaults are :data:`bench.scenario.keys.DEFAULTS` and those of the plant dataclasses, declared there only.
    """

    name: str
    description: str
    source: str
    data: dict = field(repr=False)
    husky: HuskyParams = field(repr=False)
    ground: GroundParams = field(repr=False)
    gait: GaitParams = field(repr=False)
    K: np.ndarray = field(repr=False)
    u_min_N: float
    speed_mps: float
    target_height_m: float
    initial_height_m: float
    preload: bool
    n_steps: int
    physics_dt_s: float
    control_period_steps: int
    min_height_m: float
    max_height_m: float
    max_tilt_deg: float
    pyramid: str
    pyramid_faces: int
    plant_backend: str
    mujoco: MujocoParams = field(repr=False)
    report_notes: tuple[str, ...] = field(repr=False)
    unbound_note: str = field(repr=False)
    initial_com_offset_m: np.ndarray = field(repr=False)
    randomize: Randomize = field(repr=False)
    bases: tuple[str, ...] = ()
    events: tuple[Event, ...] = ()
    model: ModelBelief | None = None
    sensing: SensingNoise = SensingNoise()
    actuators: ActuatorParams | None = field(default=None, repr=False)
    loop: str = "auto"
    path: PathParams = field(default=PathParams(), repr=False)

    # ------------------------------------------------------------------ derived
    @property
    def control_dt_s(self) -> float:
        """Control period [s]."""
        return self.physics_dt_s * self.control_period_steps

    @property
    def model_mu(self) -> float:
        """Face coefficient of the TIP rows' friction pyramid [-] (:func:`governors.tip.face_coefficient`) of the
        believed ``mu_s`` (``[model] mu_s``, default the ground's): ``mu_s`` (``pyramid = "outer"``: the faces
        touch the cone of radius ``mu_s`` from outside; four faces exceed it by up to sqrt(2) along the
        diagonals) or ``mu_s cos(pi / F)`` (``"inner"``: the polygon inscribed in the cone; four faces:
        ``mu_s / sqrt(2)``, the largest four-face pyramid inside it). What the enforcers get as
        ``Observation.mu_s`` (with ``friction = "under_feet"``: the coefficient under the feet, divided by
        :attr:`pyramid_divisor`) and the model constraint columns ``h_r``, ``h_w`` use; the plant keeps its own."""
        from governors import tip

        return tip.face_coefficient(self.model.mu_s, self.pyramid_faces, self.pyramid)

    @property
    def pyramid_divisor(self) -> float:
        """What the believed ``mu_s`` is divided by for the TIP rows' faces: 1 (``"outer"``), sqrt(2) (``"inner"``,
        four faces) or ``1 / cos(pi / F)`` (``"inner"``, F faces)."""
        if self.pyramid == "outer":
            return 1.0
        return math.sqrt(2.0) if self.pyramid_faces == 4 else 1.0 / math.cos(math.pi / self.pyramid_faces)

    @property
    def friction_faces(self) -> np.ndarray:
        """The normals of the TIP rows' pyramid faces (F, 2) (:func:`governors.tip.pyramid_faces`), what the
        enforcers get as ``Observation.friction_faces``."""
        from governors import tip

        return tip.pyramid_faces(self.pyramid_faces, self.pyramid)

    @property
    def duration_s(self) -> float:
        """Standing phase plus walking [s]."""
        return self.gait.stand_time_s + self.n_steps * self.gait.step_time_s

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>") -> "Scenario":
        """Validate a nested table (resolving ``[scenario] base``) and build the scenario.

        Raises :class:`~plant.exceptions.ScenarioError` naming the file and the key of the first bad value.

        ``source`` is the file the table was read from (a relative base path is taken from its directory).
        """
        table, bases = resolved_table(data, source)
        return cls(source=source, data=table, bases=bases, **scenario_fields(table, source))

    def with_overrides(self, overrides: Mapping[str, Any] | None) -> "Scenario":
        """A copy with dotted keys replaced (``{"ground.mu_s": 0.3}``, or one element of a list:
        ``{"initial.com_offset_m[1]": 0.02}``); unknown keys raise ScenarioError."""
        if not overrides:
            return self
        data = copy.deepcopy(self.data)
        source = f"{self.source} (override)"
        for dotted, value in overrides.items():
            if is_indexed(dotted):  # one element of a list: SECTION.KEY[i] (bench.scenario.overrides)
                set_indexed(data, str(dotted), value, source=source, sections=SECTIONS, defaults=DEFAULTS)
                continue
            section, key = _whole_value_key(str(dotted), value, source)
            data.setdefault(section, {})[key] = value.tolist() if isinstance(value, np.ndarray) else value
        return replace(Scenario.from_dict(data, source=f"{self.source} (overridden)"), bases=self.bases)

    def to_toml_text(self) -> str:
        """The scenario's table as TOML text (after overrides), for run metadata."""
        return dumps_toml(self.data)

    @property
    def toml_text(self) -> str:
        """Same as :meth:`to_toml_text`."""
        return self.to_toml_text()


def _whole_value_key(dotted: str, value: Any, source: str) -> tuple[str, str]:
    """The section and key of an override ``SECTION.KEY`` that replaces a whole value; ScenarioError listing the
    keys that can be (every key of :data:`~bench.scenario.keys.SECTIONS` but ``scenario.base`` and the arrays of
    tables)."""
    parts = dotted.split(".")
    if len(parts) != 2 or parts[0] not in SECTIONS or parts[1] not in SECTIONS[parts[0]] or dotted == "scenario.base" \
            or parts[0] in LIST_SECTIONS:
        allowed = ", ".join(f"{s}.{k}" for s, keys in SECTIONS.items() for k in keys if f"{s}.{k}" != "scenario.base")
        raise ScenarioError(source, dotted, value, f"a dotted key, one of: {allowed}")
    return parts[0], parts[1]


def load_scenario(name_or_path: "str | Path | Scenario") -> Scenario:
    """Load a scenario by name (``"paper"``), by path, or pass a :class:`Scenario` through.

    Raises
    ------
    UnknownNameError
        If a bare name is not a shipped scenario (lists the available ones).
    ScenarioError
        If the file does not parse or has an unknown key or a bad value (names the file and key).
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path
    path = scenario_path(name_or_path)
    return Scenario.from_dict(read_table(path, str(name_or_path)), source=str(path))
