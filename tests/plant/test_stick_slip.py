"""The stick-slip friction law (docs/plant.md 2b): sticking below the static limit, sliding above it.

A one-foot rig (a point mass on the ground law, integrated exactly as the plant integrates it: the
contact update at the start of each RK4 step, anchors held over the step) checks the law under
controlled tangential loads; the HROM checks it on the whole robot (rest, a sliding push, restart).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant import HROM, GroundParams
from plant import ground as gm
from plant import state as S

G = 9.81
MASS_KG = 0.1  # the foot's effective mass the default d_t is critical for


class OneFootRig:
    """A point mass of ``MASS_KG`` on the ground under gravity and a horizontal load ``load(t)`` [N].

    State ``[p(3), v(3), work]``; ``work`` integrates the friction force's power ``u_xy . v_xy``
    (the work friction does on the foot) with the same RK4 stages as the motion.
    """

    def __init__(self, ground: GroundParams, load, dt: float = 1e-4):
        self.ground, self.load, self.dt = ground, load, dt
        self.y = np.zeros(7)
        self.y[2] = -MASS_KG * G / ground.k_gz  # static penetration under the weight
        self.anchor = self.y[:2].copy().reshape(1, 2)
        self.slid = np.zeros(1)
        self.t = 0.0

    def forces(self, y):
        return gm.contact_forces_and_sliding(y[None, 0:3], y[None, 3:6], self.ground, self.anchor)

    def rate(self, y, t):
        u, _ = self.forces(y)
        f = u[0] + np.array([self.load(t), 0.0, -MASS_KG * G])
        return np.concatenate([y[3:6], f / MASS_KG, [u[0, 0] * y[3] + u[0, 1] * y[4]]])

    def step(self):
        y, t, h = self.y, self.t, self.dt
        self.anchor, self.slid = gm.update_contact_state(y[None, 0:3], y[None, 3:6], self.anchor, self.slid,
                                                         self.ground, h)
        k1 = self.rate(y, t)
        k2 = self.rate(y + 0.5 * h * k1, t + 0.5 * h)
        k3 = self.rate(y + 0.5 * h * k2, t + 0.5 * h)
        k4 = self.rate(y + h * k3, t + h)
        self.y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.t += h

    def run(self, seconds: float):
        rows = []
        for _ in range(int(round(seconds / self.dt))):
            self.step()
            u, sliding = self.forces(self.y)
            rows.append((self.t, *self.y, *u[0], bool(sliding[0])))
        return np.array(rows)  # t, p(3), v(3), work, u(3), sliding


def limit_N(ground: GroundParams) -> float:
    return ground.mu_s * MASS_KG * G


STICK_SLIP = GroundParams(mu_s=0.3)


def applied(load_N: float, rise_s: float = 0.05):
    """A constant load reached by a smooth (cosine) rise over ``rise_s``: a step would overshoot the
    pad's force by up to 13.5 % (critically damped step response) and break a foot loaded to 0.9 loose."""
    return lambda t: load_N * (0.5 - 0.5 * math.cos(math.pi * t / rise_s)) if t < rise_s else load_N


@pytest.mark.parametrize("fraction", [0.5, 0.9])
def test_a_foot_below_the_static_limit_does_not_drift(fraction):
    rig = OneFootRig(STICK_SLIP, applied(fraction * limit_N(STICK_SLIP)))
    rows = rig.run(1.5)
    after = rows[rows[:, 0] > 0.5]  # after the elastic transient
    assert np.max(np.abs(after[:, 4])) < 1e-5  # speed [m/s]
    assert abs(after[-1, 1] - after[0, 1]) < 1e-5 * 1.0  # drift over 1 s below 1e-5 m/s
    assert not rows[:, 11].any()
    # the same rig under the regularised law creeps: the check above can fail
    creep = OneFootRig(GroundParams(mu_s=0.3, model="regularised"), applied(fraction * limit_N(STICK_SLIP))).run(0.6)
    assert abs(creep[-1, 4]) > 1e-3


def test_above_the_limit_the_foot_slides_with_the_stribeck_kinetic_force():
    ground = STICK_SLIP
    rig = OneFootRig(ground, lambda t: 1.1 * limit_N(ground))
    rows = rig.run(0.3)
    sliding = rows[:, 11].astype(bool)
    assert sliding[-1] and sliding.mean() > 0.9
    v, u_x, u_z = rows[sliding, 4], rows[sliding, 8], rows[sliding, 10]
    terminal = (1.1 * limit_N(ground) - ground.mu_c * MASS_KG * G) / ground.mu_v  # kinetic + viscous balance
    assert np.all(v > 0.0) and rows[-1, 4] == pytest.approx(terminal, rel=0.1)  # it accelerates to it
    kinetic = gm.stribeck_coefficient(v, ground) * u_z + ground.mu_v * v
    np.testing.assert_allclose(-u_x, kinetic, rtol=1e-12)
    # at speeds >> v_s the force ratio (viscous part aside) is mu_c
    fast = v > 20 * ground.v_s
    np.testing.assert_allclose((-u_x[fast] - ground.mu_v * v[fast]) / u_z[fast], ground.mu_c, rtol=1e-6)
    # the anchor was dragged along: the odometer follows the foot
    assert rig.slid[0] == pytest.approx(rows[-1, 1] - rows[0, 1], rel=0.02)


