"""Tests of the shared TIP model (governors/tip.py) and its compiled twin (governors/tip_fast.py)."""

from __future__ import annotations

import numpy as np
import pytest

from governors import tip, tip_fast
from plant.exceptions import SingularSupportError
from plant.params import GRAVITY_MPS2
from tests.support import REPO_ROOT

MASS_KG = 4.3
MU_S = 0.2
U_MIN_N = 1.0
K_GAINS = np.array(  # authors' gains: K_p = diag(0, 15, 20), K_d = diag(5, 5, 0)
    [[0, 0, 0, 5, 0, 0], [0, 15, 0, 0, 5, 0], [0, 0, 20, 0, 0, 0]], dtype=float
)


def random_geometry(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A CoM and two stance feet at random (feet at least 0.1 m apart, CoM anywhere near)."""
    while True:
        feet = np.column_stack((rng.uniform(-0.3, 0.3, 2), rng.uniform(-0.2, 0.2, 2), rng.uniform(-0.02, 0.02, 2)))
        if np.hypot(*(feet[0, :2] - feet[1, :2])) > 0.1:
            break
    p_com = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), rng.uniform(0.3, 0.6)])
    return p_com, feet


def random_problem(rng: np.random.Generator):
    p_com, feet = random_geometry(rng)
    x_p = np.concatenate((p_com, rng.normal(0.0, 0.3, 3)))
    x_r = x_p + rng.normal(0.0, 0.1, 6)
    return x_p, x_r, feet


@pytest.mark.parametrize("seed", range(20))
def test_force_balance_is_exact(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x_p, x_r, feet = random_problem(rng)
    u = tip.grf(x_p, x_r, feet, K_GAINS, MASS_KG)
    a = K_GAINS @ (x_r - x_p)
    np.testing.assert_allclose(u.sum(axis=0), MASS_KG * (a - GRAVITY_MPS2), rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_three_distribution_rows_hold(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    x_p, x_r, feet = random_problem(rng)
    u1, u2 = tip.grf(x_p, x_r, feet, K_GAINS, MASS_KG)
    # geometry derived here independently of support_geometry
    s = np.append(feet[0, :2] - feet[1, :2], 0.0)
    s /= np.linalg.norm(s)
    e = np.cross([0.0, 0.0, 1.0], s)
    d1 = s @ (feet[0] - x_p[0:3])
    d2 = s @ (x_p[0:3] - feet[1])
    assert s @ u1 == pytest.approx(s @ u2, abs=1e-10)
    assert d1 * u1[2] == pytest.approx(d2 * u2[2], abs=1e-10)
    assert d1 * (e @ u1) == pytest.approx(d2 * (e @ u2), abs=1e-10)


def test_lever_rule_on_a_simple_case() -> None:
    # feet on the x axis at +0.3 and -0.1, CoM at 0: foot 1 carries d2/L = 0.1/0.4 of the weight
    feet = np.array([[0.3, 0.0, 0.0], [-0.1, 0.0, 0.0]])
    u = tip.grf_from_acceleration(np.array([0.0, 0.0, 0.5]), feet, np.zeros(3), 2.0)
    weight = 2.0 * 9.81
    np.testing.assert_allclose(u, [[0, 0, 0.25 * weight], [0, 0, 0.75 * weight]], atol=1e-12)
    # a sideways push (along e = y) is split by the same lever rule, a push along s evenly
    u = tip.grf_from_acceleration(np.array([0.0, 0.0, 0.5]), feet, np.array([1.0, 2.0, 0.0]), 2.0)
    np.testing.assert_allclose(u[:, 0], [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(u[:, 1], [0.25 * 4.0, 0.75 * 4.0], atol=1e-12)


@pytest.mark.parametrize("seed", range(10))
def test_distribution_matrix_solves_to_the_force_split(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    p_com, feet = random_geometry(rng)
    A = tip.distribution_matrix(p_com, feet)
    F = rng.normal(0.0, 20.0, 3)
    u = np.linalg.solve(A, np.concatenate((F, np.zeros(3))))
    np.testing.assert_allclose(u, tip.force_split(p_com, feet) @ F, rtol=1e-9, atol=1e-9)


def test_distribution_matrix_invertible_exactly_when_the_feet_are_apart() -> None:
    feet = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
    for p_com in ([0, 0, 0.5], [0.5, 0.3, 0.5], [-1.0, 2.0, 0.4]):  # also with the CoM outside the support
        A = tip.distribution_matrix(np.array(p_com, dtype=float), feet)
        assert np.linalg.cond(A) < 1e3
    # det A = -L * (d1 + d2)^2-type scaling: shrinking the support makes A worse-conditioned
    conds = []
    for length in (0.4, 0.04, 0.004):
        f = np.array([[length / 2, 0.0, 0.0], [-length / 2, 0.0, 0.0]])
        conds.append(np.linalg.cond(tip.distribution_matrix(np.array([0.0, 0.0, 0.5]), f)))
    assert conds[0] < conds[1] < conds[2]


def h_from_grf(x_p, x_ref, feet, mu_s=MU_S, u_min=U_MIN_N) -> np.ndarray:
    """The 10 constraint values written out from the GRF, independently of friction_rows."""
    rows = []
    for u in tip.grf(x_p, x_ref, feet, K_GAINS, MASS_KG):
        rows += [mu_s * u[2] - u[0], mu_s * u[2] + u[0], mu_s * u[2] - u[1], mu_s * u[2] + u[1], u[2] - u_min]
    return np.array(rows)


@pytest.mark.parametrize("seed", range(10))
def test_constraint_rows_agree_with_finite_differences_of_grf(seed: int) -> None:
    rng = np.random.default_rng(300 + seed)
    x_p, x_r, feet = random_problem(rng)
    J_r, d_r = tip.constraint_rows(x_p, feet, K_GAINS, MASS_KG, MU_S, U_MIN_N)
    step = 1e-6
    J_fd = np.column_stack(
        [(h_from_grf(x_p, x_r + step * ei, feet) - h_from_grf(x_p, x_r - step * ei, feet)) / (2 * step)
         for ei in np.eye(6)]
    )
    np.testing.assert_allclose(J_r, J_fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(J_r @ x_r + d_r, h_from_grf(x_p, x_r, feet), rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(d_r, h_from_grf(x_p, np.zeros(6), feet), rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(
        tip.constraint_values(x_p, x_r, feet, K_GAINS, MASS_KG, MU_S, U_MIN_N), h_from_grf(x_p, x_r, feet), atol=1e-10
    )


def test_static_load_is_feasible_when_the_com_is_between_the_feet() -> None:
    feet = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
    x_p = np.array([0.05, 0.0, 0.5, 0.2, -0.1, 0.0])
    h = tip.constraint_values(x_p, x_p, feet, K_GAINS, MASS_KG, MU_S, U_MIN_N)
    assert h.min() > 0.0
    # a = 0: no horizontal force, so every friction face equals mu u_z
    u = tip.grf(x_p, x_p, feet, K_GAINS, MASS_KG)
    np.testing.assert_allclose(h[[0, 1, 2, 3]], MU_S * u[0, 2], atol=1e-12)


@pytest.mark.parametrize(
    "feet",
    [
        [[0.1, 0.1, 0.0], [0.1, 0.1, 0.0]],
        [[0.1, 0.1, 0.0], [0.1, 0.1, -0.05]],  # same ground point, different height: still singular
        [[0.1, 0.1, 0.0], [0.1 + 1e-8, 0.1, 0.0]],
    ],
)
def test_singular_support_raises_a_clear_error(feet) -> None:
    feet = np.array(feet)
    x_p = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    for call in (
        lambda: tip.grf(x_p, x_p, feet, K_GAINS, MASS_KG),
        lambda: tip.constraint_rows(x_p, feet, K_GAINS, MASS_KG, MU_S, U_MIN_N),
        lambda: tip.distribution_matrix(x_p[0:3], feet),
    ):
        with pytest.raises(SingularSupportError, match="singular") as info:
            call()
        assert isinstance(info.value, ValueError)
        assert "apart" in str(info.value)


@pytest.mark.parametrize("seed", range(20))
def test_compiled_rows_match_the_reference(seed: int) -> None:
    rng = np.random.default_rng(400 + seed)
    x_p, _, feet = random_problem(rng)
    M = np.empty((6, 3))
    J_a = np.empty((10, 3))
    d_a = np.empty(10)
    J_r = np.empty((10, 6))
    d_r = np.empty(10)
    assert tip_fast.constraint_rows(x_p, feet, K_GAINS, MASS_KG, MU_S, MU_S, U_MIN_N, tip.DEFAULT_FACES,
                                    M, J_a, d_a, J_r, d_r)
    np.testing.assert_allclose(M, tip.force_split(x_p[0:3], feet), rtol=1e-13, atol=1e-13)
    J_a_ref, d_a_ref = tip.acceleration_rows(x_p[0:3], feet, MASS_KG, MU_S, U_MIN_N)
    np.testing.assert_allclose(J_a, J_a_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d_a, d_a_ref, rtol=1e-12, atol=1e-12)
    J_r_ref, d_r_ref = tip.constraint_rows(x_p, feet, K_GAINS, MASS_KG, MU_S, U_MIN_N)
    np.testing.assert_allclose(J_r, J_r_ref, rtol=1e-12, atol=1e-11)
    np.testing.assert_allclose(d_r, d_r_ref, rtol=1e-12, atol=1e-11)


def test_compiled_rows_report_singular_support() -> None:
    feet = np.array([[0.1, 0.1, 0.0], [0.1, 0.1, 0.0]])
    buffers = [np.empty((6, 3)), np.empty((10, 3)), np.empty(10), np.empty((10, 6)), np.empty(10)]
    assert not tip_fast.constraint_rows(np.zeros(6), feet, K_GAINS, MASS_KG, MU_S, MU_S, U_MIN_N, tip.DEFAULT_FACES,
                                        *buffers)


def test_distribution_matrix_invertible_along_a_walking_run() -> None:
    """A stays invertible (well-conditioned) at every control step of a short walk (needs bench.loop.run)."""
    pytest.importorskip("bench.loop.run", reason="bench.loop.run (the closed loop) is not there yet")
    import bench

    result = bench.run("short", "none", record_observations=True)
    assert result.observations, "the run gave the enforcer no observation"
    conds = [np.linalg.cond(tip.distribution_matrix(o.x_p[0:3], o.stance_feet)) for o in result.observations]
    lengths = [np.hypot(*(o.stance_feet[0, :2] - o.stance_feet[1, :2])) for o in result.observations]
    assert max(conds) < 1e3, max(conds)
    assert min(lengths) > 0.1  # the diagonal support never degenerates


# ---------------------------------------------------------------- the one compiled TIP kernel (governors/tip_fast.py)


@pytest.mark.parametrize("seed", range(20))
def test_compiled_kernel_equals_the_reference_on_random_inputs(seed: int) -> None:
    """Every entry point of tip_fast against governors/tip.py, 1e-12, friction per foot included."""
    rng = np.random.default_rng(900 + seed)
    x_p, x_r, feet = random_problem(rng)
    p_com = x_p[0:3]
    mu_1, mu_2 = rng.uniform(0.05, 1.0, 2)
    a = K_GAINS @ (x_r - x_p)
    M, J_a, d_a = np.empty((6, 3)), np.empty((10, 3)), np.empty(10)
    assert tip_fast.acceleration_rows(p_com, feet, MASS_KG, mu_1, mu_2, U_MIN_N, tip.DEFAULT_FACES, M, J_a, d_a)
    np.testing.assert_allclose(M, tip.force_split(p_com, feet), rtol=0, atol=1e-12)
    J_ref, d_ref = tip.acceleration_rows(p_com, feet, MASS_KG, (mu_1, mu_2), U_MIN_N)
    np.testing.assert_allclose(J_a, J_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(d_a, d_ref, rtol=1e-12, atol=1e-12)
    u = np.empty((2, 3))
    assert tip_fast.grf_from_acceleration(p_com, feet, a, MASS_KG, u)
    np.testing.assert_allclose(u, tip.grf_from_acceleration(p_com, feet, a, MASS_KG), rtol=1e-12, atol=1e-12)
    h = np.empty((1, 10))
    tip_fast.constraint_values_batch(p_com[None], feet[None], a[None], MASS_KG, mu_1, mu_2, U_MIN_N,
                                     tip.DEFAULT_FACES, h)
    np.testing.assert_allclose(h[0], J_ref @ a + d_ref, rtol=1e-12, atol=1e-11)
    C, c = tip.friction_rows((mu_1, mu_2), U_MIN_N)  # the values are the pyramid of the forces
    np.testing.assert_allclose(h[0], C @ u.ravel() + c, rtol=1e-12, atol=1e-11)
    length, sx, sy, d1, d2 = tip.support_line(p_com, feet)
    ok, length_c, sx_c, sy_c, d1_c, d2_c = tip_fast.support_line(p_com, feet)
    assert ok
    np.testing.assert_allclose([length_c, sx_c, sy_c, d1_c, d2_c], [length, sx, sy, d1, d2], rtol=1e-12, atol=1e-12)


def test_friction_per_foot_moves_only_that_foots_faces() -> None:
    """A different mu on foot 2 changes rows 5-8 only, by (mu_2 - mu_1) m M_2z on the z column."""
    rng = np.random.default_rng(7)
    x_p, _, feet = random_problem(rng)
    rows = {}
    for mu_2 in (MU_S, 0.5):
        M, J_a, d_a = np.empty((6, 3)), np.empty((10, 3)), np.empty(10)
        assert tip_fast.acceleration_rows(x_p[0:3], feet, MASS_KG, MU_S, mu_2, U_MIN_N, tip.DEFAULT_FACES, M, J_a, d_a)
        rows[mu_2] = (J_a.copy(), d_a.copy(), M.copy())
    (J_same, d_same, M), (J_diff, d_diff, _) = rows[MU_S], rows[0.5]
    changed = np.flatnonzero(np.any(J_same != J_diff, axis=1))
    assert changed.tolist() == [5, 6, 7, 8]
    np.testing.assert_allclose(J_diff[5:9, 2] - J_same[5:9, 2], (0.5 - MU_S) * MASS_KG * M[5, 2], rtol=1e-12)
    np.testing.assert_array_equal(J_diff[5:9, 0:2], J_same[5:9, 0:2])
    # the offsets d = -J g follow the z column: only the same four rows move
    assert np.flatnonzero(d_same != d_diff).tolist() == [5, 6, 7, 8]


def test_the_split_without_the_matrix_equals_the_matrix_split() -> None:
    """split_force_into (harness, MPC) and apply_split_into(split_matrix_into) (ERG, QP) are one split."""
    rng = np.random.default_rng(11)
    for _ in range(50):
        x_p, _, feet = random_problem(rng)
        F = rng.normal(0.0, 30.0, 3)
        ok, length, sx, sy, d1, d2 = tip_fast.support_line(x_p, feet)
        M = tip.force_split(x_p[0:3], feet)
        u = np.empty((2, 3))
        assert tip_fast.grf_from_acceleration(x_p, feet, F / MASS_KG + GRAVITY_MPS2, MASS_KG, u)
        np.testing.assert_allclose(u.ravel(), M @ F, rtol=1e-12, atol=1e-11)


def test_no_literal_gravity_in_the_enforcers_or_the_bench() -> None:
    """Gravity comes from plant.params.GRAVITY_MPS2 (through governors.tip.GRAVITY_Z_MPS2)."""

    root = REPO_ROOT
    offenders = [f"{path.relative_to(root)}:{n}" for package in ("governors", "bench")
                 for path in (root / package).rglob("*.py")
                 for n, line in enumerate(path.read_text().splitlines(), 1) if "9.81" in line]
    assert not offenders, offenders


def test_every_compiled_consumer_takes_the_tip_split_from_tip_fast() -> None:
    """The force split is written once: the lever-rule entries appear in tip_fast.py and nowhere else."""

    root = REPO_ROOT
    pattern = "0.5 * sx * sx"
    holders = sorted(str(p.relative_to(root)) for package in ("governors", "bench")
                     for p in (root / package).rglob("*.py") if pattern in p.read_text())
    assert holders == ["governors/tip_fast.py"], holders

