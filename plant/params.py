"""Physical parameters of the plant, as frozen dataclasses (SI units).

Each field says its unit and source (the paper, the authors' code, or a project choice documented in docs/).
Constructing a parameter set with a bad value raises
:class:`~plant.exceptions.InputError` naming the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from . import validation as check
from .exceptions import InputError

GRAVITY_MPS2 = np.array([0.0, 0.0, -9.81])  # world-frame gravity [m/s^2], z up

GROUND_MODELS = ("stick_slip", "regularised")
MAX_FRICTION_PATCHES = 8
"""Most friction patches a :class:`GroundParams` may hold (the compiled kernels pack them in a fixed array)."""
MAX_SLOPE_DEG = 45.0
"""Largest ``|slope_deg|`` a :class:`GroundParams` accepts [deg]."""
"""Friction laws of :class:`GroundParams` (``model``); docs/plant.md sections 2 and 2b."""

FOOT_EFFECTIVE_MASS_KG = 0.1
"""Smallest effective mass a horizontal force at a foot acts on, default robot standing [kg].

``1 / lambda_max`` of the horizontal block of the foot mobility (``plant.dynamics.foot_mobility``) is
0.105 kg (lateral) for a foot under a hip at 0.5 m body height; rounded. It sets the default stick
damping ``d_t = 2 sqrt(k_t m_eff)`` (critical for that mass)."""

_BODY_MASS_KG = 4.3  # paper, section II ("4.3 kg")
_BODY_BOX_M = (0.4, 0.2, 0.2)  # length, width, height of the body box [m] (authors' code)


def _box_inertia(mass_kg: float, box_m: tuple[float, float, float]) -> tuple[float, float, float]:
    """Principal moments of a solid box [kg m^2]."""
    a, b, c = box_m
    return (mass_kg * (b * b + c * c) / 12.0, mass_kg * (a * a + c * c) / 12.0, mass_kg * (a * a + b * b) / 12.0)


def _default_hips() -> np.ndarray:
    # FR, FL, HR, HL; body frame x forward, y left [m] (authors' code: hips at (+-0.2, +-0.1, 0))
    return np.array([[0.2, -0.1, 0.0], [0.2, 0.1, 0.0], [-0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])


@dataclass(frozen=True)
class HuskyParams:
    """Rigid body and leg geometry of the Husky Reduced Order Model.

    Attributes
    ----------
    mass : float
        Body mass [kg]. Source: paper, section II (4.3 kg); legs are massless.
    inertia : ndarray (3,)
        Principal moments of inertia about the body axes [kg m^2]. Source: solid
        box 0.4 x 0.2 x 0.2 m of the paper's mass (authors' code).
    hip_offsets : ndarray (4, 3)
        Hip positions ``l_h`` in the body frame, legs FR, FL, HR, HL [m].
        Source: authors' code, (+-0.2, +-0.1, 0).
    leg_length : float
        Nominal leg length [m], used for the standing height. Source: project default (0.5 m), the leg length of
        the authors' model.
    """

    mass: float = _BODY_MASS_KG
    inertia: np.ndarray = field(default_factory=lambda: np.array(_box_inertia(_BODY_MASS_KG, _BODY_BOX_M)))
    hip_offsets: np.ndarray = field(default_factory=_default_hips)
    leg_length: float = 0.5

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", check.positive("HuskyParams.mass", self.mass, "kg"))
        inertia = check.array("HuskyParams.inertia", self.inertia, (3,), copy=True)
        if np.any(inertia <= 0.0):
            raise InputError("HuskyParams.inertia", inertia.tolist(), "three finite moments > 0 kg m^2")
        a, b, c = inertia
        if a + b < c or b + c < a or a + c < b:
            raise InputError("HuskyParams.inertia", inertia.tolist(), "moments satisfying the triangle inequality")
        inertia.setflags(write=False)
        object.__setattr__(self, "inertia", inertia)
        hips = check.array("HuskyParams.hip_offsets", self.hip_offsets, (4, 3), copy=True)
        hips.setflags(write=False)
        object.__setattr__(self, "hip_offsets", hips)
        object.__setattr__(self, "leg_length", check.positive("HuskyParams.leg_length", self.leg_length, "m"))

    @property
    def weight_N(self) -> float:
        """Body weight ``m |g|`` [N]."""
        return self.mass * float(-GRAVITY_MPS2[2])

    def with_mass(self, mass_kg: float) -> "HuskyParams":
        """The same robot with body mass ``mass_kg`` and the inertia scaled by ``mass_kg / mass`` (a payload
        spread like the body's own mass: the CoM and the hips stay where they are) [kg]."""
        mass_kg = check.positive("HuskyParams.with_mass.mass_kg", mass_kg, "kg")
        return HuskyParams(mass=mass_kg, inertia=self.inertia * (mass_kg / self.mass), hip_offsets=self.hip_offsets,
                           leg_length=self.leg_length)


@dataclass(frozen=True)
class FrictionPatch:
    """A strip of ground ``x_min_m <= x < x_max_m`` (world x, any y) with its own friction.

    The friction under a foot is the patch's when the foot's world x is in the strip, else the
    ground's (:class:`GroundParams`). On a slope the strip is the part of the tilted plane between two
    vertical planes ``x = x_min_m`` and ``x = x_max_m``.

    Attributes
    ----------
    x_min_m, x_max_m : float
        The strip's edges, world x [m]; ``x_min_m < x_max_m``; either may be infinite (a half-plane).
    mu_s : float
        Static friction coefficient on the strip [-], > 0.
    mu_c : float, optional
        Coulomb (sliding) coefficient on the strip, ``0 < mu_c <= mu_s``; default ``0.9 mu_s`` (as the
        ground's own default).
    """

    x_min_m: float
    x_max_m: float
    mu_s: float
    mu_c: float | None = None

    def __post_init__(self) -> None:
        for name in ("x_min_m", "x_max_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
                    or math.isnan(value):
                raise InputError(f"FrictionPatch.{name}", value, "a number (world x) [m], +-inf allowed")
            object.__setattr__(self, name, float(value))
        if not self.x_min_m < self.x_max_m:
            raise InputError("FrictionPatch.x_max_m", self.x_max_m, f"a number > x_min_m = {self.x_min_m} m")
        mu_s = check.positive("FrictionPatch.mu_s", self.mu_s)
        object.__setattr__(self, "mu_s", mu_s)
        mu_c = 0.9 * mu_s if self.mu_c is None else check.positive("FrictionPatch.mu_c", self.mu_c)
        if mu_c > mu_s:
            raise InputError("FrictionPatch.mu_c", mu_c, f"0 < mu_c <= mu_s = {mu_s}")
        object.__setattr__(self, "mu_c", mu_c)

    def contains(self, x_m: float) -> bool:
        """True if world ``x_m`` lies in the strip ``x_min_m <= x < x_max_m``."""
        return self.x_min_m <= x_m < self.x_max_m


@dataclass(frozen=True)
class GroundParams:
    """Compliant ground with Stribeck friction (paper eq. 7).

    Two friction laws (``model``), the same normal law (docs/plant.md sections 1, 2 and 2b):

    * ``"stick_slip"`` (default): set-valued Coulomb-Stribeck friction realised with one anchor point
      per foot and horizontal axis (plant state). A sticking foot is pulled toward its anchor by
      ``-k_t (p - anchor) - d_t v``, capped at the static limit ``mu_s u_z``; beyond it the foot
      slides with the paper's kinetic friction ``s(v) u_z`` plus ``mu_v v`` and drags its anchor.
      A foot below the limit does not move (after the elastic transient).
    * ``"regularised"``: ``sgn(v)`` replaced by ``tanh(v / v_eps)`` (the model of the first
      milestone, kept bit-identical so that earlier figures can be reproduced). Feet creep under any
      tangential load, and the friction limit is ``mu_c``, not ``mu_s``.

    Attributes
    ----------
    k_gz : float
        Normal stiffness [N/m]. Source: authors' code (8000).
    k_dz : float
        Normal damping [N s/m]. Source: authors' code, ``3 sqrt(k_gz)``.
    mu_s : float
        Static friction coefficient [-]. Source: paper scenario (0.2).
    mu_c : float
        Coulomb (sliding) friction coefficient [-], ``0 < mu_c <= mu_s``.
        Default (``None``): ``0.9 mu_s`` (authors' code).
    mu_v : float
        Viscous friction coefficient [N s/m]. Source: authors' code (0.85).
    v_s : float
        Stribeck velocity [m/s]. Source: authors' code (1e-3).
    v_eps : float
        ``"regularised"`` only: width of the regularised sign, ``sgn(v) ~ tanh(v / v_eps)`` [m/s].
        Project choice (not in the paper), 0.012 m/s: the smallest width RK4 at dt = 1e-4 s keeps
        stable for mu_s up to 0.6 (``plant.dynamics.min_stable_v_eps``). Cost: creep of about
        ``v_eps atanh(F / (mu_c u_z))``. See docs/plant.md section 2.
    model : {"stick_slip", "regularised"}
        Friction law (default ``"stick_slip"``).
    k_t : float
        ``"stick_slip"`` only: tangential stiffness of a sticking foot [N/m]. Project choice (the
        paper's sgn is rigid: a sticking foot does not move at all), default ``10 k_gz`` = 8e4 N/m:
        the sensitivity study (docs/plant.md section 2b) shows the sliding distances converged there
        (within 4 % of k_t = 8e5) while ``k_gz`` itself leaves 10-25 %; RK4 at dt = 1e-4 s keeps a
        stability margin of 4.7 (``HROM.max_stable_dt``).
    d_t : float
        ``"stick_slip"`` only: tangential damping of a sticking foot [N s/m]. Default (``None``):
        ``2 sqrt(k_t m_eff)`` with ``m_eff`` = :data:`FOOT_EFFECTIVE_MASS_KG`, critical for the
        lateral effective mass of a foot (178.9 N s/m at the default ``k_t``).
    slope_deg : float
        Tilt of the ground plane about the world y axis [deg], uphill toward +x; the plane passes
        through the world origin (``z = x tan(slope)``). Default 0 (level). The normal law acts along
        the plane's normal ``n = (-sin, 0, cos)``, friction per in-plane axis ``t_1 = (cos, 0, sin)``
        and ``t_2 = y`` (the friction pyramid aligned with the surface), and the anchors are in-plane
        coordinates ``(t_1 . p, y)`` (docs/plant.md section 2c). ``|slope_deg| <= 45``.
    patches : tuple of FrictionPatch
        Strips of ground with their own friction (at most :data:`MAX_FRICTION_PATCHES`, not
        overlapping; a list or mappings with the :class:`FrictionPatch` fields are accepted). Default
        none: ``mu_s``/``mu_c`` everywhere.
    """

    k_gz: float = 8000.0
    k_dz: float | None = None
    mu_s: float = 0.2
    mu_c: float | None = None
    mu_v: float = 0.85
    v_s: float = 1e-3
    v_eps: float = 0.012
    model: str = "stick_slip"
    k_t: float = 80000.0
    d_t: float | None = None
    slope_deg: float = 0.0
    patches: tuple = ()

    def __post_init__(self) -> None:
        k_gz = check.positive("GroundParams.k_gz", self.k_gz, "N/m")
        object.__setattr__(self, "k_gz", k_gz)
        k_dz = (3.0 * math.sqrt(k_gz) if self.k_dz is None
                else check.non_negative("GroundParams.k_dz", self.k_dz, "N s/m"))
        object.__setattr__(self, "k_dz", k_dz)
        mu_s = check.positive("GroundParams.mu_s", self.mu_s)
        object.__setattr__(self, "mu_s", mu_s)
        mu_c = 0.9 * mu_s if self.mu_c is None else check.positive("GroundParams.mu_c", self.mu_c)
        if mu_c > mu_s:
            raise InputError("GroundParams.mu_c", mu_c, f"0 < mu_c <= mu_s = {mu_s}")
        object.__setattr__(self, "mu_c", mu_c)
        object.__setattr__(self, "mu_v", check.non_negative("GroundParams.mu_v", self.mu_v, "N s/m"))
        object.__setattr__(self, "v_s", check.positive("GroundParams.v_s", self.v_s, "m/s"))
        object.__setattr__(self, "v_eps", check.positive("GroundParams.v_eps", self.v_eps, "m/s"))
        if not isinstance(self.model, str) or self.model not in GROUND_MODELS:
            raise InputError("GroundParams.model", self.model, f"one of: {', '.join(GROUND_MODELS)}")
        k_t = check.positive("GroundParams.k_t", self.k_t, "N/m")
        object.__setattr__(self, "k_t", k_t)
        d_t = (2.0 * math.sqrt(k_t * FOOT_EFFECTIVE_MASS_KG) if self.d_t is None
               else check.non_negative("GroundParams.d_t", self.d_t, "N s/m"))
        object.__setattr__(self, "d_t", d_t)
        slope = check.finite("GroundParams.slope_deg", self.slope_deg, "deg")
        if abs(slope) > MAX_SLOPE_DEG:
            raise InputError("GroundParams.slope_deg", slope,
                             f"an angle in [-{MAX_SLOPE_DEG:g}, {MAX_SLOPE_DEG:g}] deg")
        object.__setattr__(self, "slope_deg", slope)
        object.__setattr__(self, "patches", _patches(self.patches))

    @property
    def stick_slip(self) -> bool:
        """True for the stick-slip friction law."""
        return self.model == "stick_slip"

    @property
    def level(self) -> bool:
        """True on level ground (``slope_deg == 0``)."""
        return self.slope_deg == 0.0

    @property
    def uniform(self) -> bool:
        """True without friction patches (``mu_s``, ``mu_c`` everywhere)."""
        return not self.patches

    @property
    def slope_rad(self) -> float:
        """``slope_deg`` in radians."""
        return math.radians(self.slope_deg)

    @property
    def surface_normal(self) -> np.ndarray:
        """Unit normal of the ground plane, world, ``(-sin, 0, cos)`` of the slope (3,)."""
        a = self.slope_rad
        return np.array([-math.sin(a), 0.0, math.cos(a)])

    @property
    def surface_frame(self) -> np.ndarray:
        """Rows ``t_1, t_2, n`` (3, 3): the in-plane axes (uphill, world y) and the normal, world.

        ``surface_frame @ v`` gives a world vector's surface-frame components; its transpose maps back.
        On level ground it is the identity.
        """
        a = self.slope_rad
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    def surface_height_m(self, x_m: float | np.ndarray) -> float | np.ndarray:
        """World z of the ground plane at world ``x_m``: ``x tan(slope)`` [m]."""
        return np.asarray(x_m, dtype=float) * math.tan(self.slope_rad) if self.slope_deg != 0.0 else \
            np.zeros_like(np.asarray(x_m, dtype=float))

    def friction_at(self, x_m: float) -> tuple[float, float]:
        """``(mu_s, mu_c)`` under a point at world ``x_m``: the patch's where one holds it, else the ground's."""
        for patch in self.patches:
            if patch.contains(x_m):
                return patch.mu_s, patch.mu_c
        return self.mu_s, self.mu_c


_RANGE_FIELDS = ("leg_length_m", "hip_frontal_rad", "hip_sagittal_rad")
_LIMIT_FIELDS = ("leg_force_max_N", "hip_rate_max_radps", "leg_rate_max_mps", "hip_accel_max_radps2",
                 "leg_accel_max_mps2")
_UNITS = {"leg_force_max_N": "N", "hip_rate_max_radps": "rad/s", "leg_rate_max_mps": "m/s",
          "hip_accel_max_radps2": "rad/s^2", "leg_accel_max_mps2": "m/s^2", "leg_length_m": "m",
          "hip_frontal_rad": "rad", "hip_sagittal_rad": "rad"}


@dataclass(frozen=True)
class ActuatorParams:
    """Limits of the legs' actuators (docs/plant.md section 2d); every default is "no limit".

    Attributes
    ----------
    leg_force_max_N : float
        Largest axial compressive force a leg's prismatic actuator holds [N], > 0 (``inf``: none). Above it the
        leg yields: it shortens at the rate that holds the axial force at the limit.
    leg_length_m, hip_frontal_rad, hip_sagittal_rad : tuple (min, max)
        Hard stops of the leg length [m] and the hip frontal / sagittal angles [rad], ``min < max`` (either may be
        infinite). A joint outside its range at the end of a physics step is put back on the bound and its
        outward rate zeroed (a perfectly inelastic stop).
    hip_rate_max_radps, leg_rate_max_mps : float
        Largest joint rate of the hips [rad/s] and the legs [m/s], > 0 (``inf``: none).
    hip_accel_max_radps2, leg_accel_max_mps2 : float
        Largest joint acceleration ``|u_L|`` of the hips [rad/s^2] and the legs [m/s^2], > 0 (``inf``: none).

    The shipped profile with figures: :meth:`husky_profile`.
    """

    leg_force_max_N: float = math.inf
    leg_length_m: tuple = (-math.inf, math.inf)
    hip_frontal_rad: tuple = (-math.inf, math.inf)
    hip_sagittal_rad: tuple = (-math.inf, math.inf)
    hip_rate_max_radps: float = math.inf
    leg_rate_max_mps: float = math.inf
    hip_accel_max_radps2: float = math.inf
    leg_accel_max_mps2: float = math.inf

    def __post_init__(self) -> None:
        for name in _LIMIT_FIELDS:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
                    or math.isnan(value) or value <= 0.0:
                raise InputError(f"ActuatorParams.{name}", value, f"a number > 0 {_UNITS[name]} (inf: no limit)")
            object.__setattr__(self, name, float(value))
        for name in _RANGE_FIELDS:
            object.__setattr__(self, name, _range(f"ActuatorParams.{name}", getattr(self, name), _UNITS[name]))

    @property
    def enabled(self) -> bool:
        """True if any limit is finite (the plant then takes the limited step; otherwise today's, bit for bit)."""
        ranges = (v for name in _RANGE_FIELDS for v in getattr(self, name))
        return any(math.isfinite(v) for v in (*(getattr(self, n) for n in _LIMIT_FIELDS), *ranges))

    @classmethod
    def husky_profile(cls) -> "ActuatorParams":
        """The shipped profile: each figure a stated multiple of the peak the shipped scenarios reach
        (``paper``, ``grippy``, ``sprint``; measured by ``python -m studies.actuator_peaks``, docs/plant.md 2d)."""
        return cls(**HUSKY_ACTUATOR_PROFILE)


HUSKY_ACTUATOR_PROFILE: dict = {
    "leg_force_max_N": 58.0,  # 1.5 x 38.48 N (sprint, erg), the largest axial leg force of the shipped runs
    "leg_length_m": (0.17, 0.65),  # [0.2498, 0.5679] m reached, widened by 25 % of the span each side
    "hip_frontal_rad": (-0.15, 0.10),  # [-0.1078, 0.0533] rad reached, widened likewise
    "hip_sagittal_rad": (-0.38, 0.41),  # [-0.2478, 0.2708] rad reached, widened likewise
    "hip_rate_max_radps": 9.7,  # 1.5 x 6.404 rad/s (sagittal, sprint)
    "leg_rate_max_mps": 4.3,  # 1.5 x 2.814 m/s (sprint)
    "hip_accel_max_radps2": 750.0,  # 1.5 x 497.3 rad/s^2 (frontal, sprint)
    "leg_accel_max_mps2": 200.0,  # 1.5 x 132.7 m/s^2 (grippy)
}
"""The figures of :meth:`ActuatorParams.husky_profile`: the paper gives no actuator figures of the Husky Carbon, so
each is a stated multiple of the peak the shipped ``paper``, ``grippy`` and ``sprint`` runs reach without limits
(enforcers none, erg, qp; ``python -m studies.actuator_peaks``, docs/plant.md 2d): forces, rates and accelerations
1.5 x the peak, ranges the reached range widened by 25 % of its span on each side, two significant figures rounded
away from the peak."""


def _range(field_name: str, value: object, unit: str) -> tuple[float, float]:
    """A joint range ``(min, max)`` with ``min < max`` (NaN refused, infinities allowed)."""
    if isinstance(value, (str, bytes)):
        raise InputError(field_name, value, f"a pair (min, max) of numbers [{unit}], +-inf allowed")
    try:
        lo, hi = (float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise InputError(field_name, value, f"a pair (min, max) of numbers [{unit}], +-inf allowed") from None
    if any(isinstance(v, bool) for v in value) or math.isnan(lo) or math.isnan(hi):  # type: ignore[union-attr]
        raise InputError(field_name, value, f"a pair (min, max) of numbers [{unit}], +-inf allowed")
    if not lo < hi:
        raise InputError(field_name, list(value), f"a pair (min, max) with min < max [{unit}]")  # type: ignore
    return lo, hi


def _patches(value: object) -> tuple:
    """``GroundParams.patches`` as a validated tuple of :class:`FrictionPatch`, sorted by ``x_min_m``."""
    if isinstance(value, FrictionPatch) or isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise InputError("GroundParams.patches", value, "a list of friction patches (x_min_m, x_max_m, mu_s[, mu_c])")
    out = []
    for k, item in enumerate(value):
        if isinstance(item, FrictionPatch):
            out.append(item)
            continue
        if not hasattr(item, "keys"):
            raise InputError(f"GroundParams.patches[{k}]", item,
                             "a FrictionPatch or a table with x_min_m, x_max_m, mu_s[, mu_c]")
        unknown = sorted(set(item) - {"x_min_m", "x_max_m", "mu_s", "mu_c"})
        missing = sorted({"x_min_m", "x_max_m", "mu_s"} - set(item))
        if unknown or missing:
            raise InputError(f"GroundParams.patches[{k}]", dict(item),
                             f"the keys x_min_m, x_max_m, mu_s and optionally mu_c (unknown: {unknown or 'none'}, "
                             f"missing: {missing or 'none'})")
        try:
            out.append(FrictionPatch(**item))
        except InputError as exc:
            raise InputError(f"GroundParams.patches[{k}].{exc.field.split('.', 1)[-1]}", exc.value,
                             exc.allowed) from None
    if len(out) > MAX_FRICTION_PATCHES:
        raise InputError("GroundParams.patches", f"<{len(out)} patches>", f"at most {MAX_FRICTION_PATCHES} patches")
    order = sorted(range(len(out)), key=lambda k: out[k].x_min_m)  # indices as given, by x_min_m
    for i, j in zip(order, order[1:]):
        a, b = out[i], out[j]
        if b.x_min_m < a.x_max_m:
            later = max(i, j)  # the one written second is named; the message gives the other
            raise InputError(f"GroundParams.patches[{later}].x_min_m" if later == j
                             else f"GroundParams.patches[{later}].x_max_m",
                             out[later].x_min_m if later == j else out[later].x_max_m,
                             f"a strip that does not overlap patches[{min(i, j)}] "
                             f"([{a.x_min_m}, {a.x_max_m}) and [{b.x_min_m}, {b.x_max_m}) overlap)")
    return tuple(out[k] for k in order)


def as_dict(params: object) -> dict:
    """Return a dataclass instance as a plain dict (arrays as nested lists), for logs and metadata."""
    out = {}
    for f in fields(params):  # type: ignore[arg-type]
        value = getattr(params, f.name)
        if isinstance(value, np.ndarray):
            value = value.tolist()
        elif isinstance(value, tuple) and all(hasattr(v, "__dataclass_fields__") for v in value):
            value = [as_dict(v) for v in value]
        out[f.name] = value
    return out
