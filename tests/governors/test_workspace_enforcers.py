"""The workspace row class wired into the enforcers (docs/tip.md "The workspace rows", docs/erg.md, docs/qp_mpc.md):
the rows' block after the force rows, the observation's inputs checked, the compiled ERG with extra rows equal to
its reference path, and every enforcer that claims a command keeping the rows it was given."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from governors import erg, make, tip, validate
from governors.base import Observation
from governors.mpc import available_solvers as mpc_solvers
from governors.qp import available_solvers as qp_solvers
from plant.exceptions import InputError

MASS_KG = 4.3
K_GAINS = np.hstack((np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])))
FEET = np.array([[0.2, -0.1, 0.0], [-0.2, 0.1, 0.0]])
HIPS = np.array([[0.22, -0.11, 0.48], [-0.19, 0.1, 0.5]])
RANGES = np.array([[0.17, 0.65], [-0.15, 0.10], [-0.38, 0.41]])


def tight_ranges(feet, hips, margin=(0.004, 0.01, 0.01)):
    """Joint ranges just around the stance legs' current joints (so that the workspace rows bind)."""
    q = tip.stance_joints(feet, hips, np.eye(3))
    return np.array([[q[:, k].min() - margin[k], q[:, k].max() + margin[k]] for k in range(3)])


def _observation(rng, tight=False, **changes):
    x_p = np.array([0.0, 0.0, 0.49, 0.3, 0.0, 0.0]) + rng.normal(0.0, [0.01, 0.01, 0.01, 0.2, 0.1, 0.05])
    offset = rng.normal(0.0, 0.01, 3)
    hips = HIPS + offset
    feet = FEET + rng.normal(0.0, 0.01, (2, 3))
    x_r = x_p + rng.normal(0.0, [0.05, 0.05, 0.03, 0.3, 0.3, 0.1])
    base = dict(time_s=0.0, x_p=x_p, x_r=x_r, x_r_rate=np.zeros(6), stance_pair=(0, 3),
                stance_feet=feet, K=K_GAINS, mass=MASS_KG, mu_s=0.6, u_min=1.0,
                dt=1e-4, schedule_times_s=np.array([0.1]), schedule_pairs=((0, 3),),
                schedule_feet=FEET[None].copy(), stance_hips=hips, body_rotation=np.eye(3),
                joint_ranges=tight_ranges(feet, hips) if tight else RANGES,
                workspace_preview_s=tip.DEFAULT_WORKSPACE_PREVIEW_S)
    base.update(changes)
    return Observation(**base)


def test_the_workspace_block_follows_both_feets_force_rows():
    classes = tip.row_class_slices(tip.DEFAULT_FACES, 1, True)
    assert tip.n_rows(tip.DEFAULT_FACES, 1, True) == 12 + 12
    np.testing.assert_array_equal(classes["workspace"], np.arange(12, 24))
    assert tip.row_class_slices(tip.DEFAULT_FACES)["workspace"].size == 0
    assert tip.MAX_ROWS == 2 * (16 + 1 + 1) + 12
    assert tip.ROW_CLASSES[-1] == "workspace"


def test_the_observation_default_is_off_and_the_classes_follow():
    obs = _observation(np.random.default_rng(0), workspace_preview_s=math.nan)
    assert obs.n_workspace_rows == 0 and obs.row_classes == ("friction", "unilateral")
    assert not validate.check_workspace(obs)
    on = _observation(np.random.default_rng(0))
    assert on.n_workspace_rows == 12 and on.row_classes == ("friction", "unilateral", "workspace")
    assert validate.check_workspace(on)


@pytest.mark.parametrize("field, value", [("workspace_preview_s", -0.1), ("workspace_preview_s", math.inf),
                                          ("workspace_preview_s", "0.1"), ("body_rotation", np.eye(2)),
                                          ("stance_hips", np.full((2, 3), np.nan)),
                                          ("joint_ranges", RANGES[::-1, ::-1].copy())])
def test_bad_workspace_inputs_are_refused_by_name(field, value):
    obs = _observation(np.random.default_rng(1), **{field: value})
    with pytest.raises(InputError, match=field):
        validate.check_workspace(obs)
    assert field in validate.workspace_problem(obs)


