"""The pectoral-flipper aquatic robot (``fishjax.physics.aquatic``, section 7.4.1) as an
``engine.Loop``: ``simulate`` runs robots from the origin for one action, on the C kernel or
``lax.scan``, and returns the IMU's observations. Built from the fish loops' pieces: the
``clock.Clock``, the ``guard`` (its limits ``guard.AQUATIC``) and ``engine.run``'s backends.

Its inputs broadcast together over any leading axes (robots x actions as ``[R, 1]`` and
``[1, A]``), not over one leading batch axis as ``batch.broadcast_batch`` does for the fish
loops: an EEA asks for every model under every action, which that layout would need
materialised by the caller."""
from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp

from .. import engine, struct, validate
from ..engine import Loop
from ..physics.aquatic import DEFAULT_DT, Action, Morphology, kinetic_energy, rhs
from ..physics.integrator import rk4_step
from ..validate import real
from .clock import Clock, split_steps
from .guard import AQUATIC, feasible


def check_clock(duration, dt, n_samples):
    """(samples, steps per sample) of a clock, or a ``ParameterError`` naming what is wrong."""
    return split_steps(duration, dt, n_samples)


@struct.dataclass
class RobotCarry:
    """The robot loop's carry: the state ``y`` [B, 8] and the peaks ``max_speed`` (m/s) and
    ``max_rate`` (the yaw rate's, rad/s)."""

    y: jax.Array
    max_speed: jax.Array
    max_rate: jax.Array


@functools.lru_cache(maxsize=32)
def robot_loop(n_samples: int, per_sample: int) -> Loop:
    """The robot's simulation as an ``engine.Loop`` over ``RobotInputs`` (batch-first): RK4
    steps of ``physics.aquatic.rhs`` per member; the IMU sampled after every ``per_sample`` steps (the
    engine samples at the start of each interval, so ``finish`` drops the t = 0 record and
    appends the final state). ``finish`` returns ``simulate``'s outputs but ``time``. The
    functions are the same for every length, so every duration shares one compiled program."""
    return Loop(init=_robot_init, step=_robot_step, sample=_robot_sample, finish=_robot_finish,
                n_records=n_samples, per_record=per_sample, kind="aquatic", finish_padded=_robot_finish_padded)


def _robot_init(p):
    zero = jnp.zeros(p.y0.shape[:1], p.y0.dtype)
    return RobotCarry(p.y0, zero, zero)


def _one_step(m, a, c, dt, k):
    y, _ = rk4_step(lambda t, yy: rhs(m, a, t, yy), k * dt, c.y, dt)
    vmax = jnp.maximum(c.max_speed, jnp.sqrt(y[3] ** 2 + y[4] ** 2))
    return RobotCarry(y, vmax, jnp.maximum(c.max_rate, jnp.abs(y[5])))


def _robot_step(p, carry, k):
    return jax.vmap(_one_step, in_axes=(0, 0, 0, 0, None))(p.morph, p.action, carry, p.clock.dt, k)


def _robot_sample(p, carry, j):
    return carry.y


def _robot_finish(p, carry, records):
    states = jnp.concatenate([jnp.moveaxis(records, 0, 1)[:, 1:], carry.y[:, None]], axis=1)  # [B, n, 8]
    return _observe(p, carry, states)


def _robot_finish_padded(p, carry, records, n_records):
    """``_robot_finish`` of records padded on axis 0: the final state at sample n_records - 1,
    the padding (zeros, or the final state) after it."""
    states = jnp.concatenate([jnp.moveaxis(records, 0, 1)[:, 1:], carry.y[:, None]], axis=1)  # [B, n_pad, 8]
    last = (jnp.arange(states.shape[1]) == n_records - 1)[None, :, None]
    return _observe(p, carry, jnp.where(last, carry.y[:, None], states))


def _observe(p, carry, states):
    ok = feasible([states], carry.max_speed, carry.max_rate, AQUATIC, (p.morph, p.action), batch_last=False)
    obs = jnp.where(ok[:, None, None], states[..., :6], jnp.nan)
    return dict(observation=obs, flipper=states[..., 6:],
                energy=kinetic_energy(obs[..., 3], obs[..., 4], obs[..., 5]), diverged=~ok)


@struct.dataclass
class RobotInputs:
    """``robot_loop``'s parameters, batch-first: ``morph``, ``action``, the initial state
    ``y0`` [B, 8] (x, y, psi, u, v, r, theta_l, theta_r) and the ``clock`` (``Clock`` leaves [B])."""

    morph: Morphology
    action: Action
    y0: jax.Array
    clock: Clock


