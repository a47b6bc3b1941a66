"""Two-input two-output control of speed and heading (beyond the dissertation; section 8.5
proposes it): a compact-form MIMO MFAC and a pair of PIDs, with one step interface.

Channels: output y = (surge speed [m/s], heading [rad]); input u = (tail-beat frequency [Hz],
turn command [rad]). The turn command is the tail's bias with its sign flipped (a positive
bias turns the fish clockwise, so ``bias = -turn`` makes a positive turn command raise the
heading); both channels then have a positive gain.

**MIMO MFAC, compact-form dynamic linearisation** (Hou & Jin, *Model Free Adaptive Control:
Theory and Applications*, CRC Press 2013, ch. 4.2 (CFDL-MFAC, MIMO); Hou & Jin, IEEE Trans.
Neural Networks 22(12), 2011). Near each sample the plant is taken as
``dy(k+1) = Phi(k) du(k)`` with a 2 x 2 pseudo-Jacobian ``Phi`` estimated online, in units
normalised by ``y_scale`` and ``u_scale``:

    Phi(k) = Phi(k-1) + eta (dy(k) - Phi(k-1) du(k-1)) du(k-1)^T / (mu + |du(k-1)|^2)
    reset Phi(k) = Phi(1) when a diagonal entry falls below ``b`` or changes sign
    u(k) = u(k-1) + rho * Phi(k)^T (y*(k) - y(k)) / (lam + |Phi(k)|_F^2)     (rho per channel)

with u clipped to [u_min, u_max]. Heading differences and errors are wrapped to (-pi, pi].
The 2 x 2 algebra is written out entry by entry (elementwise: the C kernel lowers it).

**PID pair**: ``fishjax.control.pid`` on each channel (speed error -> frequency, heading error
-> turn command), vmapped over the channel axis.

``control.closed_loop.MIMOMFAC`` and ``PIDPair`` are the two as closed-loop controllers
(init / step, one physics step with sample-and-hold, as ``mfac_control``);
``control.closed_loop.mimo_init(kind, params)`` starts one from that registry.
"""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import struct
from .mfac import _check, _float
from .pid import PIDParams, pid_init

#: u limits: frequency 0-3.5 Hz (the speed loop's range), turn command +-20 deg of bias.
U_MIN, U_MAX = (0.0, -math.radians(20.0)), (3.5, math.radians(20.0))
#: normalising scales: 10 cm/s and 1 rad of output, 1 Hz and 0.1 rad of input.
Y_SCALE, U_SCALE = (0.1, 1.0), (1.0, 0.1)


def wrap(angle):
    """Angle(s) wrapped to (-pi, pi] (rad)."""
    return jnp.pi - jnp.mod(jnp.pi - angle, 2 * jnp.pi)


