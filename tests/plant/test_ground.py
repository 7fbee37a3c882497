"""Ground model: the force formula point by point, settling under the weight, sideways sliding, stick stability."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant import HROM, GroundParams, HuskyParams
from plant import ground as gm
from plant import state as S
from plant.dynamics import min_stable_v_eps

GROUND = GroundParams(mu_s=0.5, model="regularised")
"""The regularised law's formula is checked point by point here; the stick-slip law in test_stick_slip.py."""


def one_foot(z, zd, vx=0.0, vy=0.0, ground=GROUND):
    return gm.contact_forces(np.array([[0.3, 0.1, z]]), np.array([[vx, vy, zd]]), ground)[0]


@pytest.mark.parametrize("z, zd", [(-1e-3, 0.0), (-2e-3, 0.05), (-5e-4, -0.02), (0.0, -0.1)])
def test_normal_force_is_spring_damper(z, zd):
    g = GROUND
    assert one_foot(z, zd)[2] == pytest.approx(-g.k_gz * z - g.k_dz * zd, rel=1e-14)


def test_no_force_above_ground_and_no_adhesion():
    assert np.all(one_foot(1e-6, -5.0, vx=1.0) == 0.0)
    # below the surface but moving up fast: the spring-damper would pull; it is clipped at zero
    g = GROUND
    z, zd = -1e-3, 1.0
    assert -g.k_gz * z - g.k_dz * zd < 0
    f = one_foot(z, zd, vx=0.2)
    assert f[2] == 0.0
    assert f[0] == pytest.approx(-g.mu_v * 0.2, rel=1e-14)  # only the viscous term is left


def test_friction_formula_point_by_point():
    g = GROUND
    for vx, vy in [(1e-4, -3e-4), (0.01, 0.002), (-0.5, 0.3), (2.0, -2.0)]:
        z, zd = -2e-3, -0.01
        f = one_foot(z, zd, vx, vy)
        u_z = -g.k_gz * z - g.k_dz * zd
        for k, v in enumerate((vx, vy)):
            s = g.mu_c - (g.mu_c - g.mu_s) * math.exp(-((v / g.v_s) ** 2))
            assert f[k] == pytest.approx(-s * u_z * math.tanh(v / g.v_eps) - g.mu_v * v, rel=1e-13)


def test_stribeck_curve_shape():
    g = GROUND
    assert gm.stribeck_coefficient(0.0, g) == pytest.approx(g.mu_s, rel=1e-15)
    assert gm.stribeck_coefficient(100 * g.v_s, g) == pytest.approx(g.mu_c, rel=1e-12)
    speeds = np.linspace(0, 5 * g.v_s, 50)
    s = gm.stribeck_coefficient(speeds, g)
    assert np.all(np.diff(s) < 0)  # falls monotonically from mu_s to mu_c
    assert np.all((s <= g.mu_s) & (s >= g.mu_c))
    np.testing.assert_allclose(gm.stribeck_coefficient(-speeds, g), s)  # even in the slip speed


def test_friction_opposes_slip_and_saturates_at_coulomb_plus_viscous():
    g = GROUND
    u_z = g.k_gz * 2e-3
    for v in (-1.0, -0.5, 0.5, 1.0):
        f = one_foot(-2e-3, 0.0, vx=v)[0]
        assert np.sign(f) == -np.sign(v)
        assert abs(f) == pytest.approx(g.mu_c * u_z + g.mu_v * abs(v), rel=1e-9)


def test_dropped_body_settles_at_static_penetration_with_forces_summing_to_weight():
    model = HROM()
    x = model.standing_state()
    x[S.POSITION.start + 2] += 0.02  # released 2 cm above touching
    traj = model.simulate(x, None, 1e-4, 15000)  # 1.5 s
    x_end = traj[-1]
    weight = model.husky.weight_N
    depth = weight / (4 * model.ground.k_gz)
    feet = model.foot_positions(x_end)
    np.testing.assert_allclose(feet[:, 2], -depth, rtol=1e-6)
    forces = model.ground_forces(x_end)
    assert forces[:, 2].sum() == pytest.approx(weight, rel=1e-9)
    np.testing.assert_allclose(forces[:, 2], weight / 4, rtol=1e-6)
    assert np.abs(forces[:, :2]).max() < 1e-9
    assert abs(x_end[S.VELOCITY.start + 2]) < 1e-9


def test_preloaded_standing_state_is_an_equilibrium():
    model = HROM()
    x = model.standing_state(0.45, preload=True)
    assert model.ground_forces(x)[:, 2].sum() == pytest.approx(model.husky.weight_N, rel=1e-12)
    np.testing.assert_allclose(model.derivative(x)[S.VELOCITY.start:], 0.0, atol=1e-12)


@pytest.mark.parametrize("axis", [0, 1])
def test_sideways_push_decelerates_as_coulomb_plus_viscous_predicts(axis):
    # all four feet slide with the body at v >> v_s, v_eps: m dv/dt = -mu_c W - 4 mu_v v.
    # mu_c h < half the foot spacing (0.135 x 0.5 m < 0.1 m), so the body does not tip over.
    ground = GroundParams(model="regularised", mu_s=0.15)
    model = HROM(ground=ground)
    m, W = model.husky.mass, model.husky.weight_N
    v0 = 0.4
    x = model.standing_state(preload=True)
    x[S.VELOCITY.start + axis] = v0
    dt, T = 1e-4, 0.15
    traj = model.simulate(x, None, dt, int(T / dt))
    c = 4 * ground.mu_v / m
    a = ground.mu_c * W / m
    t = np.arange(len(traj)) * dt
    predicted = (v0 + a / c) * np.exp(-c * t) - a / c
    speed = traj[:, S.VELOCITY.start + axis]
    # normal loads shift between front/hind (or left/right) feet as the body tilts, but their
    # sum stays ~W, so the total Coulomb force is ~mu_c W while every foot slides
    assert np.max(np.abs(speed - predicted)) < 0.01 * v0
    assert speed[-1] < speed[0] - 0.9 * a * T


