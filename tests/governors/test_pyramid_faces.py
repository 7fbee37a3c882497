"""Friction pyramids of 4, 8 and 16 faces per foot, outer or inner (governors.tip.pyramid_faces): the sets
are nested as the geometry says, every row function takes them, the defaults are the paper's rows, and
every enforcer keeps the rows of the pyramid it is given."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import bench
import governors
from bench.timing.replay import synthetic_observations
from governors import tip, tip_fast
from plant.exceptions import InputError, ScenarioError, UnknownNameError

MU_S = 0.3
COUNTS = tip.PYRAMID_FACE_COUNTS


def _admitted(u: np.ndarray, n: int, kind: str, mu_s: float = MU_S) -> np.ndarray:
    """Which forces ``u`` (m, 3) one foot's pyramid admits (faces only)."""
    faces = tip.pyramid_faces(n, kind)
    mu = tip.face_coefficient(mu_s, n, kind)
    return np.all(mu * u[:, 2:3] - (u[:, 0:1] * faces[:, 0] + u[:, 1:2] * faces[:, 1]) >= 0.0, axis=1)


def test_the_four_faces_are_the_papers_rows_outer_and_inner() -> None:
    for kind in tip.PYRAMID_KINDS:
        np.testing.assert_array_equal(tip.pyramid_faces(4, kind), [[1, 0], [-1, 0], [0, 1], [0, -1]])
    np.testing.assert_array_equal(tip.foot_pyramid(MU_S),
                                  [[-1, 0, MU_S], [1, 0, MU_S], [0, -1, MU_S], [0, 1, MU_S], [0, 0, 1]])
    assert tip.face_coefficient(MU_S) == MU_S
    assert tip.face_coefficient(MU_S, 4, "inner") == MU_S / math.sqrt(2.0)  # as [model] pyramid = "inner" computes it
    assert tip.DEFAULT_FACES is not None and not tip.DEFAULT_FACES.flags.writeable
    assert tip.n_rows() == tip.N_ROWS == 10 and tip.n_rows(tip.pyramid_faces(16), 1, True) == tip.MAX_ROWS == 48


@pytest.mark.parametrize("n", COUNTS)
@pytest.mark.parametrize("kind", tip.PYRAMID_KINDS)
def test_faces_are_unit_normals_evenly_spaced_touching_or_inscribed_in_the_cone(n, kind) -> None:
    faces = tip.pyramid_faces(n, kind)
    assert faces.shape == (n, 2)
    np.testing.assert_allclose(np.hypot(faces[:, 0], faces[:, 1]), 1.0, rtol=0, atol=1e-15)
    angles = np.sort(np.mod(np.arctan2(faces[:, 1], faces[:, 0]), 2 * np.pi))
    np.testing.assert_allclose(np.diff(angles), 2 * np.pi / n, atol=1e-12)
    # a force on the cone's surface in a face's normal direction: on that face (outer), or outside it (inner),
    # and the polygon's corners on the cone (inner)
    mu = tip.face_coefficient(MU_S, n, kind)
    if kind == "outer":
        assert mu == MU_S
    else:
        assert mu == pytest.approx(MU_S * math.cos(math.pi / n), rel=1e-15)
        theta = np.arctan2(faces[0, 1], faces[0, 0]) + np.pi / n  # a corner
        corner = np.array([[MU_S * np.cos(theta), MU_S * np.sin(theta), 1.0]])
        h = mu - (corner[0, 0] * faces[:, 0] + corner[0, 1] * faces[:, 1])
        assert h.min() == pytest.approx(0.0, abs=1e-15)


def test_the_pyramids_are_nested_outer_tighter_with_more_faces_inner_looser_inner_inside_outer() -> None:
    rng = np.random.default_rng(3)
    radius = rng.uniform(0.0, 1.6 * MU_S, 40000)
    angle = rng.uniform(0.0, 2 * np.pi, radius.size)
    u = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.ones_like(radius)])
    cone = radius <= MU_S
    outer = {n: _admitted(u, n, "outer") for n in COUNTS}
    inner = {n: _admitted(u, n, "inner") for n in COUNTS}
    for small, large in zip(COUNTS, COUNTS[1:]):
        assert not np.any(outer[large] & ~outer[small])  # more outer faces: never a looser set
        assert np.count_nonzero(outer[large]) < np.count_nonzero(outer[small])  # ... a strictly tighter one here
        assert not np.any(inner[small] & ~inner[large])  # more inner faces: never a tighter set
    for n in COUNTS:
        assert not np.any(inner[n] & ~cone) and not np.any(cone & ~outer[n])  # inner inside the cone inside outer


def test_bad_pyramids_are_refused() -> None:
    with pytest.raises(InputError, match="pyramid_faces"):
        tip.pyramid_faces(6)
    with pytest.raises(InputError, match="pyramid_faces"):
        tip.pyramid_faces(True)
    with pytest.raises(UnknownNameError, match="pyramid"):
        tip.face_coefficient(MU_S, 8, "middle")