@struct.dataclass
class MIMOMFACParams:
    """eta: Phi step (0, 2]; mu: > 0, regularises the Phi update; rho: [2] control step
    factors (0, 1]; lam: > 0, penalises large control changes; phi0: [2, 2] initial (and
    reset) Phi, normalised units; b: reset threshold of Phi's diagonal; t_s: sample period
    [s] (0 = every physics step); u_min, u_max: [2] limits (Hz, rad); y_scale, u_scale: [2]
    normalising scales (m/s, rad; Hz, rad)."""

    eta: jax.Array
    mu: jax.Array
    rho: jax.Array = struct.field(metadata={"rank": 1})
    lam: jax.Array
    phi0: jax.Array = struct.field(metadata={"rank": 2})
    b: jax.Array
    t_s: jax.Array
    u_min: jax.Array = struct.field(metadata={"rank": 1})
    u_max: jax.Array = struct.field(metadata={"rank": 1})
    y_scale: jax.Array = struct.field(metadata={"rank": 1})
    u_scale: jax.Array = struct.field(metadata={"rank": 1})

    @classmethod
    def create(cls, *, eta=0.5, mu=1.0, rho=(0.5, 0.5), lam=1.0, phi0=((0.5, 0.0), (0.0, 0.5)), b=1e-3, t_s=0.1,
               u_min=U_MIN, u_max=U_MAX, y_scale=Y_SCALE, u_scale=U_SCALE) -> "MIMOMFACParams":
        """Validated constructor; a ValueError names the parameter and its range."""
        _check("eta", eta, 1e-6, 2.0)
        _check("mu", mu, 1e-9, 1e6)
        _check("lam", lam, 1e-9, 1e6)
        _check("b", b, 0.0, 1e3)
        _check("t_s", t_s, 0.0, 10.0)
        for i in range(2):
            _check(f"rho[{i}]", rho[i], 1e-6, 1.0)
            _check(f"y_scale[{i}]", y_scale[i], 1e-9, 1e6)
            _check(f"u_scale[{i}]", u_scale[i], 1e-9, 1e6)
            _check(f"u_max[{i}]", u_max[i], -1e6, 1e6)
            _check(f"u_min[{i}]", u_min[i], -1e6, float(u_max[i]))
            _check(f"phi0[{i}][{i}]", phi0[i][i], 1e-6, 1e6)  # a positive gain on each channel
        return cls(eta=_float(eta), mu=_float(mu), rho=_float(rho), lam=_float(lam), phi0=_float(phi0), b=_float(b),
                   t_s=_float(t_s), u_min=_float(u_min), u_max=_float(u_max), y_scale=_float(y_scale),
                   u_scale=_float(u_scale))


@struct.dataclass
class MIMOMFACState:
    phi: jax.Array = struct.field(metadata={"rank": 2})  # [2, 2] pseudo-Jacobian (normalised)
    u: jax.Array = struct.field(metadata={"rank": 1})  # [2] held output (Hz, rad)
    y_prev: jax.Array = struct.field(metadata={"rank": 1})  # [2] output at the previous sample (m/s, rad)
    du: jax.Array = struct.field(metadata={"rank": 1})  # [2] last normalised input change
    n_samples: jax.Array  # [] int32
    step: jax.Array  # [] int32, physics steps seen


def mimo_mfac_init(params: MIMOMFACParams, u0=(0.0, 0.0)) -> MIMOMFACState:
    dtype = jnp.result_type(float)
    u = jnp.clip(jnp.asarray(u0, dtype), params.u_min, params.u_max)
    z = jnp.zeros((2,), dtype)
    return MIMOMFACState(phi=jnp.asarray(params.phi0, dtype), u=u, y_prev=z, du=z,
                         n_samples=jnp.zeros((), jnp.int32), step=jnp.zeros((), jnp.int32))


def mimo_mfac_step(params: MIMOMFACParams, state: MIMOMFACState, y, r, do_output=True):
    """One sample with output y [2] and reference r [2] (m/s, rad); returns (state, u [2])."""
    dtype = state.u.dtype
    y, r = jnp.asarray(y, dtype), jnp.asarray(r, dtype)
    ys, us = params.y_scale, params.u_scale
    dy = jnp.stack([y[0] - state.y_prev[0], wrap(y[1] - state.y_prev[1])]) / ys
    e = jnp.stack([r[0] - y[0], wrap(r[1] - y[1])]) / ys
    (p11, p12), (p21, p22) = state.phi[0], state.phi[1]
    du1, du2 = state.du[0], state.du[1]
    denom = params.mu + du1 * du1 + du2 * du2
    g1 = params.eta * (dy[0] - (p11 * du1 + p12 * du2)) / denom  # row 1 innovation
    g2 = params.eta * (dy[1] - (p21 * du1 + p22 * du2)) / denom
    learn = state.n_samples > 0
    q11, q12 = jnp.where(learn, p11 + g1 * du1, p11), jnp.where(learn, p12 + g1 * du2, p12)
    q21, q22 = jnp.where(learn, p21 + g2 * du1, p21), jnp.where(learn, p22 + g2 * du2, p22)
    f11, f22 = params.phi0[0, 0], params.phi0[1, 1]
    reset = (jnp.abs(q11) < params.b) | (jnp.abs(q22) < params.b) | (jnp.sign(q11) != jnp.sign(f11)) | (
        jnp.sign(q22) != jnp.sign(f22))
    phi = jnp.where(reset, params.phi0, jnp.stack([jnp.stack([q11, q12]), jnp.stack([q21, q22])]))
    (p11, p12), (p21, p22) = phi[0], phi[1]
    norm = params.lam + p11 * p11 + p12 * p12 + p21 * p21 + p22 * p22
    step = params.rho * jnp.stack([p11 * e[0] + p21 * e[1], p12 * e[0] + p22 * e[1]]) / norm  # rho Phi^T e
    u_new = jnp.clip(state.u + step * us, params.u_min, params.u_max)
    u = jnp.where(do_output, u_new, state.u)
    new = MIMOMFACState(
        phi=jnp.where(do_output, phi, state.phi), u=u, y_prev=jnp.where(do_output, y, state.y_prev),
        du=jnp.where(do_output, (u_new - state.u) / us, state.du),
        n_samples=state.n_samples + jnp.asarray(do_output, jnp.int32), step=state.step)
    return new, u