def test_the_reference_rows_are_the_acceleration_rows_through_the_pd():
    obs = _observation(np.random.default_rng(2))
    J_r, d_r = tip.workspace_reference_rows(obs.x_p, obs.stance_feet, obs.stance_hips, obs.body_rotation, K_GAINS,
                                            MASS_KG, RANGES)
    J_a, d_a = tip.workspace_rows(obs.x_p[3:6], obs.stance_feet, obs.stance_hips, obs.body_rotation, MASS_KG, RANGES)
    np.testing.assert_allclose(J_r @ obs.x_r + d_r, J_a @ (K_GAINS @ (obs.x_r - obs.x_p)) + d_a, atol=1e-9)
    W, w = tip.force_workspace_rows(J_a, d_a, MASS_KG)
    u = tip.grf_from_acceleration(obs.x_p[0:3], obs.stance_feet, np.array([0.3, -0.2, 1.0]), MASS_KG).ravel()
    a = (u[0:3] + u[3:6]) / MASS_KG + np.array([0.0, 0.0, tip.GRAVITY_Z_MPS2])
    np.testing.assert_allclose(W @ u + w, J_a @ a + d_a, atol=1e-9)


@pytest.mark.parametrize("name", ["erg", "erg_recover"])
def test_the_compiled_erg_with_workspace_rows_equals_its_reference(name):
    rng = np.random.default_rng(3)
    fast, ref = make(name), make(name, fast=False)
    first = _observation(rng)
    fast.reset(first)
    ref.reset(first)
    for step in range(60):
        obs = _observation(rng, x_r=first.x_r + rng.normal(0.0, 0.05, 6))
        c_fast, c_ref = fast.command(obs), ref.command(obs)
        assert c_fast.status == c_ref.status, step
        np.testing.assert_allclose(c_fast.a, c_ref.a, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(fast.last_h_w, ref.last_h_w, rtol=1e-9, atol=1e-7)
        assert fast.last_h_w.shape == (22,)


def _rows_at(obs, a):
    """Every enabled row of ``obs`` at the acceleration ``a``: the force rows, then the workspace block [N]."""
    J_a, d_a = tip.acceleration_rows(obs.x_p[0:3], obs.stance_feet, obs.mass, obs.mu_s, obs.u_min)
    W_a, w_a = tip.workspace_rows(obs.x_p[3:6], obs.stance_feet, obs.stance_hips, obs.body_rotation, obs.mass,
                                  obs.joint_ranges, obs.workspace_preview_s)
    return np.concatenate((J_a @ a + d_a, W_a @ a + w_a))


def _solver_enforcers() -> list:
    names: list = [("qp", s) for s in qp_solvers()]
    fast_mpc = ("gi_numba", "osqp")
    names += [("mpc", s) if s in fast_mpc else pytest.param("mpc", s, marks=pytest.mark.slow) for s in mpc_solvers()]
    return names


@pytest.mark.parametrize("kind, solver", _solver_enforcers())
def test_every_solver_that_claims_a_command_keeps_the_workspace_rows(kind, solver):
    """Joint ranges just around the current joints (the rows bind): every command the QP or MPC claims keeps every
    row; the same enforcer without the class violates them (the test can fail)."""
    rng = np.random.default_rng(4)
    on, off = make(kind, solver=solver), make(kind, solver=solver)
    obs = _observation(rng, tight=True)
    on.reset(obs)
    off.reset(dataclasses.replace(obs, workspace_preview_s=math.nan))
    claimed, worst_off = 0, 0.0
    for _ in range(20):
        obs = _observation(rng, tight=True)
        cmd = on.command(obs)
        blind = off.command(dataclasses.replace(obs, workspace_preview_s=math.nan))
        worst_off = min(worst_off, _rows_at(obs, blind.a).min())
        if cmd.fallback:
            assert cmd.status.split(";")[0] not in ("solved", "ok")
            continue
        claimed += 1
        assert _rows_at(obs, cmd.a).min() >= -1e-5, cmd.status
    assert claimed > 0 and worst_off < -1.0


@pytest.mark.parametrize("name", ["erg", "erg_recover"])
def test_erg_recover_claims_only_applied_references_that_keep_the_rows(name):
    """``erg_recover`` reports ``ok``/``recovered`` only with every row (workspace too) kept at ``x_w``, else
    ``model_infeasible`` (its interior point is the TIP's vertical load, which tight ranges may exclude); the plain
    ERG claims nothing per step, so only its rows' values are checked against the reference rows."""
    rng = np.random.default_rng(5)
    enf = make(name)
    enf.reset(_observation(rng, tight=True))
    statuses = set()
    for _ in range(40):
        obs = _observation(rng, tight=True)
        cmd = enf.command(obs)
        statuses.add(cmd.status)
        J, d = erg.stacked_rows(obs, np.asarray(obs.x_p), obs.K)
        h = J @ cmd.x_w + d
        np.testing.assert_allclose(enf.last_h_w, h, rtol=1e-9, atol=1e-6)
        if name == "erg_recover" and cmd.status in ("ok", "recovered"):
            assert h.min() >= -1e-6
    if name == "erg_recover":
        assert statuses & {"ok", "recovered"}


@pytest.mark.parametrize("name", ["erg", "erg_recover", "qp:gi_numba", "qp:osqp", "mpc:gi_numba"])
def test_a_bad_workspace_input_mid_run_is_a_named_fallback(name):
    rng = np.random.default_rng(6)
    enf = make(name)
    enf.reset(_observation(rng))
    for field, value in (("body_rotation", np.full((3, 3), np.nan)), ("joint_ranges", [[1, 0]] * 3),
                         ("workspace_preview_s", -1.0), ("stance_hips", np.zeros((3, 3)))):
        cmd = enf.command(_observation(rng, **{field: value}))
        assert cmd.fallback and field in cmd.status, (field, cmd.status)
        assert np.isfinite(cmd.a).all()


def test_the_compiled_logged_values_and_stage_rows_equal_the_reference():
    from governors import tip_fast
    from governors.mpc import stages

    rng = np.random.default_rng(7)
    obs = [_observation(rng) for _ in range(6)]
    v = np.array([o.x_p[3:6] for o in obs])
    feet = np.array([o.stance_feet for o in obs])
    hips = np.array([o.stance_hips for o in obs])
    rot = np.array([o.body_rotation for o in obs])
    a = rng.normal(0.0, 2.0, (6, 3))
    h = np.full((6, 20), np.nan)
    tip_fast.workspace_values_batch(v, feet, hips, rot, a, MASS_KG, RANGES, 0.1, np.empty((12, 3)), np.empty(12), h, 8)
    for n in range(6):
        J, d = tip.workspace_rows(v[n], feet[n], hips[n], rot[n], MASS_KG, RANGES, 0.1)
        np.testing.assert_allclose(h[n, 8:], J @ a[n] + d, rtol=0, atol=1e-9)
    assert np.isnan(h[:, :8]).all()
    p_com = obs[0].x_p[0:3] + np.outer(0.01 * np.arange(5), v[0])
    stage_feet = np.repeat(feet[:1], 5, axis=0)
    J_ref, d_ref = stages.stage_workspace_rows_reference(p_com, stage_feet, hips[0], v[0], rot[0], MASS_KG, RANGES, 0.1)
    J, d = np.full((5, 22, 3), np.nan), np.full((5, 22), np.nan)
    stages.stage_workspace_rows_fast(p_com, stage_feet, hips[0], v[0], rot[0], MASS_KG, RANGES, 0.1, 10, J, d,
                                     np.empty((2, 3)))
    np.testing.assert_allclose(J[:, 10:], J_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d[:, 10:], d_ref, rtol=0, atol=1e-9)
    assert np.isnan(J[:, :10]).all()


def test_the_compiled_input_check_agrees_with_the_named_one():
    rng = np.random.default_rng(8)
    good = _observation(rng)
    assert validate.workspace_problem(good) == validate.workspace_problem_full(good) == ""
    for field, value in (("body_rotation", np.full((3, 3), np.inf)), ("joint_ranges", np.full((3, 2), np.nan)),
                         ("stance_hips", np.full((2, 3), np.nan)), ("workspace_preview_s", 0.0)):
        bad = dataclasses.replace(good, **{field: value})
        assert field in validate.workspace_problem(bad) and field in validate.workspace_problem_full(bad)
