"""Compiled view of :mod:`plant.params`: the parameters packed into the flat arrays the kernels take.

Parameters are packed once by :func:`pack_params` into two float64 arrays, each declared once as a
:class:`plant.layout.Layout` (the ``B_*`` and ``G_*`` offsets the kernels use are bound from them):

``body`` (:data:`BODY_SIZE` = 37,): :data:`BODY` = ``[mass, I_x, I_y, I_z, hip_offsets row-major (12),
F_ext (3), actuators (18)]`` [kg, kg m^2, m, N; the limits :data:`ACTUATORS`].
``F_ext`` is an external force on the CoM (world; a push), zero when packed;
the mass, inertia and ``F_ext`` may be changed between steps (:func:`set_external_force`,
:func:`set_body_mass`: disturbances and payloads act on the plant's truth only).

``ground`` (:data:`GROUND_SIZE` = 45,): :data:`GROUND` = ``[k_gz, k_dz, mu_s, mu_c, mu_v, v_s, v_eps, k_t, d_t,
model, sin(slope), cos(slope), n_patches, patches (MAX_FRICTION_PATCHES x PATCH)]`` with ``model``
:data:`MODEL_STICK_SLIP` or :data:`MODEL_REGULARISED` and each patch :data:`PATCH` = ``[x_min, x_max, mu_s,
mu_c]``.

The compiled twins of the ground's queries (:meth:`plant.params.GroundParams.friction_at`, which patch holds a
point, whether the ground is level and uniform) read the packed ``ground`` and are here too.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plant.layout import Layout
from plant.params import MAX_FRICTION_PATCHES, ActuatorParams, GroundParams, HuskyParams

ACTUATORS = Layout([("enabled", 1), ("leg_force_max_N", 1), ("joint_min", 3), ("joint_max", 3), ("rate_max", 3),
                    ("accel_max", 3), ("limits_seen", 4)])
"""The packed actuator limits (:class:`plant.params.ActuatorParams`): ``enabled`` 1.0 / 0.0, the leg force limit,
the joint ranges, rate and acceleration limits per joint kind ``(phi, gamma, r)``; ``limits_seen`` (4,) is the
limited step's output, the limit bits per leg (:data:`plant.actuators.LIMIT_YIELD` ...) OR-ed since last cleared."""

BODY = Layout([("mass_kg", 1), ("inertia_kgm2", 3), ("hip_offsets_m", 12), ("external_force_N", 3),
               ("actuators", ACTUATORS.size)])
"""The packed body (the inertia's diagonal; the hips row-major, one row per leg; the push on the CoM, world; the
actuator limits, :data:`ACTUATORS`)."""
B_MASS, B_INERTIA = BODY.offset("mass_kg"), BODY.offset("inertia_kgm2")
B_HIPS, B_FORCE = BODY.offset("hip_offsets_m"), BODY.offset("external_force_N")
B_ACT = BODY.offset("actuators")
B_ACT_ON, B_FORCE_MAX = B_ACT + ACTUATORS.offset("enabled"), B_ACT + ACTUATORS.offset("leg_force_max_N")
B_Q_MIN, B_Q_MAX = B_ACT + ACTUATORS.offset("joint_min"), B_ACT + ACTUATORS.offset("joint_max")
B_RATE_MAX, B_ACCEL_MAX = B_ACT + ACTUATORS.offset("rate_max"), B_ACT + ACTUATORS.offset("accel_max")
B_LIMITS = B_ACT + ACTUATORS.offset("limits_seen")
BODY_SIZE = BODY.size

PATCH = Layout([("x_min_m", 1), ("x_max_m", 1), ("mu_s", 1), ("mu_c", 1)])
"""One packed friction patch (:class:`plant.params.FrictionPatch`)."""
PATCH_X_MIN, PATCH_X_MAX = PATCH.offset("x_min_m"), PATCH.offset("x_max_m")
PATCH_MU_S, PATCH_MU_C = PATCH.offset("mu_s"), PATCH.offset("mu_c")
PATCH_SIZE = PATCH.size
"""Entries per packed patch: ``[x_min, x_max, mu_s, mu_c]``."""

_GROUND_SCALARS = ("k_gz", "k_dz", "mu_s", "mu_c", "mu_v", "v_s", "v_eps", "k_t", "d_t")
"""The fields of :class:`plant.params.GroundParams` packed as they are, in storage order."""

GROUND = Layout([*((name, 1) for name in _GROUND_SCALARS), ("model", 1), ("sin_slope", 1), ("cos_slope", 1),
                 ("n_patches", 1), ("patches", PATCH_SIZE * MAX_FRICTION_PATCHES)])
"""The packed ground (the first nine entries named as the :class:`plant.params.GroundParams` fields)."""
G_K_GZ, G_K_DZ, G_MU_S, G_MU_C, G_MU_V, G_V_S, G_V_EPS, G_K_T, G_D_T = (GROUND.offset(name)
                                                                        for name in _GROUND_SCALARS)
