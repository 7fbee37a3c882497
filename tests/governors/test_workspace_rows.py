"""The workspace row class (docs/tip.md "The workspace rows"): per stance foot ``r_max - r, r - r_min, phi_max - phi,
phi - phi_min, gamma_max - gamma, gamma - gamma_min`` at the CoM ``p + v T + a T^2 / 2``, linearised about the
current CoM and scaled to newtons (``2 m / T^2``, the angles times the leg length); the readable rows
(:mod:`governors.tip`) and their compiled twin (:mod:`governors.tip_fast`) held equal, each row the plant joint it
names, and the linearisation's error over the stance phases of a walking run within the documented bound."""

from __future__ import annotations

import math

import numpy as np
import pytest

from governors import tip, tip_fast
from plant import kinematics
from plant import state as S
from plant.params import HUSKY_ACTUATOR_PROFILE, HuskyParams
from studies.workspace_linearisation import linearisation_errors, log_rotation, measure

MASS_KG = 4.3
RANGES = np.array([HUSKY_ACTUATOR_PROFILE["leg_length_m"], HUSKY_ACTUATOR_PROFILE["hip_frontal_rad"],
                   HUSKY_ACTUATOR_PROFILE["hip_sagittal_rad"]], dtype=float)
LINEARISATION_BOUND_N = 0.5
"""The documented bound on the linearisation error of every workspace row over the stance phases of ``paper``
(docs/tip.md: 0.37 N measured at T = 0.1 s, the leg length's row the largest)."""


def _robot_state(rng):
    """A plant state with random joints and attitude, and its stance pair (FR, HL): ``x, feet, hips, R``."""
    husky = HuskyParams()
    x = np.zeros(S.STATE_SIZE)
    x[S.PHI] = rng.uniform(-0.12, 0.08, 4)
    x[S.GAMMA] = rng.uniform(-0.3, 0.3, 4)
    x[S.LENGTH] = rng.uniform(0.3, 0.55, 4)
    R = log_rotation(*rng.normal(0.0, [0.1, 0.1, 0.5]))
    x[S.ROTATION] = R.ravel()
    x[S.POSITION] = (rng.normal(0.0, 0.1), rng.normal(0.0, 0.1), 0.5)
    feet = kinematics.foot_positions(x, husky)
    hips = x[S.POSITION] + husky.hip_offsets @ R.T
    legs = list(S.TROT_PAIRS[0])
    return x, feet[legs], hips[legs], R, legs


@pytest.mark.parametrize("preview_s", [0.05, 0.1, 0.25])
def test_compiled_workspace_rows_equal_the_reference(preview_s):
    rng = np.random.default_rng(7)
    for _ in range(30):
        _, feet, hips, R, _ = _robot_state(rng)
        v = rng.normal(0.0, 0.4, 3)
        J_ref, d_ref = tip.workspace_rows(v, feet, hips, R, MASS_KG, RANGES, preview_s)
        J = np.full((12, 3), np.nan)
        d = np.full(12, np.nan)
        tip_fast.workspace_rows(v, feet, hips, R, MASS_KG, RANGES, preview_s, J, d)
        np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(J_ref).max()))
        np.testing.assert_allclose(d, d_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(d_ref).max()))


def test_each_row_is_its_plant_joint_at_the_linearisation_point():
    """At ``v = 0, a = 0`` each row is ``(2 m / T^2)(bound - q)`` (angles times ``r``), ``q`` the plant's joint."""
    rng = np.random.default_rng(3)
    T = 0.1
    s = 2.0 * MASS_KG / T**2
    for _ in range(30):
        x, feet, hips, R, legs = _robot_state(rng)
        J, d = tip.workspace_rows(np.zeros(3), feet, hips, R, MASS_KG, RANGES, T)
        h = J @ np.zeros(3) + d
        for i, leg in enumerate(legs):
            r = x[S.LENGTH][leg]
            for k, (q, w) in enumerate(((r, 1.0), (x[S.PHI][leg], r), (x[S.GAMMA][leg], r))):
                assert h[6 * i + 2 * k] == pytest.approx(s * w * (RANGES[k, 1] - q), abs=1e-9)
                assert h[6 * i + 2 * k + 1] == pytest.approx(s * w * (q - RANGES[k, 0]), abs=1e-9)


