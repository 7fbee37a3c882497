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
