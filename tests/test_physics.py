"""Physics of the simulator: rest, decay, symmetry, conservation, Lighthill forces, servo."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax as fj
from fishjax.physics.articulated import dynamics
from fishjax.physics.fin import segment_fin
from fishjax.physics.model import NO_RATE_LIMIT, SERVO_RATE_LIMIT, Body, Fish, Servo
from fishjax.validate import unchecked

DEG = np.pi / 180


def proto(n=3, **kw):
    return fj.robots.servo_prototype(n, **kw)


def test_rest_stays_at_rest():
    m = fj.evaluate(proto(), fj.Sinusoid(0.0, 0.9), 3.0)
    rec = m["record"]
    for key in ("x", "y", "psi", "hinge", "tip"):
        assert np.max(np.abs(rec[key])) < 1e-9, key
    assert float(m["speed"]) < 1e-9


def test_coasting_decelerates_monotonically():
    m = fj.evaluate(proto(), fj.Sinusoid(0.0, 0.9), 5.0, initial_speed=0.10, record_dt=0.05)
    x = np.asarray(m["record"]["x"])
    v = np.diff(x) / 0.05
    assert v[0] > 0.05 and v[-1] > 0
    assert np.all(np.diff(v) < 0), "speed must fall monotonically without a command"
    assert abs(float(m["record"]["y"][-1])) < 1e-9  # straight line


def test_mirror_symmetry_of_bias_and_amplitude_sign():
    ctrl = fj.Sinusoid(jnp.array([0.5, -0.5]), 1.5, jnp.array([0.2, -0.2]))
    m = fj.evaluate(proto(), ctrl, 6.0)
    rec = m["record"]
    np.testing.assert_allclose(rec["x"][0], rec["x"][1], atol=1e-6)
    np.testing.assert_allclose(rec["y"][0], -rec["y"][1], atol=1e-6)
    np.testing.assert_allclose(rec["psi"][0], -rec["psi"][1], atol=1e-5)
    assert np.max(np.abs(rec["y"][0])) > 1e-3  # the bias really turns it


def conservative_fish(n):
    """No water, no drag, no damping, a free hinge: mechanical energy must be conserved.
    (A vacuum is outside the swimming model's valid range: built with ``unchecked``.)"""
    with unchecked():
        body = Body(surge_mass=0.2, sway_mass=0.2, yaw_inertia=3e-4, wetted_area=0.0, drag_coefficient=0.0,
                    lift_coefficient=0.0, yaw_drag=0.0, hinge_offset=0.05, water_density=0.0)
    rng = np.random.default_rng(n)
    fin = segment_fin(rng.uniform(0.02, 0.03, n), rng.uniform(0.005, 0.01, n), rng.uniform(1e-3, 3e-3, n - 1),
                      density=1200.0, thickness=2e-3, damping=0.0, water_density=0.0, min_aspect=0)
    return jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), Fish(body, fin, Servo(rate_limit=NO_RATE_LIMIT)))


def sampled_points(fish, q, npts):
    """Points along the fin from an independent forward kinematics (no Jacobians)."""
    b, f = fish.body, fish.fin
    p = jnp.stack([q[0] - b.hinge_offset * jnp.cos(q[2]), q[1] - b.hinge_offset * jnp.sin(q[2])])
    th, pts, normals = q[2], [], []
    for i in range(f.segment_length.shape[0]):
        th = th + q[3 + i]
        t = -jnp.stack([jnp.cos(th), jnp.sin(th)])
        s = (jnp.arange(npts) + 0.5) / npts * f.segment_length[i]
        pts.append(p[:, None] + t[:, None] * s[None])
        normals.append(jnp.broadcast_to(jnp.stack([-t[1], t[0]])[:, None], (2, npts)))
        p = p + f.segment_length[i] * t
    return jnp.concatenate(pts, 1), jnp.concatenate(normals, 1), p, t


