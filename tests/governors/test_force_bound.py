"""The force-bound row class (docs/tip.md "The force bound"): ``F_max - n_leg . u >= 0`` per stance foot, after its
``u_n - u_min``; the readable rows (:mod:`governors.tip`) and their compiled twin (:mod:`governors.tip_fast`) held
equal, each row the plant quantity it names, and every enforcer on it (docs/erg.md, docs/qp_mpc.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from governors import erg, erg_fast, make, tip, tip_fast
from governors.base import Observation
from governors.mpc import available_solvers as mpc_solvers
from governors.qp import available_solvers as qp_solvers

MASS_KG = 4.3
K_GAINS = np.hstack((np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])))
FEET = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
HIPS = np.array([[0.22, -0.11, 0.48], [-0.19, 0.1, 0.5]])
SLOPE = np.array([-math.sin(0.1), 0.0, math.cos(0.1)])


def _geometry(rng):
    x_p = np.array([0.0, 0.0, 0.5, 0.2, 0.0, 0.0]) + rng.normal(0.0, [0.03, 0.03, 0.02, 0.3, 0.3, 0.2])
    feet = FEET + rng.normal(0.0, 0.02, (2, 3))
    hips = HIPS + rng.normal(0.0, 0.03, (2, 3))
    return x_p, feet, hips


@pytest.mark.parametrize("normal", [None, SLOPE], ids=["level", "slope"])
@pytest.mark.parametrize("n_faces", [4, 8, 16])
def test_compiled_bound_rows_equal_the_reference(normal, n_faces):
    rng = np.random.default_rng(n_faces)
    faces = tip.pyramid_faces(n_faces)
    frame = tip.surface_frame(normal)
    rows = tip.n_rows(faces, 1)
    for _ in range(20):
        x_p, feet, hips = _geometry(rng)
        f_max = float(rng.uniform(5.0, 40.0))
        J_ref, d_ref = tip.constraint_rows(x_p, feet, K_GAINS, MASS_KG, 0.3, 1.0, faces, normal, hips, f_max)
        assert J_ref.shape == (rows, 6)
        M, J_a, d_a = np.empty((6, 3)), np.empty((rows, 3)), np.empty(rows)
        J_r, d_r = np.empty((rows, 6)), np.empty(rows)
        assert tip_fast.constraint_rows_bound(x_p, feet, hips, K_GAINS, MASS_KG, 0.3, 0.3, 1.0, f_max, faces, M, J_a,
                                              d_a, J_r, d_r, frame)
        np.testing.assert_allclose(J_r, J_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(d_r, d_ref, rtol=0, atol=1e-12)
        a = rng.normal(0.0, 2.0, 3)
        J_ar, d_ar = tip.acceleration_rows(x_p[0:3], feet, MASS_KG, 0.3, 1.0, faces, normal, hips, f_max)
        h = np.empty((1, rows))
        tip_fast.constraint_values_rows_bound(x_p[None, 0:3], feet[None], hips[None], a[None], MASS_KG,
                                              np.array([0.3]), 1.0, f_max, faces, frame, h)
        np.testing.assert_allclose(h[0], J_ar @ a + d_ar, rtol=0, atol=1e-12)


def test_each_bound_row_is_f_max_minus_the_axial_tip_force():
    rng = np.random.default_rng(3)
    for normal in (None, SLOPE):
        for _ in range(30):
            x_p, feet, hips = _geometry(rng)
            x_w = x_p + rng.normal(0.0, 0.05, 6)
            h = tip.constraint_values(x_p, x_w, feet, K_GAINS, MASS_KG, 0.3, 1.0, tip.DEFAULT_FACES, normal, hips,
                                      25.0)
            u = tip.grf(x_p, x_w, feet, K_GAINS, MASS_KG)
            axes = (hips - feet) / np.linalg.norm(hips - feet, axis=1, keepdims=True)
            rows = tip.row_class_slices(tip.DEFAULT_FACES, 1)["force_bound"]
            np.testing.assert_allclose(h[rows], 25.0 - np.sum(axes * u, axis=1), rtol=0, atol=1e-9)


def test_on_a_vertical_leg_the_bound_is_u_z_at_most_f_max():
    hips = FEET + np.array([0.0, 0.0, 0.5])
    a = np.array([0.3, -0.2, 1.0])
    h = tip.acceleration_rows(np.array([0.0, 0.0, 0.5]), FEET, MASS_KG, 0.3, 1.0, hips=hips, force_max_N=20.0)
    u = tip.grf_from_acceleration(np.array([0.0, 0.0, 0.5]), FEET, a, MASS_KG)
    values = h[0] @ a + h[1]
    np.testing.assert_allclose(values[[5, 11]], 20.0 - u[:, 2], atol=1e-12)


def test_the_bound_leaves_the_papers_rows_bit_for_bit_and_in_place():
    rng = np.random.default_rng(5)
    for _ in range(10):
        x_p, feet, hips = _geometry(rng)
        J0, d0 = tip.constraint_rows(x_p, feet, K_GAINS, MASS_KG, 0.3, 1.0)
        J1, d1 = tip.constraint_rows(x_p, feet, K_GAINS, MASS_KG, 0.3, 1.0, hips=hips, force_max_N=30.0)
        paper = np.r_[0:5, 6:11]
        np.testing.assert_array_equal(J1[paper], J0)
        np.testing.assert_array_equal(d1[paper], d0)
    classes = tip.row_class_slices(tip.DEFAULT_FACES, 1)
    assert classes["friction"].tolist() == [0, 1, 2, 3, 6, 7, 8, 9]
    assert classes["unilateral"].tolist() == [4, 10] and classes["force_bound"].tolist() == [5, 11]
    assert tip.row_class_slices()["force_bound"].size == 0 and tip.n_rows() == 10 and tip.n_rows(n_bound=1) == 12


def test_the_compiled_rows_without_the_bound_are_todays():
    rng = np.random.default_rng(9)
    x_p, feet, hips = _geometry(rng)
    out = []
    for bound in (False, True):
        M, J_a, d_a, J_r, d_r = np.empty((6, 3)), np.empty((10, 3)), np.empty(10), np.empty((10, 6)), np.empty(10)
        if bound:
            assert tip_fast.constraint_rows_bound(x_p, feet, hips, K_GAINS, MASS_KG, 0.3, 0.3, 1.0, math.inf,
                                                  tip.DEFAULT_FACES, M, J_a, d_a, J_r, d_r, np.eye(3))
        else:
            assert tip_fast.constraint_rows(x_p, feet, K_GAINS, MASS_KG, 0.3, 0.3, 1.0, tip.DEFAULT_FACES, M, J_a,
                                            d_a, J_r, d_r)
        out.append((J_r.copy(), d_r.copy()))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])


def test_the_least_axial_force_and_the_conflict():
    up = np.array([0.0, 0.0, 1.0])
    assert tip.smallest_axial_force(0.3, 2.0, up) == pytest.approx(2.0)
    tilted = np.array([math.sin(0.3), 0.0, math.cos(0.3)])  # leaning: the friction leaves a smaller axial force
    assert tip.smallest_axial_force(0.3, 2.0, tilted) == pytest.approx(2.0 * (math.cos(0.3) - 0.3 * math.sin(0.3)))
    assert tip.smallest_axial_force(0.3, 2.0, np.array([1.0, 0.0, 0.0])) == -math.inf
    vertical = FEET + np.array([0.0, 0.0, 0.5])
    assert tip.bound_conflict(FEET, vertical, 0.3, 2.0, 1.5)
    assert not tip.bound_conflict(FEET, vertical, 0.3, 2.0, 2.5)
    assert not tip.bound_conflict(FEET, vertical, 0.3, 2.0, math.inf)


# ------------------------------------------------------------------------------------------------ the enforcers


def _obs(x_r, f_max=math.inf, u_min=1.0, x_p=None, hips=HIPS):
    x_p = np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0]) if x_p is None else x_p
    return Observation(0.0, x_p, np.asarray(x_r, dtype=float), np.zeros(6), (0, 3), FEET, K_GAINS, MASS_KG, 0.3,
                       u_min, 1e-3, np.array([0.25, 0.5]), ((0, 3), (1, 2)), np.stack([FEET, FEET]),
                       stance_hips=hips, force_max_N=f_max)


def _enforcers() -> list[str]:
    names = ["erg", "erg_recover", "erg:reference", "erg_recover:reference"]
    names += [f"qp:{s}" for s in qp_solvers() if ":" not in s]
    names += [f"mpc:{s}" for s in mpc_solvers()]
    return names


def _make(name: str):
    kind, _, solver = name.partition(":")
    if kind.startswith("erg"):
        return make(kind, fast=solver != "reference")
    return make(name)


@pytest.mark.parametrize("name", _enforcers())
def test_an_empty_row_set_is_a_named_fallback_never_a_crash(name):
    """F_max below u_min on vertical legs: no force keeps both the unilateral and the bound row."""
    enforcer = _make(name)
    obs = _obs(np.array([0.0, 0.0, 0.55, 0.0, 0.0, 0.0]), f_max=0.5, u_min=1.0, hips=FEET + [0.0, 0.0, 0.5])
    enforcer.reset(obs)
    for _ in range(3):
        cmd = enforcer.command(obs)
        assert cmd.status.startswith("infeasible_rows") and cmd.fallback
        assert np.isfinite(cmd.a).all()


@pytest.mark.parametrize("name", _enforcers())
def test_a_command_claimed_feasible_keeps_every_enabled_row(name):
    """A target that asks the legs for more than F_max: the command each enforcer does not flag keeps the bound, the
    pyramid and u_min (plain ``erg`` claims nothing: Algorithm 1 alone may step over the boundary, docs/erg.md)."""
    enforcer = _make(name)
    x_r = np.array([0.05, 0.0, 0.7, 0.0, 0.0, 0.0])
    obs = _obs(x_r, f_max=24.0)
    enforcer.reset(obs)
    J_a, d_a = tip.acceleration_rows(obs.x_p[0:3], FEET, MASS_KG, 0.3, 1.0, hips=HIPS, force_max_N=24.0)
    assert (J_a @ (K_GAINS @ (x_r - obs.x_p)) + d_a).min() < -1.0  # the target violates the bound
    for _ in range(200):
        cmd = enforcer.command(obs)
        if name.split(":")[0] == "erg" or cmd.fallback:
            continue
        assert cmd.status != "model_infeasible"
        assert (J_a @ cmd.a + d_a).min() >= -1e-6, cmd.status


@pytest.mark.parametrize("fast", [True, False])
def test_erg_compiled_equals_reference_with_the_bound(fast):
    rng = np.random.default_rng(21)
    ref = erg.ErgRecoverEnforcer(fast=False)
    other = erg.ErgRecoverEnforcer(fast=fast)
    first = _obs(np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0]), f_max=26.0)
    ref.reset(first)
    other.reset(first)
    for _ in range(60):
        x_p, feet, hips = _geometry(rng)
        obs = _obs(x_p + rng.normal(0.0, 0.1, 6), f_max=26.0, x_p=x_p, hips=hips)
        a, b = ref.command(obs), other.command(obs)
        assert a.status == b.status
        np.testing.assert_allclose(a.x_w, b.x_w, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.a, b.a, rtol=0, atol=1e-8)
        np.testing.assert_allclose(ref.last_h_w, other.last_h_w, rtol=0, atol=1e-8)
        assert ref.last_h_w.shape == (12,)


def test_recovery_interior_point_under_the_bound():
    """The interior point's vertical load is capped by the bound (docs/erg.md): strictly inside every row when the
    unilateral and bound rows leave an open interval, None when they do not (an uneven split on vertical legs)."""
    vertical = FEET + np.array([0.0, 0.0, 0.5])
    p = np.array([0.0, 0.0, 0.5])
    for f_max in (12.0, 30.0):  # 12 N < the static share (21 N): the load is lowered into the interval
        a_c = erg.interior_acceleration(p, FEET, MASS_KG, 1.0, vertical, f_max)
        J_a, d_a = tip.acceleration_rows(p, FEET, MASS_KG, 0.3, 1.0, hips=vertical, force_max_N=f_max)
        assert (J_a @ a_c + d_a).min() > 0.0
    near_foot_2 = np.array([-0.18, 0.09, 0.5])  # 5 % of the load on foot 1: it needs u_min, foot 2 carries 19 u_min
    assert erg.interior_acceleration(near_foot_2, FEET, MASS_KG, 1.0, vertical, 10.0) is None
    work = erg_fast.new_work(100.0, 100.0, 200.0, True)
    assert work.shape == erg_fast.WORK_SHAPE


def test_recovery_under_conflicting_demand_reports_model_infeasible_not_a_wrong_point():
    """Rows that are each satisfiable but not together (the uneven split above): ``erg_recover`` cannot restore
    feasibility and says so (``model_infeasible``), holding a point it does not claim feasible."""
    vertical = FEET + np.array([0.0, 0.0, 0.5])
    x_p = np.array([-0.18, 0.09, 0.5, 0.0, 0.0, 0.0])
    for fast in (True, False):
        enforcer = erg.ErgRecoverEnforcer(fast=fast)
        obs = _obs(x_p + [0.0, 0.0, 0.2, 0.0, 0.0, 0.0], f_max=10.0, x_p=x_p, hips=vertical)
        enforcer.reset(obs)
        statuses = {enforcer.command(obs).status for _ in range(5)}
        assert statuses == {"model_infeasible"}
        assert enforcer.last_h_w.min() < 0.0


@pytest.mark.parametrize("name", [n for n in _enforcers() if not n.startswith("erg:")])
def test_on_a_slope_the_bound_rows_are_kept_too(name):
    """The bound rows in the surface frame (the QP's rotated problem, gi_numba's rotated split, the MPC's stages)."""
    import dataclasses

    enforcer = _make(name)
    x_r = np.array([0.05, 0.0, 0.7, 0.0, 0.0, 0.0])
    obs = dataclasses.replace(_obs(x_r, f_max=24.0), surface_normal=SLOPE, mu_s=0.4)
    enforcer.reset(obs)
    J_a, d_a = tip.acceleration_rows(obs.x_p[0:3], FEET, MASS_KG, 0.4, 1.0, tip.DEFAULT_FACES, SLOPE, HIPS, 24.0)
    for _ in range(50):
        cmd = enforcer.command(obs)
        if name == "erg" or cmd.fallback:
            continue
        assert (J_a @ cmd.a + d_a).min() >= -1e-6, cmd.status


@pytest.mark.parametrize("bad", [{"force_max_N": "x"}, {"force_max_N": -5.0}, {"force_max_N": math.nan},
                                 {"force_max_N": None}, {"stance_hips": np.zeros(3)}, {"stance_hips": None},
                                 {"stance_hips": np.full((2, 3), np.nan)}], ids=str)
@pytest.mark.parametrize("name", ["erg", "erg_recover", "erg:reference", "qp:gi_numba", "qp:osqp", "mpc:gi_numba"])
def test_a_bad_bound_in_a_command_is_a_flagged_fallback(name, bad):
    """``command`` never raises: a hostile bound or hips after a run with the bound gives a flagged fallback."""
    import dataclasses

    enforcer = _make(name)
    obs = _obs(np.array([0.0, 0.0, 0.5, 0.0, 0.0, 0.0]), f_max=30.0)
    enforcer.reset(obs)
    enforcer.command(obs)
    cmd = enforcer.command(dataclasses.replace(obs, **bad))
    assert cmd.fallback and np.isfinite(cmd.a).all()
    assert cmd.status.startswith(("invalid_input", "infeasible_rows")), cmd.status


def test_reset_refuses_a_bad_bound_naming_the_field():
    import dataclasses

    from plant.exceptions import InputError

    for name in ("erg", "qp:osqp", "mpc:gi_numba"):
        for bad, field in (({"force_max_N": -1.0}, "force_max_N"), ({"stance_hips": np.zeros(3)}, "stance_hips")):
            with pytest.raises(InputError, match=field):
                _make(name).reset(dataclasses.replace(_obs(np.zeros(6), f_max=30.0), **bad))
