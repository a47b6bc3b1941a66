"""Tests for fishjax.control.references."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fishjax.control import references as ref

CM = 0.01


def max_jump(f, t):
    v = np.asarray(f(t))
    return np.max(np.abs(np.diff(v)))


def test_ch6_shape_holds_and_continuity():
    t = jnp.linspace(0.0, 60.0, 6001)
    r = np.asarray(ref.ch6_reference(t))
    assert r.shape == (6001,)
    assert r[0] == 0.0 and r[-1] == 0.0
    assert np.max(r) == pytest.approx(13 * CM) and np.min(r) >= 0.0
    # holds at the documented speeds
    for t_hold, v in [(12.0, 10.0), (15.0, 10.0), (27.0, 5.0), (45.0, 13.0), (59.0, 0.0)]:
        assert float(ref.ch6_reference(t_hold)) == pytest.approx(v * CM)
    # accelerations and decelerations are present, and the signal is continuous
    slope = np.diff(r) / 0.01
    assert np.max(slope) > 0.01 and np.min(slope) < -0.01
    assert max_jump(ref.ch6_reference, t) < 0.02 * CM  # < 2.5 cm/s^2 * 0.01 s
    assert float(ref.ch6_reference(100.0)) == 0.0     # holds after 60 s


def test_ch6_repeated():
    t = jnp.linspace(0.0, 120.0, 12001)
    r = np.asarray(ref.ch6_reference_repeated(t))
    np.testing.assert_allclose(r[6000:], r[:6001], atol=1e-7)
    assert max_jump(ref.ch6_reference_repeated, t) < 0.02 * CM  # continuous at 60 s


def test_alternating():
    t = jnp.linspace(0.0, 60.0, 6001)
    r = np.asarray(ref.alternating_reference(t))
    assert r.shape == (6001,) and r[0] == 0.0
    assert float(ref.alternating_reference(4.0)) == pytest.approx(12 * CM)
    assert float(ref.alternating_reference(5.0)) == pytest.approx(12 * CM)   # hold high
    assert float(ref.alternating_reference(7.0)) == pytest.approx(8 * CM)    # mid ramp
    assert float(ref.alternating_reference(9.0)) == pytest.approx(4 * CM)    # hold low
    assert float(ref.alternating_reference(13.0)) == pytest.approx(12 * CM)  # back up
    np.testing.assert_allclose(np.asarray(ref.alternating_reference(t[1200:4000] + 8.0)),
                               r[1200:4000], atol=1e-6)                       # 8 s period
    assert max_jump(ref.alternating_reference, t) < 0.05 * CM
    # traceable in its parameters
    f = jax.vmap(lambda hi: ref.alternating_reference(5.0, high=hi))
    np.testing.assert_allclose(np.asarray(f(jnp.array([0.1, 0.2]))), [0.1, 0.2], rtol=1e-6)


def test_four_segment_shape_and_values():
    p = ref.FourSegment(s1=jnp.float32(0.1), s2=jnp.float32(0.04), t1=jnp.float32(6.0),
                        t2=jnp.float32(12.0), t3=jnp.float32(20.0))
    t = jnp.linspace(0.0, 60.0, 601)
    r = np.asarray(ref.four_segment_reference(p, t))
    assert r.shape == (601,)
    assert r[0] == 0.0
    assert float(ref.four_segment_reference(p, 3.0)) == pytest.approx(0.05)
    assert float(ref.four_segment_reference(p, 9.0)) == pytest.approx(0.1)
    assert float(ref.four_segment_reference(p, 16.0)) == pytest.approx(0.07)
    assert float(ref.four_segment_reference(p, 59.0)) == pytest.approx(0.04)
    assert np.max(np.abs(np.diff(r))) < 0.01


def test_base_scenario():
    p = ref.base_scenario()
    assert float(ref.four_segment_reference(p, 0.0)) == 0.0
    assert float(ref.four_segment_reference(p, 15.0)) == pytest.approx(15 * CM)
    assert float(ref.four_segment_reference(p, 60.0)) == pytest.approx(5 * CM)


def test_sample_four_segment():
    keys = jax.random.split(jax.random.key(0), 500)
    ps = jax.jit(jax.vmap(ref.sample_four_segment))(keys)
    t1, t2, t3 = (np.asarray(x) for x in (ps.t1, ps.t2, ps.t3))
    # section 7.3.3: each segment r_i = t_i - t_(i-1) in [5, 25] s, so t3 spans 15-75 s
    r = np.stack([t1, t2 - t1, t3 - t2])
    assert np.all((5.0 - 1e-9 <= r) & (r <= 25.0 + 1e-9))
    assert t3.max() > 60.0 and t3.min() < 30.0  # cumulative, not three sorted draws in [5, 25]
    assert np.all((0.0 <= np.asarray(ps.s1)) & (np.asarray(ps.s1) <= 0.2))
    assert np.all((0.0 <= np.asarray(ps.s2)) & (np.asarray(ps.s2) <= 0.2))
    # determinism for a key, variety across keys
    a, b = ref.sample_four_segment(jax.random.key(7)), ref.sample_four_segment(jax.random.key(7))
    c = ref.sample_four_segment(jax.random.key(8))
    for f in ("s1", "s2", "t1", "t2", "t3"):
        assert float(getattr(a, f)) == float(getattr(b, f))
    assert float(a.t1) != float(c.t1)
    # vmappable evaluation: [P, T] batch
    t = jnp.linspace(0.0, 60.0, 61)
    r = jax.vmap(ref.four_segment_reference, in_axes=(0, None))(ps, t)
    assert r.shape == (500, 61)
    done = t3 <= 60.0  # the reference has reached s2 by 60 s (t3 may lie beyond: 15-75 s)
    np.testing.assert_allclose(np.asarray(r[done, -1]), np.asarray(ps.s2)[done], rtol=1e-6)
    np.testing.assert_allclose(np.asarray(r[3]), np.asarray(ref.four_segment_reference(
        jax.tree_util.tree_map(lambda x: x[3], ps), t)), rtol=1e-6)