@pytest.mark.parametrize("n", [3, 6])
def test_work_energy_balance_and_momentum_without_water(n):
    """No water, no drag, no damping: the servo's work equals the change of mechanical energy
    (kinetic from independent kinematics + spring), and linear momentum is conserved."""
    with jax.enable_x64(True):
        fish = conservative_fish(n)
        rng = np.random.default_rng(0)
        q0 = jnp.asarray(np.r_[0, 0, 0.3, rng.uniform(-0.5, 0.5, n)])
        qd0 = jnp.asarray(rng.uniform(-1, 1, 3 + n) * np.r_[0.05, 0.05, 1, 3 * np.ones(n)])
        npts = 400
        mass = jnp.concatenate([jnp.full(npts, fish.fin.density * fish.fin.thickness * d * l / npts)
                                for l, d in zip(fish.fin.segment_length, fish.fin.segment_depth)])

        def energy_momentum(q, qd):
            pts_dot = jax.jvp(lambda q: sampled_points(fish, q, npts)[0], (q,), (qd,))[1]
            ke = 0.5 * fish.body.surge_mass * (qd[0] ** 2 + qd[1] ** 2) + 0.5 * fish.body.yaw_inertia * qd[2] ** 2
            ke += 0.5 * jnp.sum(mass * (pts_dot**2).sum(0))
            pe = 0.5 * jnp.sum(fish.fin.joint_stiffness * q[4:] ** 2)
            return ke + pe, fish.body.surge_mass * qd[:2] + (mass * pts_dot).sum(1)

        dt = 5e-5

        def f(t, q, qd):
            qdd, aux = dynamics(fish, q, qd, 0.4 * jnp.sin(2 * jnp.pi * 2.0 * t), jnp)
            return qd, qdd, aux["actuator_power"]

        def step(y, k):
            q, qd, work = y
            t = k * dt
            k1 = f(t, q, qd)
            k2 = f(t + dt / 2, q + dt / 2 * k1[0], qd + dt / 2 * k1[1])
            k3 = f(t + dt / 2, q + dt / 2 * k2[0], qd + dt / 2 * k2[1])
            k4 = f(t + dt, q + dt * k3[0], qd + dt * k3[1])
            rk = lambda i: (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) / 6
            return (q + dt * rk(0), qd + dt * rk(1), work + dt * rk(2)), None

        E0, P0 = energy_momentum(q0, qd0)
        (q1, qd1, work), _ = jax.lax.scan(step, (q0, qd0, 0.0), jnp.arange(4000))
        E1, P1 = energy_momentum(q1, qd1)
        assert abs(float(work)) > 0.1 * float(E0)  # the servo did real work
        assert abs(float(E1 - E0 - work)) < 1e-4 * float(E0)
        assert float(jnp.max(jnp.abs(P1 - P0))) < 1e-5 * float(E0) ** 0.5


def test_lighthill_force_matches_pointwise_evaluation():
    """The fin force equals -m d/dt(v_perp n) summed over 2000 points per segment plus the tip
    force of eq. 3.2, with d/dt taken by autodiff of independent kinematics."""
    with jax.enable_x64(True):
        n = 10
        fish = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), proto(n, modulus=1.9e9))
        rng = np.random.default_rng(1)
        q = jnp.asarray(rng.uniform(-0.4, 0.4, 3 + n))
        qd = jnp.asarray(rng.uniform(-0.3, 0.3, 3 + n))
        qdd, aux = dynamics(fish, q, qd, jnp.float64(0.2), jnp)
        npts = 2000

        def vperp_n(q, qd):
            (_, normals, _, _), (v, _, _, _) = jax.jvp(lambda q: sampled_points(fish, q, npts), (q,), (qd,))
            return (v * normals).sum(0)[None] * normals

        ddt = jax.jvp(vperp_n, (q, qd), (qd, qdd))[1]
        rho = fish.body.water_density
        m = jnp.concatenate([jnp.full(npts, 0.25 * np.pi * rho * d**2 * l / npts)
                             for l, d in zip(fish.fin.segment_length, fish.fin.segment_depth)])
        force = -(m[None] * ddt).sum(1)
        (_, _, _, t), (_, _, v_tip, _) = jax.jvp(lambda q: sampled_points(fish, q, npts), (q,), (qd,))
        nrm = jnp.stack([-t[1], t[0]])
        m_tip = 0.25 * np.pi * rho * fish.fin.segment_depth[-1] ** 2
        v_perp, v_par = v_tip @ nrm, v_tip @ t
        force = force - 0.5 * m_tip * v_perp**2 * t + m_tip * v_perp * v_par * nrm
        np.testing.assert_allclose(np.asarray(aux["fin_force"]), np.asarray(force), rtol=1e-5)


