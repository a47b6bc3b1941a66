"""Tests for fishjax.control.mfac (pure MFAC step, masking, hold, decoders)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fishjax.control import mfac
from fishjax.control.mfac import MFACParams


# ----------------------------------------------------------------- helpers
def first_order_plant(y, u, dt, k=0.05, tau=1.0):
    """y' = (k u - y) / tau, explicit Euler (k in (m/s)/Hz, tau in s)."""
    return y + dt * (k * u - y) / tau


def closed_loop(params, state, reference, dt, n_steps, k=0.05, tau=1.0):
    """MFAC at the physics dt driving the first-order plant; returns (state, e, u)."""

    def body(carry, _):
        st, y = carry
        e = reference - y
        st, u = mfac.mfac_control(params, st, e, dt)
        return (st, first_order_plant(y, u, dt, k, tau)), (e, u)

    y0 = jnp.zeros((), state.w.dtype)
    (state, _), (es, us) = jax.lax.scan(body, (state, y0), None, length=n_steps)
    return state, es, us


closed_loop_jit = jax.jit(closed_loop, static_argnums=(4,))


def sample_loop(params, state, errors):
    """mfac_step once per sample over a given error sequence."""

    def body(st, e):
        st, u = mfac.mfac_step(params, st, e)
        return st, (u, st.w, st.h, st.phi)

    return jax.lax.scan(body, state, errors)


def numpy_mfac(p, w, b, h, b_o, errors):
    """Plain NumPy transcription of eqs 6.1-6.6, 6.24-6.25 at full size N_I x N_H,
    with S_f from the documented estimator (S_f = 1 when beta = 0)."""
    n_i, n_h = w.shape
    E = np.zeros(n_i)
    phi, e_prev, u_prev, u_held, n = 1.0, 0.0, 0.0, p["f_min"], 0
    out = []
    for e in errors:
        E = np.concatenate([[np.clip(e / p["e_b"], -1, 1)], E[:-1]])
        pj = np.array([sum(w[i, j] * E[i] for i in range(n_i)) + b[j] for j in range(n_h)])
        q = 1.0 / (1.0 + np.exp(-pj))
        o = sum(h[j] * q[j] for j in range(n_h)) + b_o
        u = float(np.clip(p["k_c"] * (o + e), p["f_min"], p["f_max"]))
        if n > 0:
            dy = -(e - e_prev) / p["e_b"]
            du = (u_held - u_prev) / p["f_max"]
            phi = phi + p["beta"] * du * (dy - phi * du) / (p["alpha"] + du * du)
            if not (np.isfinite(phi) and phi > mfac.PHI_MIN):
                phi = 1.0
        s_f = phi
        sum_h = sum(h)
        dw = np.zeros_like(w)
        for i in range(n_i):
            for j in range(n_h):
                dw[i, j] = -p["eta"] * p["k_c"] * s_f * e * q[j] * (1 - q[j]) * E[i] * sum_h
        dh = -p["eta"] * p["k_c"] * s_f * e * q
        w, h = w - dw, h - dh
        e_prev, u_prev, u_held, n = e, u_held, u, n + 1
        out.append((u, w.copy(), h.copy(), phi))
    return out


# ----------------------------------------------------------------- equations
@pytest.mark.parametrize("beta", [0.0, 0.6])
def test_updates_match_numpy_transcription(beta):
    n_i, n_h = 3, 4
    params = MFACParams.create(k_c=1.7, e_b=0.12, eta=1.3, n_inputs=n_i, n_hidden=n_h,
                               t_out=0.1, alpha=0.05, beta=beta)
    state = mfac.mfac_init(jax.random.key(1), params, max_inputs=n_i, max_hidden=n_h,
                           scale=0.5)
    state = state.replace(b_o=jnp.float32(0.3))
    errors = np.asarray(jax.random.uniform(jax.random.key(2), (50,), minval=-0.2, maxval=0.2))
    _, (u, w, h, phi) = jax.jit(sample_loop)(params, state, jnp.asarray(errors))
    p = {k: float(getattr(params, k)) for k in ("k_c", "e_b", "eta", "alpha", "beta", "f_min", "f_max")}
    ref = numpy_mfac(p, np.asarray(state.w, float), np.asarray(state.b, float),
                     np.asarray(state.h, float), 0.3, [float(e) for e in errors])
    for n, (u_r, w_r, h_r, phi_r) in enumerate(ref):
        np.testing.assert_allclose(u[n], u_r, atol=1e-6, rtol=1e-5, err_msg=f"u step {n}")
        np.testing.assert_allclose(w[n], w_r, atol=1e-6, rtol=1e-5, err_msg=f"w step {n}")
        np.testing.assert_allclose(h[n], h_r, atol=1e-6, rtol=1e-5, err_msg=f"h step {n}")
        np.testing.assert_allclose(phi[n], phi_r, atol=1e-6, rtol=1e-5)
    assert np.ptp(np.asarray(w)) > 0  # the weights did move
    if beta == 0.0:
        assert np.all(np.asarray(phi) == 1.0)
    else:
        assert np.any(np.asarray(phi) != 1.0)


