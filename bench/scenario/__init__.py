"""Scenarios: every parameter of a run in one TOML file (``bench/scenario/shipped/*.toml``), or a base and what differs.

:func:`load_scenario` reads a named scenario (``"paper"``) or a path, validates every key and value
and returns a frozen :class:`Scenario`. An unknown section or key, or a bad value, raises
:class:`~plant.exceptions.ScenarioError` naming the file and the key.

File layout (every key optional; a missing key takes its default: the default of the plant dataclass it
feeds, or :data:`DEFAULTS` for the keys the scenario reads itself):

``[scenario]``   ``name`` (default: the file name), ``description``, ``base`` (inherit, below)
``[robot]``      :class:`plant.params.HuskyParams` fields (``mass``, ``inertia``, ``hip_offsets``, ``leg_length``)
``[ground]``     :class:`plant.params.GroundParams` fields (``model`` = ``"stick_slip"`` or ``"regularised"``,
                 ``k_gz``, ``k_dz``, ``mu_s``, ``mu_c``, ``mu_v``, ``v_s``, ``v_eps`` (regularised only),
                 ``k_t``, ``d_t`` (stick-slip only))
``[gait]``       :class:`plant.gait.GaitParams` fields
``[controller]`` ``kp`` (3) [1/s^2], ``kd`` (3) [1/s] (the body PD ``K = [diag(kp), diag(kd)]``), ``u_min_N``
``[target]``     ``speed_mps`` (forward), ``height_m`` (default: the initial height)
``[run]``        ``n_steps``, ``physics_dt_s``, ``control_period_steps``, ``min_height_m``, ``max_height_m``, ``max_tilt_deg``
``[initial]``    ``height_m`` (default: ``robot.leg_length``), ``preload`` (feet already carry the weight),
                 ``com_offset_m`` (3) [m]: the body starts displaced from its standing pose, feet where they were
``[randomize]``  what a trial of ``grfbench robust`` draws (:mod:`bench.scenario.randomize`); ignored by single runs
``[model]``      the enforcers' TIP model: ``pyramid`` = ``"outer"`` (default: the TIP rows' faces touch the friction
                 cone ``|u_t| <= mu_s u_z`` from outside; four faces: ``|u_x|, |u_y| <= mu_s u_z``) or ``"inner"``
                 (the polygon inscribed in the cone; four faces at ``mu_s / sqrt(2)``), ``pyramid_faces`` = 4
                 (default, the paper's), 8 or 16 faces per foot (:func:`governors.tip.pyramid_faces`)
``[plant]``      ``backend`` = ``"hrom"`` (default: the stick-slip HROM) or ``"mujoco"`` (the same robot on MuJoCo)
``[mujoco]``     :class:`plant.mujoco.MujocoParams` fields (used with ``backend = "mujoco"``; of ``[ground]`` MuJoCo
                 uses ``mu_s`` only, and ``model`` must be ``"stick_slip"``)
``[report]``     ``notes`` (paragraphs the report adds under its summary table), ``unbound_note`` (added to the
                 report's "the constraint never binds here" paragraph, when it applies: how to make it bind)

Stress additions (:mod:`bench.scenario.events`; docs/harness.md "Stress scenarios"): ``[ground]`` ``slope_deg`` and
``[[ground.patches]]`` (``x_min_m``, ``x_max_m``, ``mu_s``, ``mu_c``); ``[[events]]`` (``type`` = ``"push"``,
``"speed"`` or ``"payload"``, ``t_s`` and the type's keys: an array of tables, inherited as a whole);
``[model]`` (``mass``, ``mu_s``, ``friction``: what the controller and the enforcers believe);
``[sensing]`` (noise standard deviations) with ``[run] seed``.

Inheritance: ``[scenario] base = "paper"`` (a shipped scenario's name, or a path ending in ``.toml``,
relative to the file's directory) loads the base first (itself possibly inheriting), then merges this
file's tables into it key by key; the ``[scenario]`` table (name, description, base) is the file's own and
is not inherited. The result is the fully resolved scenario: :attr:`Scenario.data` and
:meth:`Scenario.to_toml_text` hold every key of the chain, without ``base`` (what the result metadata
stores and the fingerprint hashes), :attr:`Scenario.bases` the files it came from. A missing base or a
chain that leads back to a file already in it raises :class:`~plant.exceptions.ScenarioError` naming it.

Overrides use dotted keys: ``scenario.with_overrides({"ground.mu_s": 0.3, "run.n_steps": 4})``; one element of a
list-valued key: ``{"initial.com_offset_m[1]": 0.02}`` (:mod:`bench.scenario.overrides`).
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from bench.scenario.events import Event, ModelBelief, SensingNoise, parse_events, parse_model, parse_sensing
from bench.scenario.overrides import is_indexed, set_indexed
from bench.scenario.randomize import RANDOMIZE_DEFAULTS, Randomize, parse_randomize
from bench.scenario.randomize import check_against as check_randomize
from plant.exceptions import InputError, ScenarioError, UnknownNameError
from plant.gait import GaitParams
from plant.mujoco.params import MujocoParams
from plant.params import GroundParams, HuskyParams

SCENARIO_DIR = Path(__file__).resolve().parent / "shipped"

DEFAULTS: dict[str, dict[str, Any]] = {
    "controller": {"kp": [0.0, 15.0, 20.0], "kd": [5.0, 5.0, 0.0], "u_min_N": 1.0},
    "target": {"speed_mps": 0.2, "height_m": None},
    "run": {"n_steps": 20, "physics_dt_s": 1e-4, "control_period_steps": 1, "min_height_m": 0.3,
            "max_height_m": 0.8, "max_tilt_deg": 30.0, "seed": 0},
    "initial": {"height_m": None, "preload": True, "com_offset_m": [0.0, 0.0, 0.0]},
    "randomize": RANDOMIZE_DEFAULTS,
    "model": {"pyramid": "outer", "pyramid_faces": 4, "mass": None, "mu_s": None, "friction": "nominal"},
    "plant": {"backend": "hrom"},
    "report": {"notes": [], "unbound_note": ""},
    "sensing": {"position_m": 0.0, "velocity_mps": 0.0, "attitude_rad": 0.0, "angular_velocity_rps": 0.0},
}
"""Defaults of the keys the scenario reads itself (the only place they are declared); ``None``: derived
(``initial.height_m`` = ``robot.leg_length``, ``target.height_m`` = the initial height, ``model.mass`` and
``model.mu_s`` = the true ``robot.mass`` and ``ground.mu_s``); ``[randomize]`` is declared with its parser
(:data:`bench.scenario.randomize.RANDOMIZE_DEFAULTS`). The other sections'
defaults are those of the plant dataclasses they feed (:class:`~plant.params.HuskyParams`,
:class:`~plant.params.GroundParams`, :class:`~plant.gait.GaitParams`, :class:`~plant.mujoco.MujocoParams`).
Sources: docs/harness.md."""

PYRAMIDS = ("outer", "inner")
"""Values of ``[model] pyramid``: the TIP rows' friction pyramid around the cone of radius mu_s, or inside it."""

