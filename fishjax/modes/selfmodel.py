"""The chapter-7 robotic fish as an EEA plant: self-models of its own (damaged) caudal fin.

A *model* is a fin (length, depth, Young's modulus) of ``robots.chapter7_fish``; an *action*
is an open-loop tail gait (sinusoid amplitude, frequency) swum from rest for the EEA's
``duration``; an *observation* is what the fish senses of its own swim, per window of
``duration / n_samples`` s:

- its mean speed over the window, |displacement| / window (m/s, from the IMU's position);
- its yaw wobble, the standard deviation of the heading within the window (rad).

Both are divided by ``OBSERVATION_SCALE`` (1 cm/s, 0.01 rad). The hypotheses span damage to
the chapter-7 base fin (8.0 x 2.6 cm, 3.0 GPa) and a margin beyond it: length 3-9 cm,
modulus 0.5-3.0 GPa, depth 1 cm to min(3 cm, length / 3) (the depth gene is a fraction of
that span, so every genome is a fin the slender-body model accepts: length >= 3 x depth).
Gaits: amplitude 10-40 deg (inside the servo's 55 deg), frequency 0.5-3.5 Hz (the speed
loop's range). Nothing is hidden from the models (``n_hidden = 0``: the fish starts each gait
from rest with its tail straight).

The swims run through ``modes.open_loop_swim`` on the host (the C kernel when available;
each fin at its ``stable_dt``), so the plant is not jittable.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from .. import struct
from ..search.eea import Plant
from ..units import CM, GPA
from .feasibility import MIN_ASPECT, SEGMENTS, open_loop_swim

FIN_BOUNDS = dict(length=(3.0 * CM, 9.0 * CM), depth=(1.0 * CM, 3.0 * CM), modulus=(0.5 * GPA, 3.0 * GPA))
GAIT_BOUNDS = dict(amplitude=(math.radians(10.0), math.radians(40.0)), frequency=(0.5, 3.5))
OBSERVATION_SCALE = (0.01, 0.01)  # m/s, rad
RECORD_DT = 0.05  # s, the IMU samples the windows at 20 Hz


@struct.dataclass
class FinModel:
    """A caudal fin hypothesis: length, depth (m), Young's modulus (Pa)."""

    length: object
    depth: object
    modulus: object

    def row(self) -> np.ndarray:
        """[..., 3] (length, depth, modulus) in SI units: the fin columns of a chapter-7 scenario."""
        return np.stack([np.asarray(self.length, float), np.asarray(self.depth, float),
                         np.asarray(self.modulus, float)], -1)


def _depth_span(length):
    (d_lo, d_hi) = FIN_BOUNDS["depth"]
    return d_lo, jnp.minimum(d_hi, length / MIN_ASPECT)


def observe(record, n_samples: int, record_dt: float = RECORD_DT):
    """Observations [n, n_samples, 2] (mean speed m/s, heading std rad per window) from swim
    records (leaves x, y, psi [n, R] every ``record_dt`` s, R a multiple of n_samples); NaN
    rows stay NaN. Pure JAX (differentiable, e.g. for ``gradient_fit``)."""
    x, y, psi = (jnp.asarray(record[k]) for k in ("x", "y", "psi"))
    n, R = x.shape
    if R % n_samples:
        raise ValueError(f"{R} records do not split into n_samples={n_samples} windows")
    w = R // n_samples
    start = np.arange(n_samples) * w
    end = np.minimum(start + w, R - 1)  # the last window ends at the last record
    dist = jnp.hypot(x[:, end] - x[:, start], y[:, end] - y[:, start])
    speed = dist / ((end - start) * record_dt)
    wobble = psi.reshape(n, n_samples, w).std(axis=-1)
    return jnp.stack([speed, wobble], -1)


@dataclass(frozen=True)
class FinPlant(Plant):
    """The chapter-7 fish for ``fishjax.search.EEA`` (module docstring)."""

    n_segments: int = SEGMENTS
    backend: str | None = None

    model_bounds = FIN_BOUNDS
    action_bounds = GAIT_BOUNDS
    observation_scale = OBSERVATION_SCALE
    n_hidden = 0
    jittable = False

    def decode_model(self, genes) -> FinModel:
        g = jnp.asarray(genes)
        (l_lo, l_hi), (e_lo, e_hi) = FIN_BOUNDS["length"], FIN_BOUNDS["modulus"]
        length = l_lo + (l_hi - l_lo) * g[..., 0]
        d_lo, d_hi = _depth_span(length)
        return FinModel(length, d_lo + (d_hi - d_lo) * g[..., 1], e_lo + (e_hi - e_lo) * g[..., 2])

    def encode_model(self, fin: FinModel):
        (l_lo, l_hi), (e_lo, e_hi) = FIN_BOUNDS["length"], FIN_BOUNDS["modulus"]
        length = jnp.asarray(fin.length)
        d_lo, d_hi = _depth_span(length)
        return jnp.stack([(length - l_lo) / (l_hi - l_lo), (jnp.asarray(fin.depth) - d_lo) / (d_hi - d_lo),
                          (jnp.asarray(fin.modulus) - e_lo) / (e_hi - e_lo)], -1)

    def simulate(self, model_genes, action_genes, hidden, headings, *, duration, dt, n_samples):
        fin = self.decode_model(np.clip(np.asarray(model_genes, float), 0.0, 1.0))
        g = np.clip(np.asarray(action_genes, float), 0.0, 1.0)
        (a_lo, a_hi), (f_lo, f_hi) = GAIT_BOUNDS["amplitude"], GAIT_BOUNDS["frequency"]
        swim = open_loop_swim(fin.length, fin.depth, fin.modulus, a_lo + (a_hi - a_lo) * g[:, 0],
                              f_lo + (f_hi - f_lo) * g[:, 1], duration=duration, window=duration, dt=dt,
                              n_segments=self.n_segments, record_dt=RECORD_DT, backend=self.backend)
        return jnp.asarray(observe(swim["record"], n_samples), jnp.float32)  # NaN where a swim never ran

    def check_clock(self, duration, dt, n_samples):
        from ..loops.clock import record_steps

        if not (isinstance(n_samples, (int, np.integer)) and n_samples >= 1):
            raise ValueError(f"n_samples must be an integer >= 1, got {n_samples!r}")
        R, _ = record_steps(duration, dt, RECORD_DT)
        if R % n_samples or R // n_samples < 2:
            raise ValueError(f"duration={duration} s ({R} records of {RECORD_DT} s) must split into "
                             f"n_samples={n_samples} windows of at least 2 records")