def test_tracks_first_order_plant():
    params = MFACParams.typical()
    state = mfac.mfac_init(jax.random.key(0), params)
    _, es, us = closed_loop_jit(params, state, 0.10, 0.01, 3000)
    es = np.asarray(es)
    assert abs(es[0]) == pytest.approx(0.10)
    assert np.max(np.abs(es[-500:])) < 0.01 * abs(es[0])
    assert float(us[-1]) == pytest.approx(0.10 / 0.05, rel=0.02)  # u -> r / k
    assert np.all((np.asarray(us) >= 0.0) & (np.asarray(us) <= 3.5))


def test_chapter7_form_tracks_and_adapts_sensitivity():
    params = MFACParams.create(k_c=1.0, e_b=0.15, eta=0.8, n_inputs=3, n_hidden=5,
                               t_out=0.05, t_wt=0.1, alpha=1e-3, beta=0.5)
    state = mfac.mfac_init(jax.random.key(0), params)
    st, es, _ = closed_loop_jit(params, state, 0.10, 0.01, 3000)
    assert np.max(np.abs(np.asarray(es)[-500:])) < 1e-3
    assert float(st.phi) != 1.0 and float(st.phi) > 0
    assert int(st.n_updates) == 300  # 30 s at t_wt = 0.1 s


def test_saturation_clips_u():
    params = MFACParams.typical(f_max=1.0)  # plant needs 2 Hz: unreachable
    state = mfac.mfac_init(jax.random.key(0), params)
    _, es, us = closed_loop_jit(params, state, 0.10, 0.01, 1000)
    assert float(jnp.max(us)) == 1.0 and float(jnp.min(us)) >= 0.0


def test_zero_initial_weights_symmetry():
    """All-zero weights and biases: Delta w = 0 at the first sample (sum h = 0), and
    the hidden units stay identical forever (the net acts as one hidden unit)."""
    params = MFACParams.create(n_inputs=3, n_hidden=4)
    state = mfac.mfac_init(jax.random.key(0), params, scale=0.0)
    assert not np.any(np.asarray(state.w)) and not np.any(np.asarray(state.h))
    s1, _ = mfac.mfac_step(params, state, 0.1)
    assert not np.any(np.asarray(s1.w))          # w does not move at the first sample
    assert np.all(np.asarray(s1.h[:4]) > 0)      # h does (Delta h = eta K_c e q)
    st, es, _ = closed_loop_jit(params, state, 0.10, 0.01, 2000)
    assert abs(float(es[-1])) < 0.05 * abs(float(es[0]))  # it still tracks
    w, h = np.asarray(st.w), np.asarray(st.h)
    assert np.ptp(w[:3, :4]) > 0 or np.any(w)    # w moved after the first sample
    np.testing.assert_array_equal(w[:3, :4], np.repeat(w[:3, :1], 4, axis=1))
    np.testing.assert_array_equal(h[:4], np.full(4, h[0]))
    # a random start breaks the symmetry
    st_r, _, _ = closed_loop_jit(params, mfac.mfac_init(jax.random.key(0), params), 0.10, 0.01, 2000)
    assert np.ptp(np.asarray(st_r.h)[:4]) > 0