PLANT_BACKENDS = ("hrom", "mujoco")
"""Values of ``[plant] backend``: the stick-slip HROM (default) or MuJoCo (``plant.mujoco``, docs/mujoco.md)."""

_SECTIONS: dict[str, tuple[str, ...]] = {
    "scenario": ("name", "description", "base"),
    "robot": tuple(f.name for f in fields(HuskyParams)),
    "ground": tuple(f.name for f in fields(GroundParams)),
    "gait": GaitParams.field_names(),
    "mujoco": tuple(f.name for f in fields(MujocoParams)),
    **{section: tuple(keys) for section, keys in DEFAULTS.items()},
    "events": (),
}
"""Every section and its keys: what a scenario file may hold."""

_LIST_SECTIONS = ("events",)
"""Sections that are arrays of tables (``[[events]]``; validated by their parser, inherited as a whole)."""

MAX_COM_OFFSET_M = 0.1
"""Largest initial CoM offset per axis, nominal plus any randomised part [m]: a tenth of the hip width,
well inside the legs' reach from the standing pose."""

_OWN_TABLE = "scenario"
"""The section a file does not inherit from its base: its name, description and base."""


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

    initial_com_offset_m : ndarray (3,)
        Initial displacement of the body from its standing pose, feet left where they stand [m].
    randomize : Randomize
        The ``[randomize]`` table: what a robustness trial draws (:mod:`bench.scenario.randomize`).

    Every attribute is read from the table (:meth:`from_dict`); the defaults are :data:`DEFAULTS` and
    those of the plant dataclasses, declared there only.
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
    def from_dict(cls, data: Mapping[str, Any], source: str = "<dict>", *, _chain: tuple[str, ...] = ()) -> "Scenario":
        """Validate a nested table (resolving ``[scenario] base``) and build the scenario (raises :class:`ScenarioError`).

        ``source`` is the file the table was read from (a relative base path is taken from its directory);
        ``_chain`` the files already being loaded below this one (to refuse a cyclic base).
        """
        data = _checked_tables(data, source)
        meta = dict(data.get(_OWN_TABLE, {}))
        bases: tuple[str, ...] = ()
        if "base" in meta:
            base = _load_base(meta.pop("base"), source, _chain)
            bases = (base.source, *base.bases)
            data = _merged(base.data, data)
            data[_OWN_TABLE] = meta

        def sec(name: str) -> dict:
            return {**DEFAULTS.get(name, {}), **data.get(name, {})}

        name = meta.get("name", Path(source).stem if source != "<dict>" else "unnamed")
        if not isinstance(name, str) or not name:
            raise ScenarioError(source, "scenario.name", name, "a non-empty string")
        description = meta.get("description", "")
        if not isinstance(description, str):
            raise ScenarioError(source, "scenario.description", description, "a string")

        husky = _build(source, "robot", HuskyParams, sec("robot"))
        ground = _build(source, "ground", GroundParams, sec("ground"))
        gait = _build(source, "gait", GaitParams, sec("gait"))

        ctrl = sec("controller")
        kp = _vector(source, "controller.kp", ctrl["kp"], 3, non_negative=True)
        kd = _vector(source, "controller.kd", ctrl["kd"], 3, non_negative=True)
        K = np.hstack([np.diag(kp), np.diag(kd)])
        K.setflags(write=False)
        u_min = _number(source, "controller.u_min_N", ctrl["u_min_N"], minimum=0.0)

        init = sec("initial")
        initial_height = _number(source, "initial.height_m", _or(init["height_m"], husky.leg_length), minimum=0.0,
                                 strict=True)
        preload = init["preload"]
        if not isinstance(preload, bool):
            raise ScenarioError(source, "initial.preload", preload, "true or false")
        com_offset = _vector(source, "initial.com_offset_m", init["com_offset_m"], 3)
        com_offset.setflags(write=False)
        randomize = parse_randomize(source, sec("randomize"))
        for i, (nominal, width) in enumerate(zip(com_offset, randomize.com_offset_m)):
            if abs(nominal) + width > MAX_COM_OFFSET_M:
                key = "initial.com_offset_m" if width == 0.0 else "randomize.com_offset_m"
                raise ScenarioError(source, f"{key}[{i}]", width if width else float(nominal),
                                    f"|initial.com_offset_m| + randomize.com_offset_m <= {MAX_COM_OFFSET_M} m per axis")

        tgt = sec("target")
        speed = _number(source, "target.speed_mps", tgt["speed_mps"])
        target_height = _number(source, "target.height_m", _or(tgt["height_m"], initial_height), minimum=0.0,
                                strict=True)

        run = sec("run")
        n_steps = _integer(source, "run.n_steps", run["n_steps"], 1)
        dt = _number(source, "run.physics_dt_s", run["physics_dt_s"], minimum=0.0, strict=True)
        if dt > 1e-2:
            raise ScenarioError(source, "run.physics_dt_s", dt, "a step in (0, 0.01] s")
        every = _integer(source, "run.control_period_steps", run["control_period_steps"], 1)
        min_h = _number(source, "run.min_height_m", run["min_height_m"], minimum=0.0)
        max_h = _number(source, "run.max_height_m", run["max_height_m"], minimum=0.0, strict=True)
        if max_h <= min_h:
            raise ScenarioError(source, "run.max_height_m", max_h, f"a height above run.min_height_m = {min_h}")
        tilt = _number(source, "run.max_tilt_deg", run["max_tilt_deg"], minimum=0.0, strict=True)
        if tilt >= 90.0:
            raise ScenarioError(source, "run.max_tilt_deg", tilt, "an angle in (0, 90) deg")
        control_dt = dt * every
        for key, value in (("gait.step_time_s", gait.step_time_s), ("gait.stand_time_s", gait.stand_time_s)):
            ratio = value / control_dt
            if abs(ratio - round(ratio)) > 1e-6:
                raise ScenarioError(source, key, value,
                                    f"a multiple of the control period {control_dt:g} s (physics_dt_s x control_period_steps)")
        if gait.stand_time_s <= 0.0:
            raise ScenarioError(source, "gait.stand_time_s", gait.stand_time_s,
                                "a standing phase > 0 s (the run starts on four feet)")
        pyramid = sec("model")["pyramid"]
        if not isinstance(pyramid, str) or pyramid not in PYRAMIDS:
            raise ScenarioError(source, "model.pyramid", pyramid, f"one of: {', '.join(PYRAMIDS)}")
        backend = sec("plant")["backend"]
        if not isinstance(backend, str) or backend not in PLANT_BACKENDS:
            raise ScenarioError(source, "plant.backend", backend, f"one of: {', '.join(PLANT_BACKENDS)}")
        if backend == "mujoco" and not ground.stick_slip:
            raise ScenarioError(source, "ground.model", ground.model,
                                "\"stick_slip\" with plant.backend = \"mujoco\" (the friction laws are the HROM's; "
                                "MuJoCo has its own contact model, set in [mujoco])")
        mujoco = _build(source, "mujoco", MujocoParams, sec("mujoco"))
        if backend == "mujoco":  # the terrain and the body's disturbances live in the HROM's kernels
            for key, value, unset in (("ground.slope_deg", ground.slope_deg, 0.0), ("ground.patches", ground.patches, ())):
                if value != unset:
                    raise ScenarioError(source, key, value, f"{unset!r} with plant.backend = \"mujoco\" (the HROM's terrain)")
            pushed = [e.label() for e in parse_events(source, data.get("events"), walk_start_s=gait.stand_time_s,
                                                      end_s=gait.stand_time_s + n_steps * gait.step_time_s)
                      if e.kind in ("push", "payload")]
            if pushed:
                raise ScenarioError(source, "events", pushed, "no push or payload events with plant.backend = \"mujoco\" "
                                    "(they act on the HROM's packed body)")
        rep = sec("report")
        notes = rep["notes"]
        if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
            raise ScenarioError(source, "report.notes", notes, "a list of strings (paragraphs)")
        notes = tuple(notes)
        unbound = rep["unbound_note"]
        if not isinstance(unbound, str):
            raise ScenarioError(source, "report.unbound_note", unbound, "a string")
        n_faces = _pyramid_faces(source, sec("model"))
        end_s = gait.stand_time_s + n_steps * gait.step_time_s
        events = parse_events(source, data.get("events"), walk_start_s=gait.stand_time_s, end_s=end_s,
                              body_mass_kg=husky.mass)
        mod = sec("model")
        model = parse_model(source, {**mod, "mass": _or(mod["mass"], husky.mass), "mu_s": _or(mod["mu_s"], ground.mu_s)})
        sensing = parse_sensing(source, sec("sensing"), run["seed"])
        check_randomize(source, randomize, events, data.get("events"), sensing, end_s=end_s)
        rows_per_step = gait.step_time_s / control_dt
        n_rows = (gait.stand_time_s + n_steps * gait.step_time_s) / control_dt
        memory = available_memory_bytes()
        if n_rows * LOG_BYTES_PER_ROW > memory:
            most = max(0, int((memory / LOG_BYTES_PER_ROW - gait.stand_time_s / control_dt) / rows_per_step))
            raise ScenarioError(
                source, "run.n_steps", n_steps,
                f"an integer from 1 to {most} on this machine: the run's log is preallocated, "
                f"{LOG_BYTES_PER_ROW} bytes per control step x {rows_per_step:.0f} control steps per trot step "
                f"must fit in the {memory / 1e9:.1f} GB of memory available")
        return cls(name=name, description=description, source=source, data=data, husky=husky, ground=ground,
                   gait=gait, K=K, u_min_N=u_min, speed_mps=speed, target_height_m=target_height,
                   initial_height_m=initial_height, preload=preload, n_steps=n_steps, physics_dt_s=dt,
                   control_period_steps=every, min_height_m=min_h, max_height_m=max_h, max_tilt_deg=tilt,
                   pyramid=pyramid, pyramid_faces=n_faces, plant_backend=backend, mujoco=mujoco, report_notes=notes,
                   unbound_note=unbound, initial_com_offset_m=com_offset, randomize=randomize, bases=bases,
                   events=events, model=model, sensing=sensing)

    def with_overrides(self, overrides: Mapping[str, Any] | None) -> "Scenario":
        """A copy with dotted keys replaced (``{"ground.mu_s": 0.3}``, or one element of a list:
        ``{"initial.com_offset_m[1]": 0.02}``); unknown keys raise ScenarioError."""
        if not overrides:
            return self
        data = copy.deepcopy(self.data)
        for dotted, value in overrides.items():
            if is_indexed(dotted):  # one element of a list: SECTION.KEY[i] (bench.scenario.overrides)
                set_indexed(data, str(dotted), value, source=f"{self.source} (override)", sections=_SECTIONS,
                            defaults=DEFAULTS)
                continue
            parts = str(dotted).split(".")
            if len(parts) != 2 or parts[0] not in _SECTIONS or parts[1] not in _SECTIONS[parts[0]] or dotted == "scenario.base" \
                    or parts[0] in _LIST_SECTIONS:
                allowed = ", ".join(f"{s}.{k}" for s, keys in _SECTIONS.items() for k in keys if f"{s}.{k}" != "scenario.base")
                raise ScenarioError(f"{self.source} (override)", str(dotted), value, f"a dotted key, one of: {allowed}")
            if isinstance(value, np.ndarray):
                value = value.tolist()
            data.setdefault(parts[0], {})[parts[1]] = value
        return replace(Scenario.from_dict(data, source=f"{self.source} (overridden)"), bases=self.bases)

    def to_toml_text(self) -> str:
        """The scenario's table as TOML text (after overrides), for run metadata."""
        return dumps_toml(self.data)

    @property
    def toml_text(self) -> str:
        """Same as :meth:`to_toml_text`."""
        return self.to_toml_text()