def simulate(morph: Morphology, action: Action, flipper_angles, *, heading=0.0, velocity=(0.0, 0.0, 0.0),
             duration: float = 4.0, dt: float = DEFAULT_DT, n_samples: int = 8, backend: str | None = None):
    """Simulate robots from the origin for ``duration`` s, batched over the leading axes of
    every input (broadcast together; e.g. robots x actions as ``[R, 1]`` and ``[1, A]``).

    ``flipper_angles`` [..., 2] (rad): initial (left, right) flipper angles; ``heading``
    (rad): initial yaw; ``velocity`` [..., 3]: initial body (u m/s, v m/s, r rad/s).
    Returns dict ``observation`` [..., n_samples, 6] (the IMU's x, y m, psi rad, u, v m/s,
    r rad/s at ``t = k duration / n_samples``, k = 1..n; NaN where diverged), ``flipper``
    [..., n_samples, 2] (rad, the servos' unobserved angles), ``energy`` [..., n_samples]
    (J), ``time`` [n_samples] (s) and ``diverged`` [...] (bool: non-finite, too fast, or a
    traced parameter out of range). ``backend``: "auto" (default, or ``$FISHJAX_BACKEND``),
    "cpu-kernel" or "jax" (``fishjax.engine``), as the fish loops; traced inputs (``simulate``
    inside ``jax.jit``, as the EEA's pure-JAX plant runs it) always take the ``lax.scan`` path."""
    clock = Clock.create(duration, dt, window_start=0.0, n_records=n_samples)
    n_samples, per = clock.n_records, clock.per_record
    angles = validate.check("flipper_angles", flipper_angles, real("rad"))
    if angles is not None and (angles.ndim == 0 or angles.shape[-1] != 2):
        raise validate.ParameterError(f"flipper_angles (rad) must have a last axis of 2 (left, right), "
                                      f"got shape {angles.shape}")
    validate.check("heading", heading, real("rad"))
    vel = validate.check("velocity", velocity, real("m/s, m/s, rad/s"))
    if vel is not None and (vel.ndim == 0 or vel.shape[-1] != 3):
        raise validate.ParameterError(f"velocity must have a last axis of 3 (u, v, r), got shape {vel.shape}")
    dtype = jnp.result_type(float)
    fields = [jnp.asarray(getattr(obj, f), dtype) for obj in (morph, action) for f in type(obj)._limits]
    angles = jnp.asarray(flipper_angles, dtype)
    vel = jnp.asarray(velocity, dtype)
    heading = jnp.asarray(heading, dtype)
    shape = jnp.broadcast_shapes(*(x.shape for x in fields), angles.shape[:-1], vel.shape[:-1], heading.shape)
    inputs = _inputs(tuple(fields), angles, vel, heading, shape, clock)
    batch = math.prod(shape)
    traced = any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves((morph, action, flipper_angles, heading,
                                                                            velocity)))
    if traced:  # one jitted program (the EEA's pure-JAX plant jits it whole)
        out = _run_jax(inputs, n_samples, per)
    else:  # both backends through engine.run: on JAX one compiled loop for every duration
        out = engine.run(robot_loop(n_samples, per), jax.tree.map(jnp.asarray, inputs), batch, backend)
    out = {k: jnp.asarray(x).reshape(shape + x.shape[1:]) for k, x in out.items()}
    out["time"] = jnp.arange(1, n_samples + 1) * (per * dt)
    return out


@functools.partial(jax.jit, static_argnums=(4, 5))
def _inputs(fields, angles, vel, heading, shape, clock) -> RobotInputs:
    """Broadcast inputs flattened to one batch axis, as ``RobotInputs``."""
    flat = lambda x, core=(): jnp.broadcast_to(x, shape + core).reshape((-1,) + core)
    fields = [flat(x) for x in fields]
    n_m = len(Morphology._limits)
    z = jnp.zeros_like(fields[0])
    y0 = jnp.concatenate([jnp.stack([z, z, flat(heading)], -1), flat(vel, (3,)), flat(angles, (2,))], -1)
    return RobotInputs(Morphology(*fields[:n_m]), Action(*fields[n_m:]), y0, clock.leaves(z.shape, z.dtype))


@functools.partial(jax.jit, static_argnums=(1, 2))
def _run_jax(inputs: RobotInputs, n_samples, per):
    loop = robot_loop(n_samples, per)
    carry, records = engine.scan(loop, inputs)
    return loop.finish(inputs, carry, records)