# ----------------------------------------------------------------- masking / batching
@pytest.mark.parametrize("beta", [0.0, 0.5])
def test_masked_equals_small_build(beta):
    kw = dict(k_c=1.2, e_b=0.1, eta=1.5, t_out=0.05, t_wt=0.1, alpha=0.01, beta=beta)
    params = MFACParams.create(n_inputs=3, n_hidden=2, **kw)
    big = mfac.mfac_init(jax.random.key(3), params, max_inputs=8, max_hidden=8, scale=0.5)
    small = big.replace(w=big.w[:3, :2], b=big.b[:2], h=big.h[:2], delay=big.delay[:3])
    assert not np.any(np.asarray(big.w)[3:]) and not np.any(np.asarray(big.w)[:, 2:])
    # put garbage in the inactive part: it must neither contribute nor be updated
    mi, mh = np.arange(8) < 3, np.arange(8) < 2
    act = mi[:, None] & mh[None, :]
    junk = lambda k, s: jax.random.normal(jax.random.key(k), s)
    big = big.replace(w=jnp.where(act, big.w, junk(10, (8, 8))), b=jnp.where(mh, big.b, junk(11, (8,))),
                      h=jnp.where(mh, big.h, junk(12, (8,))))
    # closed loop under a time-varying reference: any deviation would compound
    def run(st):
        def body(carry, t):
            st, y = carry
            e = 0.1 + 0.05 * jnp.sin(0.7 * t) - y
            st, u = mfac.mfac_control(params, st, e, 0.01)
            return (st, first_order_plant(y, u, 0.01)), u
        ts = jnp.arange(1500) * 0.01
        return jax.lax.scan(body, (st, jnp.zeros(())), ts)

    (sb, _), ub = jax.jit(run)(big)
    (ss, _), us = jax.jit(run)(small)
    np.testing.assert_array_equal(np.asarray(ub), np.asarray(us))
    np.testing.assert_array_equal(np.asarray(sb.w)[:3, :2], np.asarray(ss.w))
    np.testing.assert_array_equal(np.asarray(sb.h)[:2], np.asarray(ss.h))
    np.testing.assert_array_equal(np.asarray(sb.w)[~act], np.asarray(big.w)[~act])
    np.testing.assert_array_equal(np.asarray(sb.h)[2:], np.asarray(big.h)[2:])
    assert not np.any(np.asarray(sb.delay)[3:])
    assert np.ptp(np.asarray(ub)) > 0.1