# ---------------------------------------------------------------- memory bound
LOG_BYTES_PER_ROW = 3400
"""Peak memory of one control step of a run [bytes]: the preallocated log arrays, the log table built
from them and the recorded observations of a timed run (measured with tracemalloc on the short
scenario with the ERG: 2.2 kB without observations, 3.2 kB with them, since the log holds the foot
positions)."""


def available_memory_bytes() -> int:
    """Memory a run may use [bytes]: ``MemAvailable`` of /proc/meminfo on Linux, else the physical memory."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        import os

        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 1 << 34  # 16 GiB when the platform says nothing


# ---------------------------------------------------------------- loading
def list_scenarios() -> list[str]:
    """Names of the scenarios shipped in ``bench/scenario/shipped``."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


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
    if not isinstance(name_or_path, (str, Path)):
        raise InputError("scenario", name_or_path, "a scenario name, a path to a .toml file, or a Scenario")
    text = str(name_or_path)
    path = Path(text)
    if path.suffix != ".toml" and not path.exists():
        if text not in list_scenarios():
            raise UnknownNameError("scenario", text, list_scenarios())
        path = SCENARIO_DIR / f"{text}.toml"
    if not path.is_file():
        raise ScenarioError(str(path), "<file>", text, "an existing TOML file")
    return _load_file(path, text)