FIN = FinPlant()


def fin_eea(**kw):
    """``EEA`` on ``FIN`` with the fish's clock (6 s gaits, 2 ms RK4, six 1 s windows) and the
    text's GA sizes unless ``kw`` overrides them."""
    from ..search.eea import EEA

    settings = dict(duration=6.0, dt=2e-3, n_samples=6, plant=FIN) | kw
    return EEA(**settings)


def predict_jax(genes, actions, *, duration=6.0, dt=2e-3, n_samples=6, n_segments=SEGMENTS):
    """Observations [n, n_samples, 2] of fin models ``genes`` [n, 3] doing gaits ``actions``
    [n, 2] (genes), on the pure-JAX path at a fixed ``dt`` (differentiable; the EEA's plant
    runs each fin at its ``stable_dt`` on the C kernel instead)."""
    from .. import robots
    from ..control.signals import Sinusoid
    from ..loops.batch import batch_last, broadcast_batch
    from ..loops.swim import simulate

    fin = FIN.decode_model(jnp.clip(genes, 0.0, 1.0))
    g = jnp.clip(actions, 0.0, 1.0)
    (a_lo, a_hi), (f_lo, f_hi) = GAIT_BOUNDS["amplitude"], GAIT_BOUNDS["frequency"]
    fish = robots.chapter7_fish(fin.length, fin.depth, fin.modulus, n_segments)
    (fish,), _, _ = broadcast_batch(fish)
    out = simulate(batch_last(fish),
                   Sinusoid(a_lo + (a_hi - a_lo) * g[:, 0], f_lo + (f_hi - f_lo) * g[:, 1]), duration, dt=dt,
                   record_dt=RECORD_DT)
    rec = {k: out["record"][k].T for k in ("x", "y", "psi")}
    return observe(rec, n_samples)


def gradient_fit(actions, observed, *, starts=8, steps=40, learning_rate=0.05, key=None, **clock):
    """Gradient self-model: fit fin genes to recorded experiments (``actions`` [E, 2] gait
    genes, ``observed`` [E, S, 2]) by Adam on the mean ``eea.observation_error`` (scaled by
    ``OBSERVATION_SCALE``), from ``starts`` random starts in one vmapped call. The genes are
    the sigmoid of free parameters. Returns dict(genes [starts, 3], loss [steps + 1, starts],
    best [3], fish_seconds (forward swims x duration; a gradient costs about 3 of them))."""
    import optax

    from ..search.eea import observation_error

    key = jax.random.key(0) if key is None else key
    E = actions.shape[0]
    duration = clock.get("duration", 6.0)
    opt = optax.adam(learning_rate)

    def loss(theta):
        pred = predict_jax(jax.nn.sigmoid(theta)[None].repeat(E, 0), actions, **clock)
        return jnp.mean(observation_error(pred, observed, OBSERVATION_SCALE))

    value_and_grad = jax.vmap(jax.value_and_grad(loss))

    @jax.jit
    def step(theta, state):
        v, g = value_and_grad(theta)
        g = jnp.where(jnp.isfinite(g), g, 0.0)  # a diverged swim contributes no direction
        updates, state = opt.update(g, state, theta)
        return optax.apply_updates(theta, updates), state, v

    theta = jax.random.normal(key, (starts, 3))
    state = opt.init(theta)
    losses = []
    for _ in range(steps):
        theta, state, v = step(theta, state)
        losses.append(np.asarray(v))
    final = np.asarray(jax.vmap(loss)(theta))
    losses.append(final)
    genes = np.asarray(jax.nn.sigmoid(theta))
    best = genes[int(np.nanargmin(np.where(np.isfinite(final), final, np.inf)))]
    return dict(genes=genes, loss=np.asarray(losses), best=best,
                fish_seconds=float((steps + 1) * starts * E * duration))
