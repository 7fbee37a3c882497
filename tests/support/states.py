"""Random plant states and rotations for the plant's tests (``rng``: a ``numpy.random.Generator``)."""

from __future__ import annotations

import numpy as np

from plant import state as S


def random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def random_joints(rng, n=4):
    return rng.uniform(-1.2, 1.2, n), rng.uniform(-1.2, 1.2, n), rng.uniform(0.1, 0.9, n)


def random_state(rng) -> np.ndarray:
    x = np.zeros(S.STATE_SIZE)
    phi, gamma, r = random_joints(rng)
    x[S.PHI], x[S.GAMMA], x[S.LENGTH] = phi, gamma, r
    x[S.QD_LEGS] = rng.normal(0, 2, 12)
    x[S.ROTATION] = random_rotation(rng).ravel()
    x[S.POSITION] = rng.normal(0, 1, 3)
    x[S.VELOCITY] = rng.normal(0, 1, 3)
    x[S.OMEGA] = rng.normal(0, 2, 3)
    return x


def flying_state(rng, omega):
    x = random_state(rng)
    x[S.POSITION] = [0.3, -0.2, 50.0]  # far above the ground: no foot touches
    x[S.VELOCITY] = [0.4, -0.3, 2.0]
    x[S.OMEGA] = omega
    return x


def rotation_z(angle_rad: float) -> np.ndarray:
    """The rotation (3, 3) about world z by ``angle_rad``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def gait_state(velocity=(0.0, 0.0, 0.0), rotation=None, rng=None) -> np.ndarray:
    """A plant state for the gait's tests: the body at (0.3, -0.02, 0.498) m, legs 0.5 m long, ``velocity`` [m/s],
    ``rotation`` (default level); with ``rng`` random leg angles, lengths and rates and body rates too."""
    x = np.zeros(42)
    x[8:12] = 0.5
    x[24:33] = (np.eye(3) if rotation is None else rotation).ravel()
    x[33:36] = [0.3, -0.02, 0.498]
    x[36:39] = velocity
    if rng is not None:
        x[0:4] = rng.normal(scale=0.05, size=4)
        x[4:8] = rng.normal(scale=0.1, size=4)
        x[8:12] = 0.5 + rng.normal(scale=0.01, size=4)
        x[12:24] = rng.normal(scale=0.3, size=12)
        x[39:42] = rng.normal(scale=0.3, size=3)
    return x