def _load_file(path: Path, given: str, chain: tuple[str, ...] = ()) -> Scenario:
    """Read and build the scenario file ``path`` (``given``: how it was named, for the messages)."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(str(path), "<syntax>", str(exc), "valid TOML") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(str(path), "<encoding>", f"byte {exc.object[exc.start:exc.start + 1]!r} at offset {exc.start}",
                            "a UTF-8 text file (TOML)") from None
    except OSError as exc:
        raise ScenarioError(str(path), "<file>", given, f"a readable TOML file ({exc.strerror or exc})") from None
    return Scenario.from_dict(data, source=str(path), _chain=chain)


# ---------------------------------------------------------------- inheritance
def _checked_tables(data: Any, source: str) -> dict:
    """A deep copy of ``data`` after checking it is a table of known sections of known keys."""
    if not isinstance(data, Mapping):
        raise ScenarioError(source, "<top level>", data, "a table of sections")
    data = copy.deepcopy(dict(data))
    for section, table in data.items():
        if section not in _SECTIONS:
            raise ScenarioError(source, section, table, f"a section, one of: {', '.join(_SECTIONS)}")
        if section in _LIST_SECTIONS:
            continue  # an array of tables: its parser validates it
        if not isinstance(table, Mapping):
            raise ScenarioError(source, section, table, "a table")
        for key in table:
            if key not in _SECTIONS[section]:
                raise ScenarioError(source, f"{section}.{key}", table[key],
                                    f"a key of [{section}], one of: {', '.join(_SECTIONS[section])}")
    return data


def _base_path(base: Any, source: str) -> Path:
    """The file ``[scenario] base`` names: a path ending in ``.toml`` (relative to ``source``'s directory), or a
    shipped scenario's name."""
    if not isinstance(base, str) or not base:
        raise ScenarioError(source, "scenario.base", base, "a shipped scenario's name or a path to a .toml file")
    if base.endswith(".toml"):
        path = Path(base)
        if not path.is_absolute() and source != "<dict>":
            path = Path(source).parent / path
    else:
        if base not in list_scenarios():
            raise ScenarioError(source, "scenario.base", base,
                                f"a shipped scenario (one of: {', '.join(list_scenarios())}) or a path to a .toml file")
        path = SCENARIO_DIR / f"{base}.toml"
    if not path.is_file():
        raise ScenarioError(source, "scenario.base", base, f"an existing scenario file ({path} is not one)")
    return path


def _load_base(base: Any, source: str, chain: tuple[str, ...]) -> Scenario:
    """The resolved base scenario of the file ``source``, refusing a base chain that comes back to a file in it."""
    path = _base_path(base, source)
    below = (*chain, source)
    seen = [Path(p).resolve() for p in below if p != "<dict>"]
    if path.resolve() in seen:
        loop = " -> ".join([*(str(p) for p in below), str(path)])
        raise ScenarioError(source, "scenario.base", base, f"a base that does not lead back to a file of the chain ({loop})")
    return _load_file(path, base, below)


def _merged(base: Mapping[str, Mapping[str, Any]], child: Mapping[str, Mapping[str, Any]]) -> dict:
    """``base`` with ``child``'s tables merged in key by key (a new dict; base order, new keys after)."""
    out = {section: (table if isinstance(table, list) else dict(table))
           for section, table in copy.deepcopy(dict(base)).items()}
    for section, table in child.items():
        if isinstance(table, list):  # an array of tables ([[events]]) replaces the base's
            out[section] = copy.deepcopy(table)
        else:
            out.setdefault(section, {}).update(copy.deepcopy(dict(table)))
    return out


def _pyramid_faces(source: str, model: Mapping[str, Any]) -> int:
    """``[model] pyramid_faces`` checked (one of :data:`governors.tip.PYRAMID_FACE_COUNTS`); ScenarioError naming it."""
    from governors import tip

    n = model["pyramid_faces"]
    if isinstance(n, bool) or not isinstance(n, int) or n not in tip.PYRAMID_FACE_COUNTS:
        raise ScenarioError(source, "model.pyramid_faces", n, f"one of {list(tip.PYRAMID_FACE_COUNTS)}")
    return int(n)


def _or(value: Any, default: Any) -> Any:
    """``value``, or ``default`` where :data:`DEFAULTS` says ``None`` (derived)."""
    return default if value is None else value


# ---------------------------------------------------------------- helpers
def _build(source: str, section: str, cls, table: dict):
    kwargs = {}
    for key, value in table.items():
        if isinstance(value, list):
            value = np.asarray(value, dtype=float) if _numeric_list(value) else value
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except InputError as exc:
        key = exc.field.split(".", 1)[-1].split("[", 1)[0]
        raise ScenarioError(source, f"{section}.{key}", table.get(key, exc.value), exc.allowed) from None
    except (TypeError, ValueError) as exc:
        raise ScenarioError(source, section, table, f"valid {cls.__name__} fields ({exc})") from None


def _numeric_list(value: list) -> bool:
    try:
        np.asarray(value, dtype=float)
        return True
    except (TypeError, ValueError):
        return False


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


def _vector(source: str, key: str, value: Any, size: int, non_negative: bool = False) -> np.ndarray:
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != size:
        raise ScenarioError(source, key, value, f"a list of {size} numbers")
    out = np.array([_number(source, f"{key}[{i}]", v, 0.0 if non_negative else None) for i, v in enumerate(value)])
    return out


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise InputError("scenario value", value, "a bool, number, string or list")


def dumps_toml(data: Mapping[str, Any]) -> str:
    """Write a scenario table as TOML text: sections of scalars and lists, and arrays of tables
    (``[[events]]``, ``[[ground.patches]]``)."""
    lines: list[str] = []
    for section, table in data.items():
        if isinstance(table, list):  # an array of tables
            for entry in table:
                lines.append(f"[[{section}]]")
                lines.extend(f"{key} = {_toml_value(value)}" for key, value in entry.items())
                lines.append("")
            continue
        lines.append(f"[{section}]")
        nested = {key: value for key, value in table.items() if _table_list(value)}
        for key, value in table.items():
            if key not in nested:
                lines.append(f"{key} = {_toml_value(value)}")
        lines.append("")
        for key, entries in nested.items():
            for entry in entries:
                lines.append(f"[[{section}.{key}]]")
                lines.extend(f"{k} = {_toml_value(v)}" for k, v in entry.items())
                lines.append("")
    return "\n".join(lines)


def _table_list(value: Any) -> bool:
    """True for a non-empty list of tables (written as ``[[section.key]]``)."""
    return isinstance(value, list) and bool(value) and all(isinstance(v, Mapping) for v in value)