G_MODEL, G_SIN, G_COS = GROUND.offset("model"), GROUND.offset("sin_slope"), GROUND.offset("cos_slope")
G_N_PATCHES, G_PATCHES = GROUND.offset("n_patches"), GROUND.offset("patches")
GROUND_SIZE = GROUND.size

MODEL_REGULARISED, MODEL_STICK_SLIP = 0.0, 1.0
"""Codes of the friction law in ``ground[G_MODEL]``."""

_INERTIA = BODY.slice("inertia_kgm2")
_FORCE = BODY.slice("external_force_N")


def pack_params(husky: HuskyParams, ground: GroundParams,
                actuators: ActuatorParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pack the parameter dataclasses into the kernels' ``(body (BODY_SIZE,), ground (GROUND_SIZE,))`` arrays.

    ``F_ext`` is packed as zero. On level ground ``sin(slope)`` is exactly 0.0 and ``cos(slope)`` 1.0. The
    actuator limits (:func:`pack_actuators`) are packed disabled for ``actuators`` None or without a finite limit.
    """
    body = BODY.pack({"mass_kg": husky.mass, "inertia_kgm2": husky.inertia, "hip_offsets_m": husky.hip_offsets,
                      "actuators": pack_actuators(actuators)})
    patches = np.zeros((MAX_FRICTION_PATCHES, PATCH_SIZE))
    for k, patch in enumerate(ground.patches):
        patches[k] = PATCH.pack({"x_min_m": patch.x_min_m, "x_max_m": patch.x_max_m, "mu_s": patch.mu_s,
                                 "mu_c": patch.mu_c})
    if ground.level:
        sin_slope, cos_slope = 0.0, 1.0
    else:
        sin_slope, cos_slope = math.sin(ground.slope_rad), math.cos(ground.slope_rad)
    gnd = GROUND.pack({**{name: getattr(ground, name) for name in _GROUND_SCALARS},
                       "model": MODEL_STICK_SLIP if ground.stick_slip else MODEL_REGULARISED,
                       "sin_slope": sin_slope, "cos_slope": cos_slope, "n_patches": len(ground.patches),
                       "patches": patches})
    return body, gnd


def pack_actuators(act: ActuatorParams | None) -> np.ndarray:
    """The :data:`ACTUATORS` block of ``act`` (ACTUATORS.size,); ``enabled`` 0.0 (the unlimited step) for None or
    limits that are all infinite."""
    act = ActuatorParams() if act is None else act
    ranges = (act.hip_frontal_rad, act.hip_sagittal_rad, act.leg_length_m)
    return ACTUATORS.pack({
        "enabled": 1.0 if act.enabled else 0.0, "leg_force_max_N": act.leg_force_max_N,
        "joint_min": [r[0] for r in ranges], "joint_max": [r[1] for r in ranges],
        "rate_max": [act.hip_rate_max_radps, act.hip_rate_max_radps, act.leg_rate_max_mps],
        "accel_max": [act.hip_accel_max_radps2, act.hip_accel_max_radps2, act.leg_accel_max_mps2]})


def set_external_force(body: np.ndarray, force_N) -> None:
    """Set the external force on the CoM in a packed ``body`` (world, [N]); it acts until set again."""
    body[_FORCE] = force_N


def set_body_mass(body: np.ndarray, husky: HuskyParams, mass_kg: float) -> None:
    """Set the body mass in a packed ``body`` to ``mass_kg`` with the inertia of ``husky`` scaled by
    ``mass_kg / husky.mass`` (:meth:`plant.params.HuskyParams.with_mass`; the hips and ``F_ext`` stay)."""
    scaled = husky.with_mass(mass_kg)
    body[B_MASS] = scaled.mass
    body[_INERTIA] = scaled.inertia


@njit(cache=True)
def friction_at(x_m: float, ground: np.ndarray) -> tuple[float, float]:
    """``(mu_s, mu_c)`` under a point at world ``x_m``: its patch's, else the ground's (packed ``ground``; ref.
    :meth:`plant.params.GroundParams.friction_at`, :func:`plant.ground.friction_coefficients`)."""
    for k in range(int(ground[G_N_PATCHES])):
        b = G_PATCHES + PATCH_SIZE * k
        if ground[b + PATCH_X_MIN] <= x_m < ground[b + PATCH_X_MAX]:
            return ground[b + PATCH_MU_S], ground[b + PATCH_MU_C]
    return ground[G_MU_S], ground[G_MU_C]


@njit(cache=True)
def patch_at(x_m: float, ground: np.ndarray) -> int:
    """Index (in ``GroundParams.patches``, sorted by ``x_min_m``) of the patch under world ``x_m``, -1 for none."""
    for k in range(int(ground[G_N_PATCHES])):
        b = G_PATCHES + PATCH_SIZE * k
        if ground[b + PATCH_X_MIN] <= x_m < ground[b + PATCH_X_MAX]:
            return k
    return -1


@njit(cache=True)
def uniform_level(ground: np.ndarray) -> bool:
    """True on level ground without patches (``GroundParams.level and .uniform``): the kernels take the
    level-only branch (:func:`plant.integrate_fast.rk4_step_level_into`)."""
    return ground[G_SIN] == 0.0 and ground[G_N_PATCHES] == 0.0
