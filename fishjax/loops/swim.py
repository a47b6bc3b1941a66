"""The open-loop swim: a fish driven by an open-loop controller, as an ``engine.Loop``;
``evaluate`` (the one-call batch entry) and ``simulate`` (one robot or a batch-last batch,
``lax.scan``).

The scan carries the state and a handful of running integrals over the evaluation window
(so memory does not grow with the horizon) and records a decimated trajectory for plots and
turning-radius fits. ``evaluate`` broadcasts any leaf of the fish or controller to a common
leading batch axis; on the JAX path the batch is split into equal parts, one per device
(``engine.across_devices``), on the C-kernel path it runs in one call threaded over the
cores; very large batches run in equal chunks so memory stays bounded.
"""
from __future__ import annotations

import dataclasses
import functools
from typing import Any, Sequence

import jax
import jax.numpy as jnp

from .. import engine, struct
from ..control.signals import Controller
from ..engine import Loop, scan
from ..metrics import record_times, summarize
from ..physics.articulated import dynamics
from ..physics.integrator import default_dt, default_step, rk4_step, warn_if_unstable
from ..physics.model import Fish
from .batch import batch_last, broadcast_batch, by_step, members
from .clock import Clock, seconds
from .guard import FISH, feasible


@struct.dataclass
class FishState:
    """The integrated state of a fish loop, components first: ``q`` (3 + N, ...) (m, m, rad,
    rad...), ``qd`` its rates, ``drive`` the open-loop controller's state (swim) or the NCO
    phase (rad, the closed loops)."""

    q: jax.Array
    qd: jax.Array
    drive: jax.Array


@struct.dataclass
class SwimInputs:
    """The open-loop swim's parameters: the ``fish``, the open-loop ``controller``, the
    ``initial_speed`` (m/s) and the ``clock`` (``loops.clock.Clock`` leaves)."""

    fish: Fish
    controller: Controller
    initial_speed: jax.Array
    clock: Clock


@struct.dataclass
class SwimSums:
    """The swim's running integrals over the window (fields in pytree-leaf order): works (J),
    ``fin_impulse`` (N s, (2, ...)), ``force_velocity`` (integral of F_fin V^T, N m, (2, 2, ...)),
    ``path_length`` (m) and the peaks ``max_rate`` (rad/s) and ``max_speed`` (m/s) over the swim."""

    actuator_abs_work: jax.Array
    actuator_work: jax.Array
    fin_impulse: jax.Array
    force_velocity: jax.Array
    max_rate: jax.Array
    max_speed: jax.Array
    path_length: jax.Array
    water_work: jax.Array


@struct.dataclass
class SwimCarry:
    """The swim's carry: the ``state``, the ``sums`` and the pose (x, y m, psi rad) at the
    window's start ``pose_start``."""

    state: FishState
    sums: SwimSums
    pose_start: jax.Array


def swim_loop(duration: float, dt: float, window_start, record_dt: float, anchored: bool, integrator: str,
              record_shape: bool = False):
    """The open-loop swim as an ``engine.Loop`` and its ``Clock``: returns ``(loop, clock)``.

    The loop runs over ``SwimInputs`` (batch-first; the functions see them batch-last) whose
    ``clock`` holds the time step, the window and the record spacing as leaves, so swims of
    any duration share one compiled step. ``finish`` gives ``metrics.summarize`` of the raw
    result plus ``record`` (batch, samples); ``record_shape`` adds the fish's shape to it
    (``shape_record``)."""
    clock = Clock.create(duration, dt, record_dt, window_start=window_start)
    return _swim_loop(clock.n_records, clock.per_record, anchored, integrator, bool(record_shape)), clock


@functools.lru_cache(maxsize=64)
def _swim_loop(n_records, per_record, anchored, integrator, record_shape=False):
    if integrator not in ("rk4", "euler"):
        raise ValueError(f"integrator must be 'rk4' or 'euler', got {integrator!r}")
    sample = _sample_shape if record_shape else _sample
    return Loop(init=_init, step=_stepper(anchored, integrator), sample=sample, finish=_finish,
                n_records=n_records, per_record=per_record, layout=batch_last, kind="swim",
                finish_padded=_finish_padded)


def _init(p):
    fish, controller, initial_speed = p.fish, p.controller, p.initial_speed
    N = fish.n_segments
    batch = fish.fin.segment_length.shape[1:]
    dtype = jnp.result_type(fish.fin.segment_length)
    q0 = jnp.zeros((3 + N,) + batch, dtype)
    qd0 = q0.at[0].set(jnp.broadcast_to(jnp.asarray(initial_speed, dtype), batch))
    c0 = controller.init_state().astype(dtype)
    c0 = jnp.broadcast_to(c0.reshape(c0.shape + (1,) * len(batch)), c0.shape + batch)
    zero = jnp.zeros(batch, dtype)
    sums0 = SwimSums(
        path_length=zero,
        water_work=zero,
        actuator_work=zero,
        actuator_abs_work=zero,
        force_velocity=jnp.zeros((2, 2) + batch, dtype),  # integral of F_fin V^T, N m
        fin_impulse=jnp.zeros((2,) + batch, dtype),  # integral of the fin force, N s
        max_speed=zero,
        max_rate=zero,
    )
    return SwimCarry(FishState(q0, qd0, c0), sums0, jnp.zeros((3,) + batch, dtype))


