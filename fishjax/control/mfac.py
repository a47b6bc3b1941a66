"""Model-free adaptive control (MFAC) as pure JAX functions.

Cheng's MFA controller of dissertation chapter 6 (eqs 6.1-6.6, update laws 6.24-6.25)
and the chapter-7 variant of Table 7.1 (separate output / weight update periods and a
sensitivity S_f estimated online from two parameters alpha, beta).  See docs/control.md.

Units inside code: error e in m/s (simulator units), e_b in m/s, periods in s, the
output u is a tail-beat frequency in Hz, clipped to [f_min, f_max].

Public API
----------
- ``MFACParams`` (``create``, ``typical``), ``MFACState``
- ``mfac_init(key, params, max_inputs=8, max_hidden=8, scale=0.1)``
- ``mfac_step(params, state, error, do_output=True, do_weights=True) -> (state, u)``
  one *sample* of the controller;
- ``mfac_control(params, state, error, dt) -> (state, u)`` one *physics* step with
  sample-and-hold (call it inside ``lax.scan`` at the simulator's dt);
- ``decode_ch6(genes)`` ([..., 5] in [0, 1]) and ``decode_ch7(genes)`` ([..., 9]);
- ``steps_per_sample(period, dt)``, ``is_sampling_instant(step, period, dt)``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import struct, validate

CM = 0.01  # m per cm

#: Sensitivity estimate phi starts here, and is reset here when it leaves (phi_min, inf).
PHI0 = 1.0
PHI_MIN = 1e-3

#: Valid ranges checked by ``MFACParams.create`` (SI units; e_b 5-50 cm/s of Table 6.1).
#: T_s, K_c, eta, N and e_b are Table 6.1; chapter 7 reuses them for T_out, T_wt, N_I,
#: N_H and E_B.  alpha and beta are our choice (Table 7.1 gives no ranges).
RANGES = {
    "k_c": (0.1, 4.0),
    "e_b": (5.0 * CM, 50.0 * CM),
    "eta": (0.1, 4.0),
    "n_inputs": (1, 8),
    "n_hidden": (1, 8),
    "t_out": (0.0, 0.17),
    "t_wt": (0.0, 0.17),
    "alpha": (1e-4, 1.0),
    "beta": (0.0, 1.0),
}
_UNITS = {"k_c": "Hz per m/s", "e_b": "m/s", "t_out": "s", "t_wt": "s", "f_min": "Hz", "f_max": "Hz"}


def _float(x):
    return jnp.asarray(x, dtype=jnp.result_type(float))


def _check(name, value, lo, hi, integer=False):
    """One concrete scalar in [lo, hi] (an integer if ``integer``), as a float; raises a
    ValueError naming ``name``, its unit and the range (``fishjax.validate``)."""
    rng = validate.Range(_UNITS.get(name, ""), lo, hi, integer=integer)
    arr = validate.check(name, value, rng, scalar=True)
    if arr is None:
        raise validate.ParameterTypeError(f"{name} must be a concrete number (a Python value), got {value!r}")
    return float(arr.reshape(()))


@struct.dataclass
class MFACParams:
    """MFAC parameters (all array leaves, so a batch of them can be vmapped).

    k_c: controller gain [Hz per (m/s)];  e_b: error bound for normalisation [m/s];
    eta: learning rate;  n_inputs / n_hidden: active sizes N_I, N_H (int32);
    t_out / t_wt: output / weight update periods [s] (0 = every physics step; chapter 6
    has t_out = t_wt = T_s);  alpha, beta: sensitivity estimator (beta = 0 gives the
    chapter-6 constant S_f = 1);  f_min, f_max: actuator frequency limits [Hz];
    anti_windup: 1.0 skips the weight update while u is saturated and the error pushes it
    further into the limit (conditional integration; ours, not the dissertation's), 0.0 off.
    """

    k_c: jax.Array
    e_b: jax.Array
    eta: jax.Array
    n_inputs: jax.Array
    n_hidden: jax.Array
    t_out: jax.Array
    t_wt: jax.Array
    alpha: jax.Array
    beta: jax.Array
    f_min: jax.Array
    f_max: jax.Array
    anti_windup: jax.Array

    @classmethod
    def create(
        cls,
        *,
        k_c=1.0,
        e_b=0.15,
        eta=0.8,
        n_inputs=3,
        n_hidden=None,
        t_out=0.1,
        t_wt=None,
        alpha=1.0,
        beta=0.0,
        f_min=0.0,
        f_max=3.5,
        anti_windup=False,
    ) -> "MFACParams":
        """Validated constructor (Python values only; raises ValueError naming the
        parameter and its range).  e_b in m/s.  n_hidden defaults to n_inputs and t_wt
        to t_out (the chapter-6 single N and single T_s)."""
        n_hidden = n_inputs if n_hidden is None else n_hidden
        t_wt = t_out if t_wt is None else t_wt
        vals = dict(k_c=k_c, e_b=e_b, eta=eta, n_inputs=n_inputs, n_hidden=n_hidden,
                    t_out=t_out, t_wt=t_wt, alpha=alpha, beta=beta)
        for name, v in vals.items():
            lo, hi = RANGES[name]
            vals[name] = _check(name, v, lo, hi, integer=name.startswith("n_"))
        f_max = _check("f_max", f_max, 1e-6, 1e3)
        f_min = _check("f_min", f_min, 0.0, f_max)
        if not isinstance(anti_windup, (bool, np.bool_)) and anti_windup not in (0, 1):
            raise validate.ParameterTypeError(f"anti_windup must be True or False, got {anti_windup!r}")
        return cls(
            k_c=_float(vals["k_c"]), e_b=_float(vals["e_b"]), eta=_float(vals["eta"]),
            n_inputs=jnp.asarray(int(vals["n_inputs"]), jnp.int32),
            n_hidden=jnp.asarray(int(vals["n_hidden"]), jnp.int32),
            t_out=_float(vals["t_out"]), t_wt=_float(vals["t_wt"]),
            alpha=_float(vals["alpha"]), beta=_float(vals["beta"]),
            f_min=_float(f_min), f_max=_float(f_max), anti_windup=_float(1.0 if anti_windup else 0.0),
        )

    @classmethod
    def typical(cls, f_max=3.5) -> "MFACParams":
        """Table 6.1 typical values: T_s 0.1 s, e_b 15 cm/s, N 3, K_c 1.0, eta 0.8."""
        return cls.create(k_c=1.0, e_b=0.15, eta=0.8, n_inputs=3, t_out=0.1, f_max=f_max)


@struct.dataclass
class MFACState:
    """Controller state.  Weight buffers have the static maximum sizes [I_max, H_max];
    entries outside the active N_I x N_H block are masked (and kept at zero)."""

    w: jax.Array        # [I, H] input->hidden weights w_ij
    b: jax.Array        # [H] hidden biases (fixed; not adapted by 6.24-6.25)
    h: jax.Array        # [H] hidden->output weights h_j
    b_o: jax.Array      # [] output bias (fixed)
    delay: jax.Array    # [I] normalised errors E_1..E_I (E_1 newest)
    u: jax.Array        # [] held (applied, clipped) output [Hz]
    phi: jax.Array      # [] sensitivity estimate S_f (stays PHI0 when beta = 0)
    e_prev: jax.Array   # [] error at the previous weight update [m/s]
    u_prev: jax.Array   # [] applied u at the previous weight update [Hz]
    n_updates: jax.Array  # [] int32, weight updates done so far
    step: jax.Array     # [] int32, physics steps seen by mfac_control


def _masks(params, n_in, n_hid, dtype):
    mi = (jnp.arange(n_in) < params.n_inputs).astype(dtype)
    mh = (jnp.arange(n_hid) < params.n_hidden).astype(dtype)
    return mi, mh


def mfac_init(key, params: MFACParams, max_inputs: int = 8, max_hidden: int = 8,
              scale: float = 0.1) -> MFACState:
    """Initial state: w, b, h ~ U(-scale, scale) on the active block, zero elsewhere;
    output bias 0; empty delay line; u = f_min.  ``scale=0`` gives all-zero weights
    (which makes the hidden units identical forever, see docs/control.md)."""
    for name, size in (("n_inputs", max_inputs), ("n_hidden", max_hidden)):
        n = getattr(params, name)
        if not isinstance(n, jax.core.Tracer) and int(jnp.max(n)) > size:
            raise ValueError(f"{name} must be <= the buffer size {size}, got {int(jnp.max(n))}")
    dtype = jnp.result_type(float)
    kw, kb, kh = jax.random.split(key, 3)
    mi, mh = _masks(params, max_inputs, max_hidden, dtype)
    uni = lambda k, shape: jax.random.uniform(k, shape, dtype, -1.0, 1.0) * scale
    zero = jnp.zeros((), dtype)
    return MFACState(
        w=uni(kw, (max_inputs, max_hidden)) * mi[:, None] * mh[None, :],
        b=uni(kb, (max_hidden,)) * mh,
        h=uni(kh, (max_hidden,)) * mh,
        b_o=zero,
        delay=jnp.zeros((max_inputs,), dtype),
        u=jnp.asarray(params.f_min, dtype),
        phi=jnp.asarray(PHI0, dtype),
        e_prev=zero,
        u_prev=zero,
        n_updates=jnp.zeros((), jnp.int32),
        step=jnp.zeros((), jnp.int32),
    )


def mfac_step(params: MFACParams, state: MFACState, error, do_output=True,
              do_weights=True):
    """One controller sample.  error: e = r - y [m/s].  Returns (state, u [Hz]).

    do_output: shift the delay line, activate the ANN and emit a new u (else hold u).
    do_weights: apply the update laws 6.24-6.25 (and the sensitivity estimator).
    Both may be traced booleans.  Chapter 6: both True at every sample."""
    dtype = state.w.dtype
    e = jnp.asarray(error, dtype)
    n_in, n_hid = state.w.shape
    mi, mh = _masks(params, n_in, n_hid, dtype)

    # Delay line of normalised errors E_i = clip(e / e_b, -1, 1), newest first.
    e_norm = jnp.clip(e / params.e_b, -1.0, 1.0)
    shifted = jnp.concatenate([e_norm[None], state.delay[:-1]]) * mi
    delay = jnp.where(do_output, shifted, state.delay)

    # Forward pass, eqs 6.1-6.6 (masked units contribute nothing).
    p = jnp.sum(state.w * delay[:, None], axis=0) + state.b          # 6.1
    q = jax.nn.sigmoid(p) * mh                                       # 6.2-6.3
    o = jnp.sum(state.h * q) + state.b_o                             # 6.5
    raw = params.k_c * (o + e)                                       # 6.6
    u_new = jnp.clip(raw, params.f_min, params.f_max)                # + saturation
    u = jnp.where(do_output, u_new, state.u)
    winding = ((raw <= params.f_min) & (e < 0)) | ((raw >= params.f_max) & (e > 0))
    do_weights = do_weights & ~((params.anti_windup > 0) & winding)

    # Sensitivity S_f: Hou-style projection estimate of the normalised pseudo-partial
    # derivative dy/du from the last increments; beta = 0 keeps S_f = PHI0 = 1 exactly.
    dy = -(e - state.e_prev) / params.e_b       # dy = -de (reference ~ constant)
    du = (state.u - state.u_prev) / params.f_max  # applied u during the last interval
    phi = state.phi + params.beta * du * (dy - state.phi * du) / (params.alpha + du * du)
    phi = jnp.where(jnp.isfinite(phi) & (phi > PHI_MIN), phi, PHI0)
    phi = jnp.where(state.n_updates > 0, phi, state.phi)
    s_f = phi

    # Update laws 6.24-6.25.  The printed Delta is eta * dE_s/dw (eq 6.8), so descent is
    # w(n+1) = w(n) - Delta w(n).  sum_k h_k runs over active hidden units only.
    g = params.eta * params.k_c * s_f * e
    sum_h = jnp.sum(state.h * mh)
    d_w = -g * (q * (1.0 - q))[None, :] * delay[:, None] * sum_h     # 6.24
    d_h = -g * q                                                     # 6.25
    w = jnp.where(do_weights, state.w - d_w * mi[:, None] * mh[None, :], state.w)
    h = jnp.where(do_weights, state.h - d_h * mh, state.h)

    new = state.replace(
        w=w, h=h, delay=delay, u=u,
        phi=jnp.where(do_weights, phi, state.phi),
        e_prev=jnp.where(do_weights, e, state.e_prev),
        u_prev=jnp.where(do_weights, state.u, state.u_prev),
        n_updates=state.n_updates + jnp.asarray(do_weights, jnp.int32),
    )
    return new, u


def steps_per_sample(period, dt):
    """Physics steps per controller sample: max(1, round(period / dt)).  A period of 0
    means every physics step; other periods are rounded to a multiple of dt."""
    return jnp.maximum(1, jnp.round(jnp.asarray(period) / dt)).astype(jnp.int32)


def is_sampling_instant(step, period, dt):
    """True at physics steps 0, n, 2n, ... with n = steps_per_sample(period, dt)."""
    return jnp.asarray(step, jnp.int32) % steps_per_sample(period, dt) == 0


def mfac_control(params: MFACParams, state: MFACState, error, dt):
    """One physics step of dt [s] with zero-order hold: the ANN output is recomputed at
    multiples of t_out, the weights updated at multiples of t_wt, u held in between.
    Returns (state, u [Hz]) where u is the frequency to apply during this step."""
    do_out = is_sampling_instant(state.step, params.t_out, dt)
    do_wt = is_sampling_instant(state.step, params.t_wt, dt)
    state, u = mfac_step(params, state, error, do_out, do_wt)
    return state.replace(step=state.step + 1), u


# ---------------------------------------------------------------- gene decoders
def _genes(genes, d):
    g = validate.as_real("genes", genes)  # None when traced
    if g is not None:
        if g.ndim == 0 or g.shape[-1] != d:
            raise validate.ParameterError(f"genes must have shape [..., {d}], got {g.shape}")
        if not np.all(np.isfinite(g)) or np.any((g < 0) | (g > 1)):
            raise validate.ParameterError(f"genes must be finite and in [0, 1], got {g}")
    g = jnp.clip(jnp.asarray(genes, jnp.result_type(float)), 0.0, 1.0)
    return [g[..., i] for i in range(d)]


def _lin(g, name):
    lo, hi = RANGES[name]
    return lo + g * (hi - lo)


def _log(g, name):
    lo, hi = RANGES[name]
    return jnp.exp(math.log(lo) + g * (math.log(hi) - math.log(lo)))


def _int(g, name):
    lo, hi = RANGES[name]  # equal-width bins: [0,1/8) -> 1, ..., [7/8,1] -> 8
    return jnp.clip(jnp.floor(g * (hi - lo + 1)) + lo, lo, hi).astype(jnp.int32)


def _full(like, v):
    return jnp.full(like.shape, v, like.dtype)


def decode_ch6(genes, f_max=3.5, t_s_min=0.0) -> MFACParams:
    """Genes [..., 5] in [0, 1] -> MFACParams over Table 6.1 ranges, order
    (T_s, e_b, N, K_c, eta); linear maps, N in equal-width bins 1..8 used for both N_I
    and N_H, t_wt = t_out = T_s, beta = 0 (S_f = 1).  Traceable.

    ``t_s_min`` (s) floors the control period: T_s maps onto [t_s_min, 0.17] (Table 6.1:
    [0, 0.17]). A period below the integration step samples every step, a controller no
    microcontroller runs; chapter 6 floors it at its 2 ms step (``T_S_MIN``)."""
    if not 0.0 <= float(t_s_min) < RANGES["t_out"][1]:
        raise ValueError(f"t_s_min (s) must be in [0, {RANGES['t_out'][1]}), got {t_s_min}")
    g_ts, g_eb, g_n, g_kc, g_eta = _genes(genes, 5)
    n = _int(g_n, "n_inputs")
    t_s = t_s_min + g_ts * (RANGES["t_out"][1] - t_s_min)
    return MFACParams(
        k_c=_lin(g_kc, "k_c"), e_b=_lin(g_eb, "e_b"), eta=_lin(g_eta, "eta"),
        n_inputs=n, n_hidden=n, t_out=t_s, t_wt=t_s,
        alpha=_full(g_ts, 1.0), beta=_full(g_ts, 0.0), f_min=_full(g_ts, 0.0),
        f_max=_full(g_ts, f_max), anti_windup=_full(g_ts, 0.0),
    )


def decode_ch7(genes, f_max=3.5) -> MFACParams:
    """Genes [..., 9] in [0, 1] -> MFACParams, Table 7.1 order
    (K_c, N_I, N_H, E_B, eta, T_out, T_wt, alpha, beta).  Ranges as ``RANGES``; alpha is
    log-uniform on [1e-4, 1], beta linear on [0, 1], the rest linear / integer bins."""
    g = _genes(genes, 9)
    return MFACParams(
        k_c=_lin(g[0], "k_c"), n_inputs=_int(g[1], "n_inputs"),
        n_hidden=_int(g[2], "n_hidden"), e_b=_lin(g[3], "e_b"), eta=_lin(g[4], "eta"),
        t_out=_lin(g[5], "t_out"), t_wt=_lin(g[6], "t_wt"), alpha=_log(g[7], "alpha"),
        beta=_lin(g[8], "beta"), f_min=_full(g[0], 0.0), f_max=_full(g[0], f_max),
        anti_windup=_full(g[0], 0.0),
    )
