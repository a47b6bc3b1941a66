"""Discrete PID baseline with the MFAC step interface and sample-and-hold.

Positional PID sampled every T_s (period h):

    I(n) = I(n-1) + k_i * h * e(n)                (integrator, in output units [Hz])
    D(n) = k_d * (e(n) - e(n-1)) / h              (0 at the first sample)
    v(n) = u_0 + k_p e(n) + I(n) + D(n),   u(n) = clip(v(n), u_min, u_max)

Anti-windup by clamping (conditional integration): the integrator update is rejected
when v(n) is outside [u_min, u_max] and e(n) would push it further out.  Units: e in m/s,
u in Hz, gains k_p [Hz/(m/s)], k_i [Hz/(m/s)/s], k_d [Hz s/(m/s)].  Gains are
parameters; tuned values for the fish are chosen elsewhere.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from fishjax.control.mfac import _check, _float, is_sampling_instant, steps_per_sample

from .. import struct


@struct.dataclass
class PIDParams:
    """k_p, k_i, k_d gains; u_0 feed-forward offset [Hz]; t_s sample period [s]
    (0 = every physics step); u_min, u_max output limits [Hz]; anti_windup: 1.0 to
    clamp the integrator, 0.0 for a plain integrator (for comparisons)."""

    k_p: jax.Array
    k_i: jax.Array
    k_d: jax.Array
    u_0: jax.Array
    t_s: jax.Array
    u_min: jax.Array
    u_max: jax.Array
    anti_windup: jax.Array

    @classmethod
    def create(cls, *, k_p, k_i=0.0, k_d=0.0, u_0=0.0, t_s=0.1, u_min=0.0, u_max=3.5,
               anti_windup=True) -> "PIDParams":
        """Validated constructor; ValueError names the parameter and its range."""
        for name, v in dict(k_p=k_p, k_i=k_i, k_d=k_d).items():
            _check(name, v, 0.0, 1e6)
        _check("t_s", t_s, 0.0, 10.0)
        _check("u_max", u_max, -1e6, 1e6)
        _check("u_min", u_min, -1e6, float(u_max))
        _check("u_0", u_0, -1e6, 1e6)
        return cls(k_p=_float(k_p), k_i=_float(k_i), k_d=_float(k_d), u_0=_float(u_0),
                   t_s=_float(t_s), u_min=_float(u_min), u_max=_float(u_max),
                   anti_windup=_float(1.0 if anti_windup else 0.0))


@struct.dataclass
class PIDState:
    integ: jax.Array    # [] integrator I [Hz]
    e_prev: jax.Array   # [] error at the previous sample [m/s]
    u: jax.Array        # [] held output [Hz]
    n_samples: jax.Array  # [] int32
    step: jax.Array     # [] int32, physics steps seen by pid_control


def pid_init(params: PIDParams) -> PIDState:
    """Zero integrator, no previous error, u = clip(u_0)."""
    dtype = jnp.result_type(float)
    z = jnp.zeros((), dtype)
    u0 = jnp.clip(jnp.asarray(params.u_0, dtype), params.u_min, params.u_max)
    return PIDState(integ=z, e_prev=z, u=u0, n_samples=jnp.zeros((), jnp.int32),
                    step=jnp.zeros((), jnp.int32))


def pid_step(params: PIDParams, state: PIDState, error, period=None, do_output=True):
    """One PID sample with error e [m/s]; period h [s] defaults to params.t_s (must
    then be > 0).  Returns (state, u [Hz]); with do_output False the state and u hold."""
    dtype = state.integ.dtype
    e = jnp.asarray(error, dtype)
    h = jnp.asarray(params.t_s if period is None else period, dtype)
    integ_c = state.integ + params.k_i * h * e
    deriv = jnp.where(state.n_samples > 0, params.k_d * (e - state.e_prev) / h, 0.0)
    v = params.u_0 + params.k_p * e + integ_c + deriv
    winding = ((v > params.u_max) & (e > 0)) | ((v < params.u_min) & (e < 0))
    integ = jnp.where((params.anti_windup > 0) & winding, state.integ, integ_c)
    u_new = jnp.clip(v - integ_c + integ, params.u_min, params.u_max)
    u = jnp.where(do_output, u_new, state.u)
    new = PIDState(
        integ=jnp.where(do_output, integ, state.integ),
        e_prev=jnp.where(do_output, e, state.e_prev),
        u=u,
        n_samples=state.n_samples + jnp.asarray(do_output, jnp.int32),
        step=state.step,
    )
    return new, u


def pid_control(params: PIDParams, state: PIDState, error, dt):
    """One physics step of dt [s] with zero-order hold (same semantics as
    ``mfac.mfac_control``); the sample period used is steps_per_sample * dt."""
    do = is_sampling_instant(state.step, params.t_s, dt)
    period = steps_per_sample(params.t_s, dt) * jnp.asarray(dt, state.integ.dtype)
    state, u = pid_step(params, state, error, period=period, do_output=do)
    return state.replace(step=state.step + 1), u
