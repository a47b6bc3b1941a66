"""Reference speed signals r(t) [m/s] as pure, traceable functions of time t [s].

All are piecewise linear (``jnp.interp`` over breakpoints) and hold their last value
after the final breakpoint.  Breakpoints are documented in docs/control.md; the
dissertation gives the shapes only in words and figures, so the numbers are our choice.

- ``ch6_reference(t)``: the 60 s chapter-6 evolution pattern (Figs 6.5-6.7);
- ``ch6_reference_repeated(t)``: that pattern repeated (the 120 s test of Fig. 6.6);
- ``alternating_reference(t, ...)``: fast alternating accelerations (Fig. 6.11);
- ``FourSegment``, ``four_segment_reference(params, t)``, ``sample_four_segment(key)``,
  ``base_scenario()``: the chapter-7 generator (Fig. 7.3).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .. import struct

CM = 0.01

#: Chapter-6 pattern breakpoints: time [s], speed [cm/s].  Accelerate, hold, decelerate,
#: hold, accelerate, hold, decelerate to rest, hold; starts and ends at 0 so that the
#: 120 s repetition is continuous.
CH6_T = np.array([0.0, 8.0, 18.0, 22.0, 32.0, 38.0, 48.0, 56.0, 60.0])
CH6_V_CM = np.array([0.0, 10.0, 10.0, 5.0, 5.0, 13.0, 13.0, 0.0, 0.0])
CH6_DURATION = 60.0


def _t(t):
    return jnp.asarray(t, jnp.result_type(float))


def ch6_reference(t):
    """Chapter-6 reference speed [m/s] at time t [s] (holds 0 after 60 s)."""
    t = _t(t)
    return jnp.interp(t, jnp.asarray(CH6_T, t.dtype), jnp.asarray(CH6_V_CM * CM, t.dtype))


def ch6_reference_repeated(t, period=CH6_DURATION):
    """The chapter-6 pattern repeated with the given period [s] (Fig. 6.6: 120 s)."""
    t = _t(t)
    return ch6_reference(jnp.mod(t, period))


def alternating_reference(t, low=4.0 * CM, high=12.0 * CM, ramp=2.0, hold=2.0,
                          rise=4.0):
    """Alternating fast accelerations / decelerations (Fig. 6.11) [m/s].

    Ramp from 0 to ``high`` over ``rise`` s, then repeat: hold ``high`` for ``hold`` s,
    ramp to ``low`` in ``ramp`` s, hold ``hold`` s, ramp back to ``high`` in ``ramp`` s.
    Default: 4 <-> 12 cm/s at 4 cm/s^2, period 8 s.  All arguments may be traced."""
    t = _t(t)
    low, high, ramp, hold, rise = (jnp.asarray(x, t.dtype) for x in (low, high, ramp, hold, rise))
    period = 2.0 * (ramp + hold)
    tau = jnp.mod(jnp.maximum(t - rise, 0.0), period)
    xp = jnp.stack([0.0 * hold, hold, hold + ramp, 2.0 * hold + ramp, period])
    fp = jnp.stack([high, high, low, low, high])
    cyc = jnp.interp(tau, xp, fp)
    start = high * jnp.clip(t / rise, 0.0, 1.0)
    return jnp.where(t < rise, start, cyc)


@struct.dataclass
class FourSegment:
    """Chapter-7 reference: ramp 0 -> s1 on [0, t1], hold to t2, ramp to s2 by t3,
    hold.  Speeds [m/s], times [s], 0 < t1 < t2 < t3."""

    s1: jax.Array
    s2: jax.Array
    t1: jax.Array
    t2: jax.Array
    t3: jax.Array


def four_segment_reference(params: FourSegment, t):
    """r(t) [m/s] of a FourSegment (vmappable over params and over t)."""
    t = _t(t)
    xp = jnp.stack([jnp.zeros_like(params.t1), params.t1, params.t2, params.t3]).astype(t.dtype)
    fp = jnp.stack([jnp.zeros_like(params.s1), params.s1, params.s1, params.s2]).astype(t.dtype)
    return jnp.interp(t, xp, fp)


def sample_four_segment(key, s_min=0.0, s_max=20.0 * CM, r_min=5.0, r_max=25.0):
    """Random FourSegment (section 7.3.3): t1 = r1, t2 = t1 + r2, t3 = t2 + r3 with each
    r ~ U[r_min, r_max] s (default 5-25 s); s1, s2 ~ U[s_min, s_max] m/s (0-20 cm/s)."""
    dtype = jnp.result_type(float)
    kt, ks = jax.random.split(key)
    ts = jnp.cumsum(jax.random.uniform(kt, (3,), dtype, r_min, r_max))
    s = jax.random.uniform(ks, (2,), dtype, s_min, s_max)
    return FourSegment(s1=s[0], s2=s[1], t1=ts[0], t2=ts[1], t3=ts[2])


def base_scenario() -> FourSegment:
    """Chapter-7 base reference 0 -> 15 -> 5 cm/s; ramp to 15 cm/s by 10 s, hold to
    20 s, ramp down to 5 cm/s by 25 s, hold to the end (60 s)."""
    f = lambda x: jnp.asarray(x, jnp.result_type(float))
    return FourSegment(s1=f(15.0 * CM), s2=f(5.0 * CM), t1=f(10.0), t2=f(20.0), t3=f(25.0))
