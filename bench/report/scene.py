"""What the pictures of a run draw besides the logged robot: body geometry, ground, friction, events.

:func:`scene_from_metadata` reads it from a result's ``metadata.json`` (the scenario text stored under
``scenario_toml``), so a picture needs nothing but the result directory. Every part is optional and
absent parts are empty (level ground, one friction coefficient, no events), so the same reader serves
the scenarios shipped today and the stress scenarios' additions (docs/benchmark.md, "Animations"):

* ``[robot]`` ``mass``, ``inertia``, ``hip_offsets`` (defaults: :class:`plant.params.HuskyParams`);
* ``[ground]`` ``mu_s`` (default: the metadata's ``mu_s``, else :class:`plant.params.GroundParams`),
  ``slope_deg`` (a plane through the origin tilted about the world y axis, uphill toward +x) and
  ``[[ground.patches]]`` (``x_min_m``, ``x_max_m``, ``mu_s``: a strip of other friction);
* ``[controller]`` ``u_min_N``; ``[model]`` ``mu_s`` (what the enforcers believe; default: the ground's);
* ``[[events]]`` with ``type`` and ``t_s``: ``push`` (``force_N``, ``duration_s``), ``speed``
  (``speed_mps``, ``ramp_s``), ``payload`` (``mass_kg``), any other type drawn by its name.

A value of the wrong type raises :class:`plant.exceptions.InputError` naming the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from bench.scenario import DEFAULTS as SCENARIO_DEFAULTS
from plant.exceptions import InputError
from plant.params import GroundParams, HuskyParams

#: How long a momentary event (a speed step without ramp) stays marked in a picture [s].
MARK_DURATION_S = 0.3


@dataclass(frozen=True)
class Patch:
    """A strip ``x_min_m <= x < x_max_m`` (world) of ground with friction coefficient ``mu_s``."""

    x_min_m: float
    x_max_m: float
    mu_s: float


@dataclass(frozen=True)
class Event:
    """A scenario event: what it is, when it starts [s], how long it is drawn [s], its push force [N].

    ``duration_s`` is ``inf`` for a lasting change (a payload); ``force_N`` is None except for a push.
    """

    kind: str
    t_s: float
    duration_s: float
    label: str
    force_N: np.ndarray | None = None

    def active(self, t_s: float) -> bool:
        """True while the event is drawn: ``t_s <= t < t_s + duration_s``."""
        return self.t_s <= t_s < self.t_s + self.duration_s


@dataclass(frozen=True)
class Scene:
    """Body geometry, ground and events of one result.

    Attributes
    ----------
    mass_kg : float
        Body mass [kg].
    body_box_m : ndarray (3,)
        Length, width, height of the body box [m]: the solid box with the robot's mass and inertia.
    hip_offsets_m : ndarray (4, 3)
        Hip positions in the body frame, FR FL HR HL [m].
    mu_s : float
        Static friction coefficient of the ground outside every patch [-].
    model_mu_s : float
        The friction coefficient the enforcers believe [-].
    u_min_N : float
        Minimum normal force of the constraints [N].
    slope_deg : float
        Ground slope about the world y axis, uphill toward +x [deg].
    patches : tuple of Patch
    events : tuple of Event
    """

    mass_kg: float
    body_box_m: np.ndarray
    hip_offsets_m: np.ndarray
    mu_s: float
    model_mu_s: float
    u_min_N: float
    slope_deg: float = 0.0
    patches: tuple[Patch, ...] = ()
    events: tuple[Event, ...] = ()

    @property
    def slope_rad(self) -> float:
        """Ground slope [rad]."""
        return math.radians(self.slope_deg)

    def ground_z(self, x_m: np.ndarray | float) -> np.ndarray:
        """Height of the ground surface at world ``x`` [m]."""
        return np.asarray(x_m, dtype=float) * math.tan(self.slope_rad)

    def surface_rotation(self) -> np.ndarray:
        """Rows: the surface's tangent along x, tangent along y and normal, in world coordinates (3, 3).

        ``surface_rotation() @ u`` expresses a world vector ``u`` in the surface frame (identity on level ground).
        """
        c, s = math.cos(self.slope_rad), math.sin(self.slope_rad)
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    def mu_at(self, x_m: np.ndarray | float) -> np.ndarray:
        """True static friction coefficient under a foot at world ``x`` [-] (the patch's inside a patch)."""
        x = np.asarray(x_m, dtype=float)
        mu = np.full(x.shape, self.mu_s)
        for patch in self.patches:
            mu = np.where((x >= patch.x_min_m) & (x < patch.x_max_m), patch.mu_s, mu)
        return mu

    def active_events(self, t_s: float) -> list[Event]:
        """The events drawn at time ``t_s``."""
        return [e for e in self.events if e.active(t_s)]


def scene_from_metadata(metadata: Mapping[str, Any]) -> Scene:
    """The :class:`Scene` of a result from its metadata (``scenario_toml``, ``mu_s``); defaults where absent."""
    text = str(metadata.get("scenario_toml", "") or "")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("metadata.scenario_toml", " ".join(str(exc).split())[:120], "valid TOML") from None
    fallback_mu = metadata.get("mu_s")
    return scene_from_table(data, default_mu_s=float(fallback_mu) if fallback_mu is not None else None)


def scene_from_table(data: Mapping[str, Any], default_mu_s: float | None = None) -> Scene:
    """The :class:`Scene` of a scenario table (the parsed TOML of a scenario file)."""
    robot = _table(data, "robot")
    ground = _table(data, "ground")
    controller = _table(data, "controller")
    model = _table(data, "model")
    defaults = HuskyParams()
    mass = _number("robot.mass", robot.get("mass", defaults.mass), positive=True)
    inertia = _numbers("robot.inertia", robot.get("inertia", defaults.inertia), (3,))
    hips = _numbers("robot.hip_offsets", robot.get("hip_offsets", defaults.hip_offsets), (4, 3))
    if default_mu_s is None:
        default_mu_s = GroundParams().mu_s
    mu_s = _number("ground.mu_s", ground.get("mu_s", default_mu_s), positive=True)
    u_min_default = SCENARIO_DEFAULTS["controller"]["u_min_N"]
    patches = []
    for i, item in enumerate(_list(ground, "ground.patches")):
        key = f"ground.patches[{i}]"
        patches.append(Patch(_number(f"{key}.x_min_m", item.get("x_min_m")),
                             _number(f"{key}.x_max_m", item.get("x_max_m")),
                             _number(f"{key}.mu_s", item.get("mu_s"), positive=True)))
    return Scene(
        mass_kg=mass,
        body_box_m=body_box_from_inertia(mass, inertia, hips),
        hip_offsets_m=hips,
        mu_s=mu_s,
        model_mu_s=_number("model.mu_s", model.get("mu_s", mu_s), positive=True),
        u_min_N=_number("controller.u_min_N", controller.get("u_min_N", u_min_default)),
        slope_deg=_number("ground.slope_deg", ground.get("slope_deg", 0.0)),
        patches=tuple(patches),
        events=tuple(_event(i, item) for i, item in enumerate(_list(data, "events"))),
    )


def body_box_from_inertia(mass_kg: float, inertia_kgm2: np.ndarray, hip_offsets_m: np.ndarray) -> np.ndarray:
    """Length, width, height of the solid box of ``mass_kg`` with principal moments ``inertia_kgm2`` [m].

    A box of sides a, b, c has ``I_x = m (b^2 + c^2) / 12`` and cyclic, so ``a^2 = 6 (I_y + I_z - I_x) / m``.
    Where the moments are not those of a box (a side would be imaginary), the hips' extent is used instead
    (twice the largest hip offset along x and y, height half the width).
    """
    ix, iy, iz = (float(v) for v in inertia_kgm2)
    sides_sq = 6.0 / mass_kg * np.array([iy + iz - ix, ix + iz - iy, ix + iy - iz])
    if np.all(sides_sq > 0.0):
        return np.sqrt(sides_sq)
    length = 2.0 * float(np.max(np.abs(hip_offsets_m[:, 0])))
    width = 2.0 * float(np.max(np.abs(hip_offsets_m[:, 1])))
    return np.array([length, width, 0.5 * width])


def _event(index: int, item: Any) -> Event:
    key = f"events[{index}]"
    if not isinstance(item, Mapping):
        raise InputError(key, item, "a table with type and t_s")
    kind = item.get("type")
    if not isinstance(kind, str) or not kind:
        raise InputError(f"{key}.type", kind, "an event type (push, speed, payload, ...)")
    t_s = _number(f"{key}.t_s", item.get("t_s"))
    if kind == "push":
        force = _numbers(f"{key}.force_N", item.get("force_N"), (3,))
        duration = _number(f"{key}.duration_s", item.get("duration_s"), positive=True)
        return Event(kind, t_s, duration, f"push {np.linalg.norm(force):.0f} N", force)
    if kind == "speed":
        ramp = _number(f"{key}.ramp_s", item.get("ramp_s", 0.0))
        speed = _number(f"{key}.speed_mps", item.get("speed_mps"))
        return Event(kind, t_s, max(ramp, MARK_DURATION_S), f"speed -> {speed:g} m/s")
    if kind == "payload":
        mass = _number(f"{key}.mass_kg", item.get("mass_kg"))
        return Event(kind, t_s, math.inf, f"payload {mass:+g} kg")
    return Event(kind, t_s, _number(f"{key}.duration_s", item.get("duration_s", MARK_DURATION_S), positive=True), kind)


def _table(data: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    value = data.get(name, {})
    if not isinstance(value, Mapping):
        raise InputError(name, value, "a table")
    return value


def _list(data: Mapping[str, Any], key: str) -> list:
    value = data.get(key.rsplit(".", 1)[-1], [])
    if not isinstance(value, list):
        raise InputError(key, value, "an array of tables")
    return value


def _number(key: str, value: Any, positive: bool = False) -> float:
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            or (positive and value <= 0)):
        raise InputError(key, value, "a finite number" + (" > 0" if positive else ""))
    return float(value)


def _numbers(key: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    try:
        out = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(key, value, f"numbers of shape {shape}") from None
    if out.shape != shape or not np.all(np.isfinite(out)):
        raise InputError(key, value, f"finite numbers of shape {shape}")
    return out