def test_a_ramped_load_starts_sliding_at_the_static_limit():
    ground = STICK_SLIP
    rate_N_per_s = 1.0 * limit_N(ground)  # quasi-static (the pad's time constant is ~1 ms): the limit at t = 1 s
    rig = OneFootRig(ground, lambda t: rate_N_per_s * t)
    rows = rig.run(1.1)
    first = int(np.argmax(rows[:, 11] > 0))
    assert rows[first, 11]
    u_z = rows[first, 10]
    load = rate_N_per_s * rows[first, 0]
    assert load == pytest.approx(ground.mu_s * u_z, rel=0.01)
    assert np.all(np.abs(rows[:first, 4]) < 1e-4)  # it stuck until then


def test_the_anchor_is_the_contact_point_at_touchdown_and_forgets_it_in_the_air():
    ground = STICK_SLIP
    rig = OneFootRig(ground, lambda t: 0.0)
    rig.y[:6] = [0.0, 0.0, 0.004, 0.3, -0.2, -0.5]  # in the air, falling and moving sideways
    rig.anchor[:] = [[5.0, 5.0]]  # a stale anchor from an earlier contact
    t_hit = None
    for _ in range(200):
        before = rig.y.copy()
        rig.step()
        if rig.y[2] <= 0.0 and t_hit is None:
            t_hit = rig.t
            # ballistic crossing point of z = 0 from the state that started the step
            z, zd = before[2], before[5]
            tau = (zd + math.sqrt(zd * zd + 2 * G * z)) / G
            crossing = before[0:2] + before[3:5] * tau
            np.testing.assert_allclose(rig.anchor[0], crossing, atol=2e-6)  # linear prediction over one step
            break
    assert t_hit is not None
    # lift the foot: the anchor follows it (forgotten)
    rig.y[2], rig.y[5] = 0.01, 0.1
    rig.step()
    np.testing.assert_allclose(rig.anchor[0], rig.y[0:2] - rig.y[3:5] * rig.dt, atol=1e-9)


def test_friction_does_no_positive_work_beyond_the_stored_elastic_energy():
    """A closed load cycle past the limit both ways: friction only dissipates (and returns what its spring stored)."""
    ground = STICK_SLIP
    amplitude = 1.3 * limit_N(ground)
    period = 0.2
    rig = OneFootRig(ground, lambda t: amplitude * math.sin(2 * math.pi * t / period))
    rows = rig.run(3 * period)
    assert rows[:, 11].any()  # it did slide
    u_z = rows[-1, 10]
    deflection = gm.elastic_deflection(rig.y[None, 0:3], rig.anchor, np.array([u_z]), ground)[0]
    stored_end_J = 0.5 * ground.k_t * float(deflection @ deflection)
    work_J = rows[-1, 7]
    assert work_J <= 0.0 - stored_end_J + 1e-9  # started from zero deflection
    assert work_J < -1e-4  # and it dissipated a real amount
    # the running work never exceeds what the spring could have given back
    max_stored_J = 0.5 * ground.k_t * (ground.mu_s * rows[:, 10].max() / ground.k_t) ** 2
    assert np.max(rows[:, 7]) <= max_stored_J + 1e-9


