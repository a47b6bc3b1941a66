"""Tests for fishjax.control.pid."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fishjax.control import pid
from fishjax.control.pid import PIDParams


def first_order_plant(y, u, dt, k=0.05, tau=1.0):
    """y' = (k u - y) / tau (k in (m/s)/Hz, tau in s)."""
    return y + dt * (k * u - y) / tau


def closed_loop(params, reference, dt, n_steps):
    def body(carry, _):
        st, y = carry
        e = reference - y
        st, u = pid.pid_control(params, st, e, dt)
        return (st, first_order_plant(y, u, dt)), (e, u, st.integ)

    st0 = pid.pid_init(params)
    (st, _), out = jax.lax.scan(body, (st0, jnp.zeros(())), None, length=n_steps)
    return st, out


run = jax.jit(closed_loop, static_argnums=(3,))


def test_settles_to_reference():
    params = PIDParams.create(k_p=10.0, k_i=20.0, k_d=0.5, t_s=0.1)
    st, (es, us, _) = run(params, 0.10, 0.01, 3000)
    es = np.asarray(es)
    assert np.max(np.abs(es[-500:])) < 1e-3 and abs(es[0]) == pytest.approx(0.1)
    assert float(us[-1]) == pytest.approx(2.0, rel=1e-2)
    # zero-order hold: u changes only at multiples of 10 physics steps
    changes = np.nonzero(np.diff(np.asarray(us)))[0] + 1
    assert np.all(changes % 10 == 0)
    assert int(st.n_samples) == 300


def test_every_physics_step_when_ts_zero():
    params = PIDParams.create(k_p=10.0, k_i=20.0, t_s=0.0)
    st, (es, _, _) = run(params, 0.10, 0.01, 2000)
    assert int(st.n_samples) == 2000
    assert abs(float(es[-1])) < 1e-4


def test_anti_windup_limits_integrator():
    # reference 0.25 m/s needs 5 Hz > u_max = 3.5 Hz: the loop saturates
    kw = dict(k_p=5.0, k_i=10.0, t_s=0.1, u_max=3.5)
    _, (_, us_aw, i_aw) = run(PIDParams.create(anti_windup=True, **kw), 0.25, 0.01, 2000)
    _, (_, us_nw, i_nw) = run(PIDParams.create(anti_windup=False, **kw), 0.25, 0.01, 2000)
    assert float(jnp.max(us_aw)) > 3.45 and float(jnp.max(us_nw)) == 3.5  # at the limit
    assert float(jnp.max(i_aw)) <= 3.5 + 1e-6
    assert float(i_nw[-1]) > 4.0 * 3.5   # the plain integrator winds up


def test_anti_windup_recovers_faster():
    """After a long saturation the reference drops; the clamped PID leaves saturation
    at once, the wound-up one stays at u_max for a long time."""
    kw = dict(k_p=5.0, k_i=10.0, t_s=0.1, u_max=3.5)

    def loop(params):
        def body(carry, t):
            st, y = carry
            r = jnp.where(t < 10.0, 0.25, 0.05)
            st, u = pid.pid_control(params, st, r - y, 0.01)
            return (st, first_order_plant(y, u, 0.01)), u
        return jax.lax.scan(body, (pid.pid_init(params), jnp.zeros(())), jnp.arange(2000) * 0.01)[1]

    f = jax.jit(loop)
    u_aw = np.asarray(f(PIDParams.create(anti_windup=True, **kw)))
    u_nw = np.asarray(f(PIDParams.create(anti_windup=False, **kw)))
    sat_aw = np.sum(u_aw[1000:] >= 3.5)
    sat_nw = np.sum(u_nw[1000:] >= 3.5)
    assert sat_aw < 10 < 100 < sat_nw


def test_matches_hand_computation():
    p = PIDParams.create(k_p=2.0, k_i=3.0, k_d=0.5, t_s=0.1, u_min=-10, u_max=10)
    st = pid.pid_init(p)
    st, u1 = pid.pid_step(p, st, 0.2)
    assert float(u1) == pytest.approx(2 * 0.2 + 3 * 0.1 * 0.2)
    st, u2 = pid.pid_step(p, st, 0.1)
    assert float(u2) == pytest.approx(2 * 0.1 + 3 * 0.1 * 0.3 + 0.5 * (0.1 - 0.2) / 0.1)


@pytest.mark.parametrize("kw,name", [
    (dict(k_p=-1.0), "k_p"), (dict(k_p=float("nan")), "k_p"), (dict(k_p=1.0, k_i=-1.0), "k_i"),
    (dict(k_p=1.0, t_s=-0.1), "t_s"), (dict(k_p=1.0, u_min=5.0, u_max=3.5), "u_min"),
])
def test_bad_parameters_raise(kw, name):
    with pytest.raises(ValueError, match=name):
        PIDParams.create(**kw)


def test_vmap_over_gains():
    ps = [PIDParams.create(k_p=kp, k_i=ki, t_s=ts) for kp, ki, ts in
          [(5.0, 10.0, 0.1), (10.0, 20.0, 0.05), (2.0, 5.0, 0.0)]]
    batch = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *ps)
    f = lambda p: closed_loop(p, 0.1, 0.01, 500)[1][1]
    ub = jax.jit(jax.vmap(f))(batch)
    for m, p in enumerate(ps):
        np.testing.assert_allclose(np.asarray(ub[m]), np.asarray(jax.jit(f)(p)), rtol=1e-6, atol=1e-6)
