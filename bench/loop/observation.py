"""What the enforcer is given at a walking control step: the :class:`~governors.base.Observation` of the buffer
the kernels filled (:data:`bench.loop.buffers.OBSERVATION`) and the run's constants.

The observation's arrays are views of that step's buffer (the loop takes a fresh buffer every step, so a recorded
observation is never overwritten); the constants are read-only arrays shared by every step. What stays constant
while walking is passed as a constant, not read from the buffer (a view and a ``float()`` cost about 0.2 us per
step): the friction coefficient without ``[model] friction = "under_feet"``, the reference's rate without a speed
change on a straight line.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from bench.loop.buffers import N_SCHEDULE, O_FEET, O_HIPS, O_MU, O_RATE, O_ROT, O_SFEET, O_TIMES, O_XP, O_XR
from bench.scenario import Scenario
from governors.base import Observation
from plant.state import TROT_PAIRS

ObservationMaker = Callable[[int, int, np.ndarray], Observation]
"""``observation(row, phase, buf)``: the observation of walking control row ``row`` of phase ``phase`` from the
filled buffer ``buf``."""

_PAIR_TUPLES = (tuple(TROT_PAIRS[0]), tuple(TROT_PAIRS[1]))
SCHEDULE_PAIRS = tuple(tuple(_PAIR_TUPLES[(j + p) % 2] for j in range(N_SCHEDULE)) for p in range(2))
"""The schedule's stance pairs of an even phase (entry 0) and of an odd one (entry 1)."""


def observation_maker(sc: Scenario, K: np.ndarray, faces: np.ndarray) -> ObservationMaker:
    """The observation of a walking row of scenario ``sc``: the buffer's views and what the enforcers believe
    (``[model]``: the mass; the body PD gains ``K`` (3, 6) and the TIP rows' pyramid ``faces`` (F, 2), given
    read-only; the plant's own are ``sc.husky`` and ``sc.ground``). With ``[model] constraints`` holding
    ``"force_bound"`` the observation also carries the stance hips and ``[model] force_max_N``; with
    ``"workspace"`` the stance hips, ``R_B``, the plant's joint ranges (``[actuators]``) and ``[model]
    workspace_preview_s``. Without either, today's observation (the defaults: both classes off)."""
    normal = sc.ground.surface_normal
    normal.setflags(write=False)
    mu_fixed = None if sc.model.under_feet else float(sc.model_mu)
    maker = observation_maker_plain(sc, K, faces, normal, mu_fixed, fixed_rate(sc))
    if sc.model.force_bound:
        maker = _bounded(maker, sc.model.force_max_N)
    if sc.model.workspace:
        maker = _with_workspace(maker, joint_ranges(sc), sc.model.workspace_preview_s)
    return maker


def fixed_rate(sc: Scenario) -> np.ndarray | None:
    """The reference's rate every walking observation of ``sc`` is given as a constant (read-only), or None where
    it is read from the buffer (a speed change, a path that steers)."""
    return None if any(e.kind == "speed" for e in sc.events) or sc.path.steering else _constant_rate(sc)


def joint_ranges(sc: Scenario) -> np.ndarray:
    """The ``(min, max)`` (3, 2) of the leg length [m] and the frontal and sagittal hip angles [rad] of the plant's
    ``[actuators]`` (:data:`governors.tip.WORKSPACE_JOINTS`), read-only; NaN without the table."""
    act = sc.actuators
    out = np.full((3, 2), np.nan) if act is None else np.array(
        [act.leg_length_m, act.hip_frontal_rad, act.hip_sagittal_rad], dtype=float)
    out.setflags(write=False)
    return out


def observation_maker_plain(sc: Scenario, K: np.ndarray, faces: np.ndarray, normal: np.ndarray,
                            mu_fixed: float | None, rate_fixed: np.ndarray | None) -> ObservationMaker:
    """The observation of a walking row without the force bound (the paper's rows: today's observation)."""
    dt_c = sc.control_dt_s
    mass, u_min = sc.model.mass_kg, sc.u_min_N
    K_ro = K.copy()
    K_ro.setflags(write=False)

    def observation(row: int, phase: int, buf: np.ndarray) -> Observation:
        pairs = SCHEDULE_PAIRS[phase % 2]
        return Observation(
            time_s=row * dt_c, x_p=buf[O_XP:O_XP + 6], x_r=buf[O_XR:O_XR + 6],
            x_r_rate=buf[O_RATE:O_RATE + 6] if rate_fixed is None else rate_fixed,
            stance_pair=pairs[0], stance_feet=buf[O_FEET:O_FEET + 6].reshape(2, 3), K=K_ro, mass=mass,
            mu_s=float(buf[O_MU]) if mu_fixed is None else mu_fixed, u_min=u_min, dt=dt_c,
            schedule_times_s=buf[O_TIMES:O_TIMES + N_SCHEDULE], schedule_pairs=pairs,
            schedule_feet=buf[O_SFEET:O_SFEET + 6 * N_SCHEDULE].reshape(N_SCHEDULE, 2, 3),
            friction_faces=faces, surface_normal=normal,
        )

    return observation


def _bounded(plain: ObservationMaker, force_max_N: float) -> ObservationMaker:
    """``plain``'s observation with the force bound ``force_max_N`` [N] and the stance hips of the buffer."""
    replace = dataclasses.replace

    def observation(row: int, phase: int, buf: np.ndarray) -> Observation:
        return replace(plain(row, phase, buf), stance_hips=buf[O_HIPS:O_HIPS + 6].reshape(2, 3),
                       force_max_N=force_max_N)

    return observation


def _with_workspace(inner: ObservationMaker, ranges: np.ndarray, preview_s: float) -> ObservationMaker:
    """``inner``'s observation with the workspace rows' inputs: the stance hips and ``R_B`` of the buffer, the joint
    ``ranges`` (3, 2) and the preview time ``preview_s`` [s]."""
    replace = dataclasses.replace

    def observation(row: int, phase: int, buf: np.ndarray) -> Observation:
        return replace(inner(row, phase, buf), stance_hips=buf[O_HIPS:O_HIPS + 6].reshape(2, 3),
                       body_rotation=buf[O_ROT:O_ROT + 9].reshape(3, 3), joint_ranges=ranges,
                       workspace_preview_s=preview_s)

    return observation


def _constant_rate(sc: Scenario) -> np.ndarray:
    """The target reference's rate (6,) while walking at the constant speed ``sc.speed_mps`` along the surface,
    read-only."""
    c, s = math.cos(sc.ground.slope_rad), math.sin(sc.ground.slope_rad)
    rate = np.array([sc.speed_mps * c, 0.0, sc.speed_mps * s, 0.0, 0.0, 0.0]) if s != 0.0 else \
        np.array([sc.speed_mps, 0.0, 0.0, 0.0, 0.0, 0.0])
    rate.setflags(write=False)
    return rate
