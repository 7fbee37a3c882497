"""Terrain and disturbances at plant level: slopes, friction patches, pushes and payloads (docs/plant.md 2c).

Each physics test checks a derivable figure: the static balance on a slope, Coulomb sliding down it, the
friction limit inside and outside a patch, the impulse of a push, the weight of a payload. The compiled
kernels are held to the NumPy reference on slopes and patches as on level ground.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant import HROM, GroundParams, HuskyParams, InputError, ground_fast, integrate_fast, params_fast
from plant import ground as gm
from plant import state as S
from plant.params import MAX_FRICTION_PATCHES, FrictionPatch
from tests.support.states import random_rotation

G = 9.81
HUSKY = HuskyParams(inertia=[0.03, 0.06, 0.07])
ICE = ({"x_min_m": -0.05, "x_max_m": 0.25, "mu_s": 0.1},)
GROUNDS = {
    "slope": GroundParams(mu_s=0.5, slope_deg=9.0),
    "downhill_patches": GroundParams(mu_s=0.5, slope_deg=-7.0, patches=ICE),
    "level_patches": GroundParams(mu_s=0.5, patches=ICE + ({"x_min_m": -1.0, "x_max_m": -0.15, "mu_s": 0.3,
                                                            "mu_c": 0.2},)),
    "slope_regularised": GroundParams(mu_s=0.5, slope_deg=9.0, model="regularised", patches=ICE),
}


def pair(name: str) -> tuple[HROM, HROM]:
    return HROM(HUSKY, GROUNDS[name], backend="fast"), HROM(HUSKY, GROUNDS[name], backend="reference")


def contact_state(model: HROM, rng) -> np.ndarray:
    """Random state near a stand on the model's ground: feet in contact (sticking or sliding) and in the air."""
    x = model.standing_state(0.48)
    x[S.PHI] = rng.normal(0, 0.15, 4)
    x[S.GAMMA] = rng.normal(0, 0.2, 4)
    x[S.LENGTH] += rng.normal(0, 0.01, 4)
    x[S.QD_LEGS] = rng.normal(0, 0.5, 12)
    tilt = random_rotation(rng)
    U, _, Vt = np.linalg.svd(np.eye(3) + 0.05 * (tilt - tilt.T))
    x[S.ROTATION] = (U @ Vt).ravel()
    x[S.VELOCITY] = rng.normal(0, [0.3, 0.3, 0.1])
    x[S.OMEGA] = rng.normal(0, 0.5, 3)
    x[S.POSITION.start + 2] = 0.48 * rng.uniform(0.95, 1.0)
    x = model.with_contact_at_feet(x)
    x[S.ANCHORS] += rng.normal(0, 6e-4, 8)
    x[S.SLID] = rng.uniform(0, 0.01, 4)
    return x


def close(a, b, tol=1e-12, per_row=False):
    """``|a - b| <= tol max(1, |b|)`` entrywise, or relative to the largest entry of each row (``per_row``:
    a foot's force components share the rounding of its normal force, up to 300 N here)."""
    b = np.asarray(b)
    scale = np.maximum(1.0, np.abs(b))
    if per_row:
        scale = np.maximum(scale, np.abs(b).max(axis=-1, keepdims=True))
    assert np.all(np.abs(a - b) <= tol * scale), np.max(np.abs(a - b) / scale)


# ------------------------------------------------------------------ compiled == reference
@pytest.mark.parametrize("name", sorted(GROUNDS))
def test_fast_matches_reference_on_slopes_and_patches(name):
    f, r = pair(name)
    n_contact = n_sliding = 0
    for seed in range(25):
        rng = np.random.default_rng(seed)
        x = contact_state(r, rng)
        u = rng.normal(0, 5, 12)
        sliding = r.sliding_feet(x)
        np.testing.assert_array_equal(f.sliding_feet(x), sliding)
        close(f.ground_forces(x), r.ground_forces(x), per_row=True)
        close(f.derivative(x, u), r.derivative(x, u))
        close(f.step(x, u, 1e-4), r.step(x, u, 1e-4))
        close(f.step(x, u, 2e-3), r.step(x, u, 2e-3))
        n_contact += int((r.surface_forces(x)[:, 2] > 0).sum())
        n_sliding += int(sliding.sum())
    assert n_contact > 30 and n_sliding > 5  # the states exercise both branches of the law