@struct.dataclass
class PIDPair:
    """Two PIDs: ``speed`` (m/s -> Hz) and ``heading`` (rad -> rad of turn command)."""

    speed: PIDParams
    heading: PIDParams


def pid_pair(*, k_p=(10.0, 1.0), k_i=(5.0, 0.0), k_d=(0.0, 0.5), t_s=0.1, u_min=U_MIN, u_max=U_MAX) -> PIDPair:
    """The PID baseline: gains (speed, heading) in Hz/(m/s) and rad/rad (k_i per s, k_d s)."""
    ps = [PIDParams.create(k_p=k_p[i], k_i=k_i[i], k_d=k_d[i], t_s=t_s, u_min=u_min[i], u_max=u_max[i])
          for i in range(2)]
    return PIDPair(*ps)


def pid_pair_init(params: PIDPair) -> PIDPair:
    return PIDPair(pid_init(params.speed), pid_init(params.heading))


#: MIMO MFAC genes in [0, 1] (our ranges): name -> (low, high, log-uniform?)
GENES = {"eta": (0.01, 1.0, True), "mu": (0.01, 10.0, True), "rho_speed": (0.05, 1.0, False),
         "rho_heading": (0.05, 1.0, False), "lam": (0.01, 10.0, True), "phi0_speed": (0.05, 5.0, True),
         "phi0_heading": (0.05, 5.0, True), "t_s": (0.02, 0.2, False)}


def decode_mimo(genes) -> MIMOMFACParams:
    """Genes [..., 8] in [0, 1] -> ``MIMOMFACParams`` (``GENES`` order and ranges; batched)."""
    g = jnp.clip(jnp.asarray(genes, jnp.result_type(float)), 0.0, 1.0)
    if g.shape[-1] != len(GENES):
        raise ValueError(f"MIMO MFAC genes must have a last axis of {len(GENES)} {tuple(GENES)}, got {g.shape}")
    v = {}
    for j, (name, (lo, hi, log)) in enumerate(GENES.items()):
        v[name] = lo * (hi / lo) ** g[..., j] if log else lo + (hi - lo) * g[..., j]
    batch = g.shape[:-1]
    full = lambda x: jnp.broadcast_to(jnp.asarray(x, g.dtype), batch + np.shape(x))
    zero = jnp.zeros(batch, g.dtype)
    phi0 = jnp.stack([jnp.stack([v["phi0_speed"], zero], -1), jnp.stack([zero, v["phi0_heading"]], -1)], -2)
    return MIMOMFACParams(eta=v["eta"], mu=v["mu"], rho=jnp.stack([v["rho_speed"], v["rho_heading"]], -1),
                          lam=v["lam"], phi0=phi0, b=full(1e-3), t_s=v["t_s"], u_min=full(U_MIN), u_max=full(U_MAX),
                          y_scale=full(Y_SCALE), u_scale=full(U_SCALE))