# ------------------------------------------------------------------ the whole robot
def test_a_standing_robot_stays_put():
    model = HROM(ground=GroundParams(mu_s=0.2))
    x = model.standing_state(preload=True)
    x[S.VELOCITY] = [2e-3, -1e-3, 0.0]  # a nudge far below the friction limit
    traj = model.simulate(x, None, 1e-4, 20000)
    feet = np.array([model.foot_positions(z)[:, :2] for z in traj[10000::1000]])
    assert np.max(np.abs(np.diff(feet, axis=0))) / 0.1 < 1e-5  # no foot drifts after the first second
    assert np.max(np.abs(traj[15000:, S.VELOCITY])) < 1e-5  # the pads' slowest (overdamped) mode has died out
    assert np.all(traj[-1, S.SLID] == 0.0)  # no anchor was ever dragged


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_a_sideways_push_slides_as_coulomb_plus_viscous_then_sticks(backend):
    ground = GroundParams(mu_s=0.15)
    model = HROM(ground=ground, backend=backend)
    m, W = model.husky.mass, model.husky.weight_N
    v0 = 0.3
    x = model.standing_state(preload=True)
    x[S.VELOCITY.start + 1] = v0
    dt = 1e-4
    n = 6000 if backend == "fast" else 400
    traj = model.simulate(x, None, dt, n)
    t = np.arange(len(traj)) * dt
    c, a = 4 * ground.mu_v / m, ground.mu_c * W / m
    predicted = (v0 + a / c) * np.exp(-c * t) - a / c
    speed = traj[:, S.VELOCITY.start + 1]
    t_stop = math.log(1 + v0 * c / a) / c
    sliding = t < 0.8 * t_stop  # well before the predicted stop
    # 1.2 % measured: while the pads take up the first 0.2 mm the feet lag the body (the body rolls), so
    # the viscous part acts on a slower foot than the rigid-foot prediction assumes
    assert np.max(np.abs(speed[sliding] - predicted[sliding])) < 0.015 * v0
    odometer = traj[:, S.SLID]
    assert np.all(odometer[sliding][-1] > 0.0)
    if backend == "fast":
        # then every foot sticks: the body rocks on its stuck feet (a damped roll mode; while it rocks a
        # lightly loaded foot may slip by a micrometre), and once the rocking has decayed no anchor moves
        late = t > t_stop + 0.15
        assert not any(model.sliding_feet(z).any() for z in traj[late][::100])
        np.testing.assert_array_equal(odometer[late][0], odometer[-1])
        dragged = np.linalg.norm((traj[-1, S.ANCHORS] - traj[0, S.ANCHORS]).reshape(4, 2), axis=1)
        np.testing.assert_allclose(odometer[-1], dragged, rtol=1e-3)  # straight-line slides
        assert dragged.min() > 0.02


def test_a_run_restarts_exactly_from_a_saved_state():
    model = HROM(ground=GroundParams(mu_s=0.15))
    x = model.standing_state(preload=True)
    x[S.VELOCITY] = [0.2, 0.1, 0.0]
    u = np.full(12, 0.3)
    straight = model.simulate(x, u, 1e-4, 600)[-1]
    saved = model.simulate(x, u, 1e-4, 300)[-1].copy()
    restarted = model.simulate(saved, u, 1e-4, 300)[-1]
    np.testing.assert_array_equal(restarted, straight)
    assert np.any(straight[S.SLID] > 0.0)  # the contact state mattered


def test_regularised_law_is_unchanged_by_the_contact_state():
    """Under "regularised" the anchors never enter the forces: the paper's 42 entries do not see them."""
    model = HROM(ground=GroundParams(model="regularised"))
    x = model.standing_state(preload=True)
    x[S.VELOCITY] = [0.05, 0.0, 0.0]
    other = x.copy()
    other[S.ANCHORS] += 1.0
    a = model.simulate(x, None, 1e-4, 50)
    b = model.simulate(other, None, 1e-4, 50)
    np.testing.assert_array_equal(a[:, S.RIGID], b[:, S.RIGID])


def test_regularised_closed_loop_reproduces_the_first_milestone():
    """``model = "regularised"`` gives the first milestone's plant: figures of ``short`` at commit d1d0150.

    Measured bit-identical on the project machine (same log hash); held here to 1e-12 so that another
    libm does not fail it.
    """
    import bench

    none = bench.run("short", "none", **{"ground.model": "regularised"}).summary
    assert none["distance_m"] == pytest.approx(0.37858763142432267, rel=1e-12)
    assert none["slip_distance_m"] == pytest.approx(0.0038102616567883916, rel=1e-12)
    assert none["actual_violation_max_N"] == pytest.approx(0.8641755580294306, rel=1e-12)
    qp = bench.run("short", "qp", **{"ground.model": "regularised"}).summary
    assert qp["distance_m"] == pytest.approx(0.37858755871639416, rel=1e-9)  # OSQP's tolerance
    stick = bench.run("short", "none").summary
    assert stick["slip_distance_m"] != pytest.approx(none["slip_distance_m"], rel=1e-3)  # the default law differs


@pytest.mark.parametrize("key, value, allowed", [
    ("model", "coulomb", "stick_slip, regularised"),
    ("k_t", 0.0, "> 0"),
    ("k_t", -5.0, "> 0"),
    ("k_t", float("nan"), "finite"),
    ("d_t", -1.0, ">= 0"),
    ("d_t", float("nan"), "finite"),
])
def test_bad_contact_parameters_are_scenario_errors_naming_the_key(key, value, allowed):
    from bench.scenario import load_scenario
    from plant.exceptions import ScenarioError

    with pytest.raises(ScenarioError, match=rf"ground\.{key}") as err:
        load_scenario("paper").with_overrides({f"ground.{key}": value})
    assert allowed in str(err.value)


def test_every_shipped_scenario_uses_the_stick_slip_law():
    from bench.scenario import list_scenarios, load_scenario

    for name in list_scenarios():
        ground = load_scenario(name).ground
        assert ground.model == "stick_slip" and ground.k_t == GroundParams().k_t, name
    assert GroundParams().model == "stick_slip"