def test_servo_tracks_slow_command_and_rate_limits_fast_one():
    slow = fj.evaluate(proto(), fj.Sinusoid(30 * DEG, 0.3), 6.0, record_dt=0.01)
    rec = slow["record"]
    err = np.asarray(rec["hinge"] - rec["command"])[100:]
    assert np.max(np.abs(err)) < 2 * DEG  # a slow command is followed closely
    # 50 degrees at 5 Hz demands 27 rad/s > the limit: a rate-limited, triangular hinge motion
    fast = fj.evaluate(proto(), fj.Sinusoid(50 * DEG, 5.0), 4.0, dt=5e-4, record_dt=0.0025)
    h = np.asarray(fast["record"]["hinge"])[800:]
    rate, limit = np.diff(h) / 0.0025, SERVO_RATE_LIMIT
    assert np.max(np.abs(rate)) < limit * 1.02
    assert np.mean(np.abs(np.abs(rate) - limit) < 0.1 * limit) > 0.7  # mostly at the limit
    crest = np.max(np.abs(h - h.mean())) / np.std(h)
    assert abs(crest - np.sqrt(3)) < 0.12  # triangle wave: sqrt(3) (a sine: sqrt(2))
    assert np.ptp(h) < 2 * 50 * DEG * 0.5  # the amplitude collapses
    big = fj.evaluate(proto(), fj.Sinusoid(90 * DEG, 0.2), 6.0, record_dt=0.01)
    assert np.max(np.abs(big["record"]["hinge"])) < 56 * DEG  # +-55 degree limit


def test_servo_limit_lies_in_the_texts_bracket():
    """Section 3.3.1: at 30 degrees the 0.9 Hz hinge "is not able to reach the 30 degree
    amplitude" (Fig. 3.9); the 0.6 Hz run reaches it. An ideal rate-limited follower reaches a
    sinusoid's amplitude A at f exactly when r >= 4.553 A f (docs/model.md, "Servo"): that
    bracket holds at the primary limit, and below 3.374 A f the hinge swings a pure triangle
    of amplitude r / (4 f)."""
    amp = 30 * DEG
    reach = {}
    for f, r in ((0.6, SERVO_RATE_LIMIT), (0.9, SERVO_RATE_LIMIT), (0.9, 1.2)):
        m = fj.evaluate(proto().replace(actuator=Servo(rate_limit=r)), fj.Sinusoid(amp, f), 6.0, record_dt=0.01)
        h = np.asarray(m["record"]["hinge"])[300:]
        reach[f, r] = 0.5 * np.ptp(h) / amp, np.max(np.abs(h - h.mean())) / np.std(h)
    assert reach[0.6, SERVO_RATE_LIMIT][0] > 0.99, reach
    assert reach[0.9, SERVO_RATE_LIMIT][0] < 0.97, reach
    assert 4.553 * amp * 0.6 < SERVO_RATE_LIMIT < 4.553 * amp * 0.9
    swing, crest = reach[0.9, 1.2]  # 1.2 < 3.374 A f = 1.59 rad/s: a triangle
    assert swing * amp == pytest.approx(1.2 / (4 * 0.9), rel=0.03) and abs(crest - np.sqrt(3)) < 0.12, reach


def test_bias_turns_clockwise_for_positive_bias_and_radius_matches_geometry():
    ctrl = fj.Sinusoid(30 * DEG, 1.5, jnp.array([0.3, -0.3]))
    m = fj.evaluate(proto(), ctrl, 30.0, window_start=10.0)
    w = np.asarray(m["angular_velocity"])
    assert w[0] < -0.05 and w[1] > 0.05  # tail deflected to starboard turns the fish to starboard
    radius = np.asarray(m["turning_radius"])
    np.testing.assert_allclose(radius, np.asarray(m["path_speed"]) / np.abs(w), rtol=0.1)


def test_circle_fit_recovers_known_radius():
    from fishjax.metrics import _circle_radius

    t = jnp.linspace(0, 4, 200)
    x, y = 0.3 + 0.07 * jnp.cos(t), -0.1 + 0.07 * jnp.sin(t)
    assert abs(float(_circle_radius(x, y, jnp.ones_like(x))) - 0.07) < 1e-5


def test_power_balance():
    """The actuator supplies what the water takes plus the joint dampers' dissipation (>=)."""
    m = fj.evaluate(proto(), fj.Sinusoid(30 * DEG, 0.9), 10.0)
    assert float(m["water_power"]) > 0
    assert float(m["actuator_power"]) >= float(m["water_power"]) * 0.999
    assert 0 < float(m["efficiency"]) < 1