def test_vmap_over_params_equals_per_member():
    genes = jax.random.uniform(jax.random.key(5), (4, 5))
    genes = genes.at[:, 0].set(jnp.array([0.0, 0.3, 0.6, 1.0]))   # T_s incl. 0 (every step)
    genes = genes.at[:, 2].set(jnp.array([0.0, 0.3, 0.6, 0.99]))  # N = 1, 3, 5, 8
    batch = mfac.decode_ch6(genes)
    assert list(np.asarray(batch.n_inputs)) == [1, 3, 5, 8]
    keys = jax.random.split(jax.random.key(6), 4)

    def run(p, key):
        st = mfac.mfac_init(key, p)
        _, es, us = closed_loop(p, st, 0.08, 0.01, 600)
        return es, us

    run_j = jax.jit(run)
    es_b, us_b = jax.jit(jax.vmap(run))(batch, keys)
    for m in range(4):
        p_m = jax.tree_util.tree_map(lambda x, m=m: x[m], batch)
        es_m, us_m = run_j(p_m, keys[m])
        np.testing.assert_allclose(np.asarray(us_b[m]), np.asarray(us_m), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(np.asarray(es_b[m]), np.asarray(es_m), rtol=1e-6, atol=1e-6)


# ----------------------------------------------------------------- sample and hold
def test_sample_and_hold():
    assert int(mfac.steps_per_sample(0.0, 0.01)) == 1
    assert int(mfac.steps_per_sample(0.1, 0.01)) == 10
    assert int(mfac.steps_per_sample(0.004, 0.01)) == 1
    params = MFACParams.create(t_out=0.1)
    state = mfac.mfac_init(jax.random.key(0), params)
    st, es, us = closed_loop_jit(params, state, 0.1, 0.01, 200)
    us = np.asarray(us)
    changes = np.nonzero(np.diff(us))[0] + 1
    assert len(changes) > 5 and np.all(changes % 10 == 0)
    assert int(st.n_updates) == 20 and int(st.step) == 200
    params0 = MFACParams.create(t_out=0.0)
    st0, _, us0 = closed_loop_jit(params0, mfac.mfac_init(jax.random.key(0), params0), 0.1, 0.01, 200)
    assert int(st0.n_updates) == 200 and np.all(np.diff(np.asarray(us0))[:10] != 0)


# ----------------------------------------------------------------- validation, decoders
def test_typical_values():
    p = MFACParams.typical()
    assert float(p.t_out) == pytest.approx(0.1) and float(p.t_wt) == pytest.approx(0.1)
    assert float(p.e_b) == pytest.approx(0.15) and int(p.n_inputs) == 3 == int(p.n_hidden)
    assert float(p.k_c) == 1.0 and float(p.eta) == pytest.approx(0.8)
    assert float(p.beta) == 0.0 and float(p.f_max) == 3.5


@pytest.mark.parametrize("kw,name", [
    (dict(e_b=0.0), "e_b"), (dict(e_b=-0.1), "e_b"), (dict(e_b=15.0), "e_b"),
    (dict(n_inputs=0), "n_inputs"), (dict(n_inputs=9), "n_inputs"),
    (dict(n_hidden=2.5), "n_hidden"), (dict(k_c=float("nan")), "k_c"),
    (dict(eta=5.0), "eta"), (dict(t_out=0.2), "t_out"), (dict(t_wt=-0.1), "t_wt"),
    (dict(alpha=0.0), "alpha"), (dict(beta=float("nan")), "beta"),
    (dict(f_max=0.0), "f_max"),
])
def test_bad_parameters_raise(kw, name):
    with pytest.raises(ValueError, match=name):
        MFACParams.create(**kw)


def test_init_rejects_too_small_buffer():
    with pytest.raises(ValueError, match="n_hidden"):
        mfac.mfac_init(jax.random.key(0), MFACParams.create(n_inputs=2, n_hidden=5),
                       max_inputs=4, max_hidden=4)


def test_decode_ch6_ranges():
    lo = mfac.decode_ch6(np.zeros(5))
    hi = mfac.decode_ch6(np.ones(5))
    assert float(lo.t_out) == 0.0 and float(hi.t_out) == pytest.approx(0.17)
    assert float(lo.e_b) == pytest.approx(0.05) and float(hi.e_b) == pytest.approx(0.5)
    assert int(lo.n_inputs) == 1 and int(hi.n_inputs) == 8 == int(hi.n_hidden)
    assert float(lo.k_c) == pytest.approx(0.1) and float(hi.k_c) == pytest.approx(4.0)
    assert float(lo.eta) == pytest.approx(0.1) and float(hi.eta) == pytest.approx(4.0)
    assert float(hi.beta) == 0.0 and float(hi.t_wt) == float(hi.t_out)
    ns = np.asarray(mfac.decode_ch6(np.stack([np.full(5, g) for g in np.linspace(0, 1, 81)])).n_inputs)
    assert set(ns.tolist()) == set(range(1, 9))
    with pytest.raises(ValueError, match="genes"):
        mfac.decode_ch6(np.zeros(4))
    with pytest.raises(ValueError, match="genes"):
        mfac.decode_ch6(np.array([0.1, 0.2, np.nan, 0.3, 0.4]))


def test_decode_ch7_ranges():
    lo = mfac.decode_ch7(np.zeros(9))
    hi = mfac.decode_ch7(np.ones(9))
    assert int(lo.n_inputs) == 1 == int(lo.n_hidden) and int(hi.n_hidden) == 8
    assert float(lo.alpha) == pytest.approx(1e-4) and float(hi.alpha) == pytest.approx(1.0)
    assert float(lo.beta) == 0.0 and float(hi.beta) == 1.0
    assert float(hi.t_wt) == pytest.approx(0.17) and float(hi.e_b) == pytest.approx(0.5)
    g = np.array([0.5, 0.3, 0.9, 0.2, 0.4, 0.1, 0.7, 0.5, 0.25])
    p = jax.jit(mfac.decode_ch7)(jnp.asarray(g))
    assert (int(p.n_inputs), int(p.n_hidden)) == (3, 8)
    assert float(p.alpha) == pytest.approx(1e-2, rel=1e-4)
    with pytest.raises(ValueError, match="genes"):
        mfac.decode_ch7(np.full(9, 1.5))