@functools.lru_cache(maxsize=None)
def _stepper(anchored, integrator):
    return functools.partial(_step, anchored=anchored, integrator=integrator)


def _step(p, carry, k, *, anchored, integrator):
    fish, controller = p.fish, p.controller
    y, sums, pose_start = carry.state, carry.sums, carry.pose_start
    dtype = y.q.dtype
    dt, start_step = p.clock.dt, p.clock.start_step
    t = k * dt

    def rhs(t, y):
        qdd, aux = dynamics(fish, y.q, y.qd, controller.command(t, y.drive), jnp, anchored)
        return FishState(y.qd, qdd, controller.state_derivative(t, y.drive)), aux

    if integrator == "rk4":
        y_next, aux = rk4_step(rhs, t, y, dt)
    else:  # semi-implicit Euler: velocities first, then positions
        k1, aux = rhs(t, y)
        qd = y.qd + dt * k1.qd
        y_next = FishState(y.q + dt * qd, qd, y.drive + dt * k1.drive)
    q, qd = y.q, y.qd
    w = (k >= start_step).astype(dtype) * dt
    speed = jnp.sqrt(qd[0] ** 2 + qd[1] ** 2)
    F = aux["fin_force"]
    sums = SwimSums(
        path_length=sums.path_length + w * speed,
        water_work=sums.water_work + w * aux["water_power"],
        actuator_work=sums.actuator_work + w * aux["actuator_power"],
        actuator_abs_work=sums.actuator_abs_work + w * jnp.abs(aux["actuator_power"]),
        force_velocity=sums.force_velocity + w * F[:, None] * qd[None, :2],
        fin_impulse=sums.fin_impulse + w * F,
        max_speed=jnp.maximum(sums.max_speed, speed),
        max_rate=jnp.maximum(sums.max_rate, jnp.max(jnp.abs(qd[3:]), axis=0)),
    )
    pose_start = jnp.where(k == start_step, q[:3], pose_start)
    return SwimCarry(y_next, sums, pose_start)


def _sample(p, carry, j):
    q, c = carry.state.q, carry.state.drive
    t = j * p.clock.per_record * p.clock.dt
    return dict(t=t, x=q[0], y=q[1], psi=q[2], hinge=q[3], command=p.controller.command(t, c), tip=q[3:].sum(0))


def shape_record(q, command):
    """The fish's shape at one record, what ``record_shape=True`` adds to a fish loop's
    record (``fishjax.plot`` draws it): ``pose`` (x, y in m, heading psi in rad; after
    ``finish`` shape (batch, samples, 3)), ``joints`` (the N fin joint angles, rad, each
    relative to the previous segment, joint 0 the hinge; (batch, samples, N)) and
    ``command`` (the actuator's: the servo's target, rad, or the coil's voltage, V)."""
    return dict(pose=q[:3], joints=q[3:], command=command)


def _sample_shape(params, carry, j):
    """``_sample`` plus ``shape_record``: a separate function, so a swim that does not ask
    for the shape compiles and runs exactly as before."""
    rec = _sample(params, carry, j)
    return dict(rec, **shape_record(carry.state.q, rec["command"]))


def raw_result(carry: SwimCarry, record, window, params=()):
    """The raw result of a swim (see ``simulate``) from the final carry and the records;
    ``diverged`` is ``guard.feasible``'s negation (``params``: the parameters it checks)."""
    q_end, sums = carry.state.q, carry.sums
    batch = q_end.shape[1:]
    values = [q_end, carry.state.qd, *jax.tree.leaves(sums)]
    diverged = ~feasible(values, sums.max_speed, sums.max_rate, FISH, params)
    return dict(
        sums={f.name: getattr(sums, f.name) for f in dataclasses.fields(sums)},
        pose_start=carry.pose_start,
        pose_end=q_end[:3],
        window=jnp.broadcast_to(jnp.asarray(window, q_end.dtype), batch),
        record=record,
        diverged=diverged,
    )


def _finish(p, carry, record, n_records=None):
    # a traced parameter outside its valid range (the constructors reject concrete ones) is
    # reported like a diverged swim, never returned as data
    raw = raw_result(carry, record, p.clock.window, (p.fish, p.controller))
    out = summarize(raw, n_records)
    record = dict(record)
    record["t"] = record_times(record)
    out["record"] = {k: jnp.moveaxis(v, -1, 0) for k, v in record.items()}  # (batch, samples[, core])
    return out


def _finish_padded(p, carry, record, n_records):
    """``_finish`` of records padded on axis 0 (``n_records`` of them real; ``Loop.finish_padded``)."""
    return _finish(p, carry, record, n_records)


