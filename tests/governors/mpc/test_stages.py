"""The MPC's stages (governors/mpc/stages.py): the compiled rows, split and geometry equal their NumPy references."""

from __future__ import annotations

import numpy as np

from governors import tip
from governors.mpc import grf_fast, stage_geometry_fast, stage_geometry_reference, stage_rows_fast, stage_rows_reference
from tests.support.mpc_observations import FEET_A, MASS_KG


def test_fast_stage_rows_and_split_match_the_numpy_reference():
    rng = np.random.default_rng(7)
    n = 12
    p = np.column_stack((rng.uniform(-0.1, 0.1, (n, 2)), 0.5 + rng.uniform(-0.05, 0.05, n)))
    feet = np.stack([FEET_A + rng.normal(0, 0.03, (2, 3)) for _ in range(n)])
    J = np.empty((n, 10, 3))
    d = np.empty((n, 10))
    assert stage_rows_fast(p, feet, MASS_KG, 0.3, 1.5, tip.DEFAULT_FACES, J, d, np.eye(3))
    J_ref, d_ref = stage_rows_reference(p, feet, MASS_KG, 0.3, 1.5)
    np.testing.assert_allclose(J, J_ref, atol=1e-12)
    np.testing.assert_allclose(d, d_ref, atol=1e-12)
    out = np.empty((2, 3))
    a = np.array([0.3, -1.2, 0.7])
    assert grf_fast(p[0], feet[0], a, MASS_KG, out)
    np.testing.assert_allclose(out, tip.grf_from_acceleration(p[0], feet[0], a, MASS_KG), atol=1e-12)
    feet[3, 1] = feet[3, 0]
    assert not stage_rows_fast(p, feet, MASS_KG, 0.3, 1.5, tip.DEFAULT_FACES, J, d, np.eye(3))


def test_fast_stage_geometry_matches_the_reference():
    rng = np.random.default_rng(9)
    for _ in range(30):
        x_p = rng.normal(0, 0.3, 6)
        t = rng.uniform(0.0, 0.6)
        times = np.sort(rng.uniform(0.0, 0.8, 3))
        sched_feet = rng.normal(0, 0.2, (3, 2, 3))
        stance = rng.normal(0, 0.2, (2, 3))
        p_ref, f_ref = stage_geometry_reference(x_p, t, 0.013, 12, times, sched_feet, stance)
        p_com, feet = np.empty((12, 3)), np.empty((12, 2, 3))
        stage_geometry_fast(x_p, t, 0.013, times, sched_feet, stance, p_com, feet)
        np.testing.assert_allclose(p_com, p_ref, atol=1e-15)
        np.testing.assert_array_equal(feet, f_ref)