def test_stick_phase_is_stable_above_the_bound_and_creeps_spuriously_below_it():
    # derivation in docs/plant.md; below the bound RK4 amplifies the stick mode and it settles
    # on a spurious steady slip of order v_eps / 4 instead of rest
    husky = HuskyParams()
    mu_s = 0.6
    x0 = HROM(husky).standing_state(preload=True)
    bound = min_stable_v_eps(x0, husky, mu_s, husky.weight_N, 1e-4)
    slips = []
    for v_eps in (0.7 * bound, 1.1 * bound):
        model = HROM(husky, GroundParams(model="regularised", mu_s=mu_s, v_eps=v_eps))
        x = x0.copy()
        x[S.VELOCITY.start + 1] = 1e-6
        traj = model.simulate(x, None, 1e-4, 300)
        slips.append(np.abs(model.foot_velocities(traj[-1])[:, :2]).max())
    assert slips[0] > 1e-4
    assert slips[1] < 1e-6


def test_default_v_eps_is_above_the_one_foot_bound_with_margin():
    husky, ground = HuskyParams(), GroundParams(model="regularised")
    x = HROM(husky, ground).standing_state()
    assert ground.v_eps > 1.3 * min_stable_v_eps(x, husky, 0.6, husky.weight_N, 1e-4)


def test_creep_speed_estimate_and_exact_steady_slip():
    g = GroundParams(model="regularised", mu_s=0.4)
    u_z = 10.0
    F = 0.5 * g.mu_c * u_z
    assert gm.creep_speed_mps(F, u_z, g) == pytest.approx(g.v_eps * math.atanh(0.5))
    assert gm.creep_speed_mps(5.0, u_z, g) == math.inf
    v = gm.steady_slip_speed_mps(F, u_z, g)
    resist = gm.stribeck_coefficient(v, g) * u_z * math.tanh(v / g.v_eps) + g.mu_v * v
    assert resist == pytest.approx(F, rel=1e-12)
    assert 0.8 < v / gm.creep_speed_mps(F, u_z, g) < 1.0  # viscous term lowers it a little
    # above the Coulomb limit the foot slides at (F - mu_c u_z) / mu_v
    F_big = g.mu_c * u_z + 2.0
    assert gm.steady_slip_speed_mps(F_big, u_z, g) == pytest.approx(2.0 / g.mu_v, rel=1e-3)


def test_foot_under_steady_tangential_load_creeps_at_the_steady_slip_speed():
    # one foot straight under the CoM carries the weight; a constant push on the body
    model = HROM(ground=GroundParams(model="regularised", mu_s=0.6))
    husky, W = model.husky, model.husky.weight_N
    depth = W / model.ground.k_gz
    feet = np.vstack([[0.0, 0.0, -0.5 - depth], husky.hip_offsets[1:] + [0.0, 0.0, -0.45]])
    q, _ = model.leg_ik(feet)
    x = model.standing_state()
    x[S.Q_LEGS] = q
    from plant import dynamics as dyn

    push = 0.3 * model.ground.mu_c * W
    # a constant horizontal push on the body, plus the torque that cancels the friction's moment
    # about the CoM, so the body translates and the foot holds the push by creeping
    lever = feet[0]

    def f(z):
        u_g = dyn.ground_forces(z, husky, model.ground)
        xd = dyn.derivative_with_forces(z, np.zeros(12), u_g, husky)
        xd[S.VELOCITY.start] += push / husky.mass
        xd[S.OMEGA] += np.cross(lever, [push, 0.0, 0.0]) / husky.inertia
        return xd

    from plant.integrate import rk4

    for _ in range(400):  # 40 ms: the stick mode (~1e4 1/s) has settled, the body has not tipped
        x = rk4(f, x, 1e-4)
    slip = model.foot_velocities(x)[0, 0]
    expected = gm.steady_slip_speed_mps(push, model.ground_forces(x)[0, 2], model.ground)
    assert slip == pytest.approx(expected, rel=0.02)


def test_ground_is_passive_energy_never_increases():
    # legs locked (u_L = 0, qd = 0): E = kinetic + gravity + ground springs can only be dissipated
    from plant import dynamics as dyn

    model = HROM(ground=GroundParams(model="regularised", mu_s=0.4))
    husky, k = model.husky, model.ground.k_gz
    x = model.standing_state()
    x[S.POSITION.start + 2] += 0.05
    x[S.VELOCITY] = [0.3, -0.2, 0.0]
    x[S.OMEGA] = [0.5, -0.4, 1.0]
    traj = model.simulate(x, None, 1e-4, 6000)

    def energy(z):
        kinetic = 0.5 * husky.mass * z[S.VELOCITY] @ z[S.VELOCITY] + dyn.rotational_kinetic_energy(z, husky)
        depth = np.minimum(model.foot_positions(z)[:, 2], 0.0)
        return kinetic + husky.weight_N * z[S.POSITION.start + 2] + 0.5 * k * depth @ depth

    E = np.array([energy(z) for z in traj])
    assert np.max(np.diff(E)) < 1e-9 * E[0]
    assert E[-1] < E[0] - 0.5 * husky.mass * 0.13  # lost at least the initial horizontal kinetic energy