def test_the_gradient_is_the_inverse_leg_jacobian_and_the_rows_affine_in_a():
    """``G = J_leg^{-1} (-R_B^T)`` (finite differences of the exact joints), and a row at ``a`` is the linearised
    joint at ``p + v T + a T^2 / 2``."""
    rng = np.random.default_rng(11)
    T = 0.1
    for _ in range(10):
        x, feet, hips, R, legs = _robot_state(rng)
        G = tip.stance_joint_gradients(feet, hips, R)
        for i, leg in enumerate(legs):
            jac = kinematics.leg_jacobian(x[S.PHI][leg], x[S.GAMMA][leg], x[S.LENGTH][leg])
            np.testing.assert_allclose(G[i][[1, 2, 0]], np.linalg.inv(jac) @ -R.T, atol=1e-9)
        eps = 1e-6
        for c in range(3):
            dp = np.zeros(3)
            dp[c] = eps
            fd = (tip.stance_joints(feet, hips + dp, R) - tip.stance_joints(feet, hips - dp, R)) / (2 * eps)
            np.testing.assert_allclose(G[:, :, c], fd, atol=1e-6)
        v, a = rng.normal(0.0, 0.4, 3), rng.normal(0.0, 3.0, 3)
        J, d = tip.workspace_rows(v, feet, hips, R, MASS_KG, RANGES, T)
        h = J @ a + d
        q_lin = tip.stance_joints(feet, hips, R) + G @ (v * T + a * T**2 / 2)
        s = 2.0 * MASS_KG / T**2
        r = tip.stance_joints(feet, hips, R)[:, 0]
        for i in range(2):
            for k in range(3):
                w = 1.0 if k == 0 else r[i]
                assert h[6 * i + 2 * k] == pytest.approx(s * w * (RANGES[k, 1] - q_lin[i, k]), abs=1e-9)


def test_an_infinite_bound_gives_an_infinite_row():
    rng = np.random.default_rng(5)
    _, feet, hips, R, _ = _robot_state(rng)
    ranges = RANGES.copy()
    ranges[1] = (-math.inf, math.inf)
    J, d = tip.workspace_rows(np.zeros(3), feet, hips, R, MASS_KG, ranges, 0.1)
    assert np.all(np.isposinf(d[[2, 3, 8, 9]])) and np.all(np.isfinite(d[[0, 1, 4, 5, 6, 7, 10, 11]]))
    assert np.all(np.isfinite(J))


def test_the_linearisation_error_over_the_stance_phases_of_paper_is_within_its_bound():
    m = measure("paper", "none", tip.DEFAULT_WORKSPACE_PREVIEW_S)
    assert m["samples"] > 10000
    worst = max(m[f"max_{name}_N"] for name in tip.WORKSPACE_JOINTS)
    assert 0.0 < worst <= LINEARISATION_BOUND_N


def test_the_linearisation_error_vanishes_without_motion():
    """A log standing still carries no error (the linearisation is exact at its point)."""
    import pandas as pd

    husky = HuskyParams()
    rng = np.random.default_rng(1)
    x, _, _, R, _ = _robot_state(rng)
    feet = kinematics.foot_positions(x, husky)
    rows = {"time_s": np.arange(30) * 0.002, "stance_pair": np.zeros(30, dtype=int)}
    for c, name in enumerate("xyz"):
        rows[f"p_{name}"] = np.full(30, x[S.POSITION][c])
        for j, leg in enumerate(("FR", "FL", "HR", "HL")):
            rows[f"foot_{leg}_{name}"] = np.full(30, feet[j, c])
    from plant.gait import euler_zyx

    for name, value in zip(("roll_rad", "pitch_rad", "yaw_rad"), euler_zyx(R)):
        rows[name] = np.full(30, value)
    err = linearisation_errors(pd.DataFrame(rows), husky.hip_offsets, MASS_KG, 0.02)
    assert err.shape == (20, 2, 3) and err.max() < 1e-9


def test_the_study_prints_its_table_and_refuses_a_preview_past_the_stance(capsys):
    from studies.workspace_linearisation import main

    assert main(["short", "none", "0.1"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in tip.WORKSPACE_JOINTS) and "T = 0.1 s" in out
    with pytest.raises(ValueError, match="shorter than a stance phase"):
        measure("short", "none", 0.3)