@pytest.mark.parametrize("name", sorted(GROUNDS))
def test_fast_matches_reference_over_a_trajectory_with_a_push(name):
    f, r = pair(name)
    x = contact_state(r, np.random.default_rng(3))
    for model in (f, r):
        model.set_external_force([3.0, -2.0, 5.0])
    xr, xf = x.copy(), x.copy()
    for _ in range(200):
        xr = r.step(xr, None, 1e-4)
        xf = f.step(xf, None, 1e-4)
    close(xf, xr, 1e-10)


def test_the_surface_kernel_on_level_ground_agrees_with_the_level_one():
    model = HROM(HUSKY, GroundParams(mu_s=0.5))
    x = contact_state(model, np.random.default_rng(11))
    u = np.random.default_rng(12).normal(0, 5, 12)
    level, surface = x.copy(), x.copy()
    work = np.empty((integrate_fast.WORK_ROWS, S.STATE_SIZE))
    for _ in range(300):
        integrate_fast.rk4_step_level_into(level, u, 1e-4, model.body_array, model.ground_array, work, level)
        integrate_fast.rk4_step_surface_into(surface, u, 1e-4, model.body_array, model.ground_array, work, surface)
    close(surface, level, 1e-12)


def test_the_surface_frame_is_a_rotation_with_the_normal_uphill():
    g = GroundParams(slope_deg=12.0)
    F = g.surface_frame
    np.testing.assert_allclose(F @ F.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(F) == pytest.approx(1.0)
    np.testing.assert_allclose(F[2], g.surface_normal)
    # a point on the plane has zero height, and the uphill axis climbs toward +x
    p = np.array([[0.7, 0.3, g.surface_height_m(0.7)]])
    assert gm.to_surface(p, g)[0, 2] == pytest.approx(0.0, abs=1e-15)
    assert F[0, 0] > 0 and F[0, 2] > 0
    np.testing.assert_array_equal(GroundParams().surface_frame, np.eye(3))


# ------------------------------------------------------------------ slope: static balance and sliding
def _stand(ground: GroundParams, seconds: float) -> tuple[HROM, np.ndarray]:
    model = HROM(ground=ground)
    x = model.standing_state(preload=False)  # feet touch with no force: the body settles (a transient)
    return model, model.simulate(x, None, 1e-4, int(round(seconds / 1e-4)))


def test_a_robot_on_a_slope_below_the_friction_limit_stays_put_in_static_balance():
    slope = 10.0
    ground = GroundParams(mu_s=0.25, slope_deg=slope)  # tan(10 deg) = 0.176 < mu_s
    model, traj = _stand(ground, 2.0)
    speed = np.linalg.norm(traj[:, S.VELOCITY], axis=1)
    assert speed[:2000].max() > 1e-3  # there is a transient (the body settles onto its feet)
    assert speed[15000:].max() < 1e-5  # then nothing drifts
    feet = np.array([model.foot_positions(z) for z in traj[10000::2000]])
    assert np.max(np.abs(np.diff(feet, axis=0))) < 1e-6
    assert np.all(traj[-1, S.SLID] < 1e-4)  # at most the settling's first touch moved an anchor
    # static balance in the surface frame: sum u_n = W cos, sum u_1 = W sin (up the slope), sum u_2 = 0
    W, a = model.husky.weight_N, math.radians(slope)
    total = model.surface_forces(traj[-1]).sum(axis=0)
    np.testing.assert_allclose(total, [W * math.sin(a), 0.0, W * math.cos(a)], rtol=1e-6, atol=1e-6)
    # and the world-frame total carries the weight exactly
    np.testing.assert_allclose(model.ground_forces(traj[-1]).sum(axis=0), [0.0, 0.0, W], atol=1e-6)


def test_a_robot_on_a_slope_above_the_friction_limit_slides_down_as_coulomb_plus_viscous():
    slope = 10.0
    ground = GroundParams(mu_s=0.12, slope_deg=slope)  # tan(10 deg) = 0.176 > mu_s
    model, traj = _stand(ground, 2.0)
    a = math.radians(slope)
    t1 = ground.surface_frame[0]
    along = traj[:, S.VELOCITY] @ t1  # velocity up the slope
    t = np.arange(len(traj)) * 1e-4
    # m dv/dt = -m g sin + mu_c m g cos - 4 mu_v v once all four feet slide (a few ms after the start)
    c = 4.0 * ground.mu_v / model.husky.mass
    accel = -G * math.sin(a) + ground.mu_c * G * math.cos(a)
    predicted = accel / c * (1.0 - np.exp(-c * t))
    late = t > 0.5
    assert np.max(np.abs(along[late] - predicted[late])) < 0.02 * abs(predicted[-1])
    assert along[-1] < -0.5 and np.all(traj[-1, S.SLID] > 0.5)
    # it slides along the plane: no speed along the normal, none sideways
    assert np.max(np.abs(traj[late][:, S.VELOCITY] @ ground.surface_normal)) < 1e-4
    assert np.max(np.abs(traj[late][:, S.VELOCITY.start + 1])) < 1e-9


def test_the_preloaded_stand_on_a_slope_is_an_exact_equilibrium():
    model = HROM(ground=GroundParams(mu_s=0.3, slope_deg=8.0))
    x = model.standing_state(preload=True)
    forces = model.surface_forces(x)
    a = math.radians(8.0)
    np.testing.assert_allclose(forces[:, 0] / forces[:, 2], math.tan(a), rtol=1e-12)
    np.testing.assert_allclose(model.derivative(x)[S.VELOCITY], 0.0, atol=1e-12)


def test_feet_stand_on_the_tilted_plane():
    ground = GroundParams(slope_deg=-11.0)
    model = HROM(ground=ground)
    feet = model.foot_positions(model.standing_state(0.45))
    np.testing.assert_allclose(feet[:, 2], ground.surface_height_m(feet[:, 0]), atol=1e-15)
    np.testing.assert_allclose(model.anchors(model.standing_state(0.45)), gm.anchors_at(feet, ground))


# ------------------------------------------------------------------ friction patches
def test_the_friction_limit_is_the_patchs_inside_the_strip_and_not_outside():
    ground = GroundParams(mu_s=0.6, patches=[{"x_min_m": 0.0, "x_max_m": 0.5, "mu_s": 0.1}])
    u_n = 20.0
    pos = np.array([[-1e-9, 0.0, -u_n / ground.k_gz], [0.0, 0.0, -u_n / ground.k_gz],
                    [0.4999, 0.0, -u_n / ground.k_gz], [0.5, 0.0, -u_n / ground.k_gz]])
    vel = np.zeros((4, 3))
    pulled = pos[:, :2] - np.array([1e-3, 0.0])  # anchors 1 mm behind every foot: the pads pull back hard
    forces, sliding = gm.contact_forces_and_sliding(pos, vel, ground, pulled)
    limits = np.array([0.6, 0.1, 0.1, 0.6]) * u_n
    np.testing.assert_allclose(-forces[:, 0], limits, rtol=1e-12)  # capped at mu_s u_n of the ground under each
    np.testing.assert_array_equal(sliding, [False, False, False, False])  # at the cap, not yet dragged
    # the compiled kernel reads the same strip
    model = HROM(ground=ground)
    f = np.empty((4, 3))
    s = np.empty(4)
    ground_fast.contact_forces_into(pos, vel, pulled.ravel().copy(), model.ground_array, f, s)
    np.testing.assert_allclose(f, forces, rtol=1e-12)


def test_a_robot_standing_across_a_patch_boundary_slides_only_on_the_strip():
    # front feet (x = +0.2) on a strip of mu_s = 0.05, hind feet (x = -0.2) on mu_s = 0.6
    ground = GroundParams(mu_s=0.6, patches=[{"x_min_m": 0.1, "x_max_m": 10.0, "mu_s": 0.05}])
    model = HROM(ground=ground)
    x = model.standing_state(preload=True)
    W = model.husky.weight_N
    model.set_external_force([0.15 * W, 0.0, 0.0])  # well within the hind feet's grip, beyond the front feet's
    traj = model.simulate(x, None, 1e-4, 8000)
    slid = traj[-1, S.SLID]
    # the body is held by the hind pads, so the front feet slide only as far as the body gives (the hind pads'
    # elastic range, 0.1 mm); they were dragged, the hind feet never moved
    assert slid[0] > 1e-5 and slid[1] > 1e-5
    np.testing.assert_array_equal(slid[2:], 0.0)
    sliding = np.array([model.sliding_feet(z) for z in traj])
    assert sliding[:, :2].any() and not sliding[:, 2:].any()  # at the strip's limit, never at the ground's
    forces = model.ground_forces(traj[-1])
    ratio = np.abs(forces[:, 0]) / forces[:, 2]
    assert np.all(ratio[:2] <= 0.05 * (1 + 1e-9))  # at rest the front feet hold at most the strip's limit
    # and the hind feet carry the rest of the push, inside their own limit
    np.testing.assert_allclose(forces[:, 0].sum(), -0.15 * W, rtol=1e-4)  # at rest after 0.8 s
    assert np.all((ratio[2:] > 0.1) & (ratio[2:] < 0.6))


def test_the_same_push_slides_a_robot_on_the_strip_and_not_off_it():
    strip = {"x_min_m": 2.0, "x_max_m": 4.0, "mu_s": 0.08}
    W = HuskyParams().weight_N
    push = [0.15 * W, 0.0, 0.0]  # between mu_strip W and mu_ground W (the step push and its moment unload
    # the hind feet to a friction ratio of 0.37 for a moment, measured: the ground has mu_s = 0.5)
    result = {}
    for where, offset in (("off", 0.0), ("on", 3.0)):
        # the patch moved under the robot instead of the robot onto the patch (the plane is level)
        patch = {**strip, "x_min_m": strip["x_min_m"] - offset, "x_max_m": strip["x_max_m"] - offset}
        model = HROM(ground=GroundParams(mu_s=0.5, patches=[patch]))
        model.set_external_force(push)
        traj = model.simulate(model.standing_state(preload=True), None, 1e-4, 4000)
        result[where] = (traj[-1, S.POSITION.start], traj[-1, S.SLID])
    # off the strip no anchor moves (the body only leans on its pads and springs, about a millimetre)
    assert np.all(result["off"][1] == 0.0) and abs(result["off"][0]) < 5e-3
    # on it: (0.15 - mu_c) g = 0.77 m/s^2 less the viscous term, about 5 cm in 0.4 s
    assert result["on"][0] > 0.03 and np.all(result["on"][1] > 0.03)


def test_patch_validation_names_the_field():
    with pytest.raises(InputError, match="x_max_m"):
        FrictionPatch(1.0, 0.5, 0.1)
    with pytest.raises(InputError, match="mu_c"):
        FrictionPatch(0.0, 1.0, 0.1, mu_c=0.2)
    with pytest.raises(InputError, match=r"patches\[0\]"):
        GroundParams(patches=[{"x_min_m": 0.0, "x_max_m": 1.0}])
    with pytest.raises(InputError, match=r"patches\[1\]\.mu_s"):
        GroundParams(patches=[{"x_min_m": 0.0, "x_max_m": 1.0, "mu_s": 0.1},
                              {"x_min_m": 2.0, "x_max_m": 3.0, "mu_s": -0.1}])
    with pytest.raises(InputError, match="overlap"):
        GroundParams(patches=[{"x_min_m": 0.0, "x_max_m": 1.0, "mu_s": 0.1},
                              {"x_min_m": 0.5, "x_max_m": 3.0, "mu_s": 0.1}])
    with pytest.raises(InputError, match=f"at most {MAX_FRICTION_PATCHES}"):
        GroundParams(patches=[{"x_min_m": k, "x_max_m": k + 0.5, "mu_s": 0.1} for k in range(MAX_FRICTION_PATCHES + 1)])
    with pytest.raises(InputError, match="slope_deg"):
        GroundParams(slope_deg=60.0)
    patch = GroundParams(patches=[{"x_min_m": 0.0, "x_max_m": math.inf, "mu_s": 0.1}]).patches[0]
    assert patch.mu_c == pytest.approx(0.09) and patch.contains(1e9) and not patch.contains(-1e-12)


# ------------------------------------------------------------------ pushes and payloads
def _flight_state(model: HROM) -> np.ndarray:
    x = model.standing_state(0.5)
    x[S.POSITION.start + 2] = 2.0  # feet 1.5 m above the ground: free flight
    x[S.VELOCITY] = [0.3, -0.1, 0.2]
    x[S.OMEGA] = [0.5, 0.2, -0.3]
    return x


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_a_push_changes_the_momentum_by_force_times_duration_in_free_flight(backend):
    model = HROM(backend=backend)
    m = model.husky.mass
    force = np.array([40.0, -25.0, 10.0])
    dt, n = 1e-4, 1000 if backend == "fast" else 50
    x0 = _flight_state(model)
    model.set_external_force(force)
    pushed = model.simulate(x0, None, dt, n)[-1]
    np.testing.assert_array_equal(model.external_force_N, force)
    model.set_external_force(None)
    free = model.simulate(x0, None, dt, n)[-1]
    impulse = m * (pushed[S.VELOCITY] - free[S.VELOCITY])
    np.testing.assert_allclose(impulse, force * n * dt, rtol=1e-9)  # the issue asks 1 %; RK4 is exact here
    # through the centre of mass: no change of the spin
    np.testing.assert_allclose(pushed[S.OMEGA], free[S.OMEGA], atol=1e-12)


def test_a_push_in_contact_enters_the_force_balance_exactly():
    model = HROM(ground=GroundParams(slope_deg=5.0))
    x = model.standing_state(preload=True)
    force = np.array([7.0, 3.0, -2.0])
    model.set_external_force(force)
    xdot = model.derivative(x)
    m = model.husky.mass
    expected = (model.ground_forces(x).sum(axis=0) + force) / m + np.array([0.0, 0.0, -G])
    np.testing.assert_allclose(xdot[S.VELOCITY], expected, atol=1e-12)


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_a_payload_changes_the_mass_and_scales_the_inertia(backend):
    model = HROM(backend=backend)
    nominal = model.husky
    x0 = model.standing_state(preload=True)  # preloaded for the nominal weight
    model.set_body_mass(nominal.mass + 1.5)
    assert model.husky.mass == nominal.mass + 1.5
    np.testing.assert_allclose(model.husky.inertia, nominal.inertia * (nominal.mass + 1.5) / nominal.mass)
    assert model.nominal_husky is nominal
    if backend == "fast":
        assert model.body_array[params_fast.B_MASS] == nominal.mass + 1.5
        np.testing.assert_allclose(model.body_array[params_fast.BODY.slice("inertia_kgm2")], model.husky.inertia)
    # a standing robot settles until the ground carries the new weight
    n = 20000 if backend == "fast" else 40
    traj = model.simulate(x0, None, 1e-4, n)
    if backend == "fast":
        np.testing.assert_allclose(model.ground_forces(traj[-1])[:, 2].sum(), (nominal.mass + 1.5) * G, rtol=1e-6)
    # at t = 0 the ground carries the nominal weight: the payload's weight accelerates the body down at 1.5 / 5.8 g
    assert model.derivative(x0)[S.VELOCITY.start + 2] == pytest.approx(-G * 1.5 / (nominal.mass + 1.5), rel=1e-12)
    assert traj[-1, S.POSITION.start + 2] < x0[S.POSITION.start + 2]
    # in free flight a push gives the heavier body less speed
    model.set_external_force([10.0, 0.0, 0.0])
    x = _flight_state(model)
    dv = model.simulate(x, None, 1e-4, 10)[-1][S.VELOCITY.start] - x[S.VELOCITY.start]
    assert dv == pytest.approx(10.0 * 1e-3 / (nominal.mass + 1.5), rel=1e-9)


def test_disturbance_inputs_are_checked():
    model = HROM()
    with pytest.raises(InputError, match="force_N"):
        model.set_external_force([1.0, float("nan"), 0.0])
    with pytest.raises(InputError, match="mass_kg"):
        model.set_body_mass(-1.0)