def simulate(
    fish: Fish,
    controller: Controller,
    duration: float = 10.0,
    *,
    dt: float | None = None,
    window_start: float | None = None,
    record_dt: float = 0.05,
    initial_speed: jax.typing.ArrayLike = 0.0,
    anchored: bool = False,
    integrator: str = "rk4",
    record_shape: bool = False,
) -> dict[str, Any]:
    """Simulate one robot (or a batch-last batch) for ``duration`` s from rest at the origin,
    heading +x, with ``lax.scan`` (the JAX path; ``fishjax.evaluate`` is the batched entry).

    ``window_start`` (s, default ``duration / 2``) opens the evaluation window over which
    the running metrics are accumulated; ``initial_speed`` (m/s) is an initial surge speed;
    ``dt`` (s) defaults to ``default_dt(N)``. Returns a dict of raw window integrals, the start/end poses of the window, a trajectory
    sampled every ``record_dt`` s (with ``record_shape``, also the fish's pose, joint angles
    and command, ``shape_record``, samples first) and a ``diverged`` flag;
    ``fishjax.metrics.summarize`` turns it into speeds, powers, radii.
    """
    dt = default_dt(fish.n_segments) if dt is None else dt
    loop, clock = swim_loop(duration, dt, window_start, record_dt, anchored, integrator, record_shape)
    batch = jnp.shape(fish.fin.segment_length)[1:]
    dtype = jnp.result_type(fish.fin.segment_length)
    clock = clock.leaves(batch, dtype)
    p = SwimInputs(fish, controller, jnp.broadcast_to(jnp.asarray(initial_speed, dtype), batch), clock)
    carry, record = scan(loop, p)
    return raw_result(carry, record, clock.window)


def evaluate(
    fish: Fish,
    controller: Controller,
    duration: float = 10.0,
    *,
    initial_speed: jax.typing.ArrayLike = 0.0,
    dt: float | None = None,
    max_dt: float | None = None,
    window_start: float | None = None,
    record_dt: float = 0.05,
    anchored: bool = False,
    integrator: str = "rk4",
    devices: Sequence[jax.Device] | None = None,
    backend: str | None = None,
    record_shape: bool = False,
) -> dict[str, Any]:
    """Metrics for every member of a batch of robots x controllers, in one compiled call.

    Any leaf may carry a leading batch axis. Returns a dict of arrays with that leading
    batch axis (none if nothing was batched): the metrics of ``fishjax.metrics`` plus
    ``record``, the trajectory every ``record_dt`` s, shape (batch, samples). ``dt`` (s):
    without it each member gets ``physics.integrator.default_step``: the segment-count
    default ``default_dt(N)`` (1 ms up to 9 segments, less for finer fins), halved for a fin
    too stiff for it (members grouped by step; a fin fine at the default keeps it exactly);
    ``max_dt`` (s) replaces that default as the base (a search's step setting: a fin fine at
    ``max_dt`` swims at exactly ``max_dt``, a stiffer one at ``max_dt / 2**k``). An explicit
    ``dt`` is used as given, with a warning (once) when a member's fastest joint rate x
    ``dt`` exceeds ``physics.integrator.STABLE_RATE_DT``: such a swim can be spurious and
    bounded, which no divergence test catches (docs/model.md).
    ``backend``: "auto" (default, or ``$FISHJAX_BACKEND``), "cpu-kernel" or "jax" (see
    ``fishjax.engine``); on the JAX path ``devices`` (default all of ``jax.devices()``)
    share the batch. ``record_shape=True`` adds the fish's shape to ``record`` (``pose``
    (batch, samples, 3) in m, m, rad; ``joints`` (batch, samples, N) rad; ``command``):
    what ``fishjax.plot`` animates; the metrics are the same bits either way.
    """
    (fish, controller, initial_speed), batch, unbatched = broadcast_batch(
        fish, controller, jnp.asarray(initial_speed, float)
    )
    duration, record_dt = seconds("duration", duration), seconds("record_dt", record_dt)
    window_start = None if window_start is None else seconds("window_start", window_start)
    # leaves are batch-first here, so N is the last axis (Fish.n_segments reads axis 0)
    if dt is None:
        base = default_dt(fish.fin.segment_length.shape[-1]) if max_dt is None else seconds("max_dt", max_dt)
        steps = default_step(fish.fin, base)
    else:
        warn_if_unstable(fish.fin, seconds("dt", dt))

    def run(step, index):
        loop, clock = swim_loop(duration, seconds("dt", step), window_start, record_dt, bool(anchored), integrator,
                                record_shape)
        size = batch if index is None else len(index)
        clock = clock.leaves((size,), jnp.result_type(fish.fin.segment_length))
        return engine.run(loop, SwimInputs(*members((fish, controller, initial_speed), index), clock), size, backend,
                          devices)

    out = run(dt, None) if dt is not None else by_step(steps, run)
    return jax.tree.map(lambda x: x[0], out) if unbatched else out