@pytest.mark.parametrize("n, kind", [(8, "outer"), (16, "inner"), (16, "outer")])
def test_the_compiled_rows_equal_the_reference_for_every_pyramid(n, kind) -> None:
    faces = tip.pyramid_faces(n, kind)
    mu = tip.face_coefficient(MU_S, n, kind)
    K = np.hstack((np.diag([0.0, 15.0, 20.0]), np.diag([5.0, 5.0, 0.0])))
    x_p = np.array([0.01, -0.02, 0.5, 0.2, 0.05, -0.1])
    feet = np.array([[0.21, -0.1, 0.0], [-0.19, 0.11, 0.0]])
    rows = tip.n_rows(faces)
    M, J_a, d_a, J_r, d_r = np.empty((6, 3)), np.empty((rows, 3)), np.empty(rows), np.empty((rows, 6)), np.empty(rows)
    assert tip_fast.constraint_rows(x_p, feet, K, 4.3, mu, mu, 1.0, faces, M, J_a, d_a, J_r, d_r)
    J_ref, d_ref = tip.constraint_rows(x_p, feet, K, 4.3, mu, 1.0, faces)
    np.testing.assert_allclose(J_r, J_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d_r, d_ref, rtol=0, atol=1e-12)
    a = np.array([[0.3, -0.4, 1.0]])
    h = np.empty((1, rows))
    tip_fast.constraint_values_batch(x_p[None, 0:3], feet[None], a, 4.3, mu, mu, 1.0, faces, h)
    J_a_ref, d_a_ref = tip.acceleration_rows(x_p[0:3], feet, 4.3, mu, 1.0, faces)
    np.testing.assert_allclose(h[0], J_a_ref @ a[0] + d_a_ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("label", ["erg_recover", "qp:gi_numba", "qp", "qp:daqp_direct", "qp:quadprog_direct",
                                   "mpc:gi_numba"])
@pytest.mark.parametrize("n, kind", [(8, "inner"), (16, "outer")])
def test_every_enforcer_keeps_the_rows_of_the_pyramid_it_is_given(label, n, kind) -> None:
    """The commanded TIP forces satisfy every face of the given pyramid (to the solver's tolerance) on a
    sequence where the rows bind; the enforcers that keep their rows exactly never miss by more than 1e-4 N."""
    name, _, solver = label.partition(":")
    if name not in governors.available() or (solver and solver not in governors.solvers(name)):
        pytest.skip(f"{label} not available here")
    faces = tip.pyramid_faces(n, kind)
    mu = tip.face_coefficient(0.05, n, kind)
    obs = [dataclasses.replace(o, friction_faces=faces, mu_s=mu) for o in synthetic_observations(250, mu_s=0.05)]
    enforcer = governors.make(label)
    enforcer.reset(obs[0])
    worst = np.inf
    for o in obs:
        cmd = enforcer.command(o)
        assert not cmd.fallback, cmd.status
        u = np.asarray(cmd.grf)
        h = mu * u[:, 2:3] - (u[:, 0:1] * faces[:, 0] + u[:, 1:2] * faces[:, 1])
        worst = min(worst, float(h.min()))
    assert worst >= -1e-4, worst


def test_a_bad_face_table_is_a_flagged_fallback_never_a_crash() -> None:
    good = synthetic_observations(3, mu_s=0.3)
    for bad in (np.zeros((0, 2)), np.ones((17, 2)), np.ones((4, 3)), np.array([[np.nan, 0.0]] * 4)):
        obs = dataclasses.replace(good[1], friction_faces=bad)
        for label in ("erg", "erg_recover", "qp", "qp:gi_numba", "mpc:gi_numba"):
            enforcer = governors.make(label)
            enforcer.reset(good[0])
            cmd = enforcer.command(obs)
            assert cmd.fallback and "friction_faces" in cmd.status, (label, cmd.status)
            assert np.isfinite(cmd.a).all()


def test_the_scenario_chooses_the_pyramid_and_the_log_keeps_its_minima() -> None:
    sc = bench.load_scenario("short")
    assert sc.pyramid_faces == 4
    np.testing.assert_array_equal(sc.friction_faces, tip.DEFAULT_FACES)
    eight = sc.with_overrides({"model.pyramid_faces": 8, "model.pyramid": "inner"})
    np.testing.assert_array_equal(eight.friction_faces, tip.pyramid_faces(8, "inner"))
    assert eight.model_mu == tip.face_coefficient(sc.ground.mu_s, 8, "inner")
    for bad in (6, "8", True):
        with pytest.raises(ScenarioError, match="model.pyramid_faces"):
            sc.with_overrides({"model.pyramid_faces": bad})
    result = bench.run("short", "erg_recover", record_observations=True,
                       **{"model.pyramid_faces": 16, "run.n_steps": 1})
    assert all(obs.friction_faces.shape == (16, 2) for obs in result.observations)
    walking = result.log["stance_pair"] >= 0
    assert result.log.loc[walking, "h_w_min"].notna().all() and result.log.loc[walking, "h_r_0"].isna().all()
    assert result.log.loc[walking, "h_w_min"].min() >= -1e-6  # erg_recover keeps the 16-face rows
