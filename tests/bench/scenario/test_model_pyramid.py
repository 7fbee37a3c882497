"""The ``[model] pyramid`` option: the TIP rows' friction pyramid around the cone (``outer``, faces at mu_s) or
inside it (``inner``, faces at mu_s / sqrt(2)); the enforcers and the model columns use it, the plant does not."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bench
from bench.scenario import load_scenario
from governors import tip
from plant.exceptions import ScenarioError


def test_pyramid_key_is_validated_and_sets_the_face_coefficient():
    sc = load_scenario("paper")
    assert sc.pyramid == "outer" and sc.model_mu == sc.ground.mu_s
    inner = sc.with_overrides({"model.pyramid": "inner"})
    assert inner.model_mu == pytest.approx(sc.ground.mu_s / math.sqrt(2.0))
    for bad in ("middle", 1, True):
        with pytest.raises(ScenarioError, match="model.pyramid"):
            sc.with_overrides({"model.pyramid": bad})


def test_the_inner_pyramid_lies_inside_the_cone_and_the_outer_one_around_it():
    """Per stance foot, the four faces at c: |u_x|, |u_y| <= c u_z. At c = mu / sqrt(2) every admissible force is
    inside the cone |u_t| <= mu u_z; at c = mu every force of the cone is admissible (and some outside it)."""
    mu, u_z = 0.5, 10.0
    angles = np.linspace(0.0, 2.0 * math.pi, 721)
    for c, inside in ((mu / math.sqrt(2.0), True), (mu, False)):
        # the pyramid's boundary along each direction: the largest t with max(|t cos|, |t sin|) = c u_z
        reach = c * u_z / np.maximum(np.abs(np.cos(angles)), np.abs(np.sin(angles)))
        if inside:
            assert reach.max() <= mu * u_z * (1 + 1e-12)
            assert reach.max() == pytest.approx(mu * u_z)  # it touches the cone along the diagonals
        else:
            assert reach.min() == pytest.approx(mu * u_z) and reach.max() == pytest.approx(math.sqrt(2.0) * mu * u_z)


def test_the_inner_pyramid_reaches_the_enforcers_and_the_model_rows_not_the_plant():
    result = bench.run("short", "erg", record_observations=True, **{"model.pyramid": "inner", "run.n_steps": 1})
    sc = result.scenario
    assert {obs.mu_s for obs in result.observations} == {sc.model_mu}
    log = result.log
    walk = log[log["stance_pair"] >= 0]
    p = walk[["p_x", "p_y", "p_z"]].to_numpy()
    feet = np.stack([o.stance_feet for o in result.observations])
    a = walk[["a_x", "a_y", "a_z"]].to_numpy()
    rows = [tip.acceleration_rows(p[n], feet[n], sc.husky.mass, sc.model_mu, sc.u_min_N) for n in range(len(p))]
    h_w = np.stack([J @ a[n] + d for n, (J, d) in enumerate(rows)])  # the readable reference, not the harness's kernel
    assert np.abs(h_w - walk[[f"h_w_{k}" for k in range(10)]].to_numpy()).max() < 1e-9
    # the actual violation is against the plant's mu_s (the inner rows' would be larger)
    u = np.where((walk["stance_pair"] == 0).to_numpy()[:, None], walk[["grf_FR_x", "grf_FR_y", "grf_FR_z"]].to_numpy(),
                 walk[["grf_FL_x", "grf_FL_y", "grf_FL_z"]].to_numpy())
    expected = np.maximum(0.0, np.maximum(np.maximum(np.abs(u[:, 0]), np.abs(u[:, 1])) - sc.ground.mu_s * u[:, 2],
                                          sc.u_min_N - u[:, 2]))
    assert np.abs(expected - walk["violation_1_N"].to_numpy()).max() < 1e-12
