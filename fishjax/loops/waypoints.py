"""Waypoint following: line-of-sight guidance over a speed and heading loop (beyond the
dissertation; its section 8.5 names waypoint following and heading control as next steps).

One physics step of ``dt`` (batched like ``fishjax.track``):

    target    w_i (the first waypoint not yet reached), segment from w_(i-1) (w_0 = start)
    guidance  psi_d = a + atan2(-e, lookahead),   a = the segment's direction,
              e = cross-track error (left of the segment positive)       [rad, m]
              (line-of-sight with a lookahead distance: Fossen, *Handbook of Marine Craft
              Hydrodynamics and Motion Control*, Wiley 2011, sec. 10.3.2)
    switch    i += 1 once |p - w_i| < ``radius`` (its arrival time recorded)
    control   u = (frequency Hz, turn rad) = controller.step(y = (surge m/s, psi rad),
              r = (speed_ref, psi_d))   (``fishjax.control.closed_loop``)
    command   servo target = amplitude sin(phase) - turn,   phase' = 2 pi frequency

After the last waypoint the fish keeps the last segment's line. The waypoints are a fixed
number W per call (a static shape), per member; the target is picked by one-hot sums, so
the step stays elementwise and the C kernel runs it like the speed loop.

Metrics: ``arrival`` [W] (s, inf if never reached), ``reached`` (all W), ``cross_track``
(mean |e| over the swim, m), ``energy`` (actuator work, integral of |P| dt, J),
``feasible``; ``record``: t, x, y, psi, psi_d, speed, frequency, turn, target index.
A fin damage mid-course: ``fish_after`` from ``switch_time`` on, as in ``track``.
"""
from __future__ import annotations

import functools
import math
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt

from .. import engine, struct
from ..control.closed_loop import controller as lookup
from ..control.mimo import wrap
from ..engine import Loop
from ..physics.articulated import dynamics
from ..physics.integrator import rk4_step
from ..physics.model import Fish
from .batch import broadcast_batch, fish_last
from .clock import Clock, seconds
from .guard import FISH, feasible
from .speed import DEFAULT_AMPLITUDE, measured_speed
from .swim import FishState, shape_record


def check_course(waypoints) -> np.ndarray:
    """Waypoints as float [W, 2] (or [B, W, 2]) m; a ValueError names the problem."""
    w = np.asarray(waypoints, dtype=float) if not isinstance(waypoints, jax.Array) else np.asarray(waypoints)
    if w.ndim not in (2, 3) or w.shape[-1] != 2 or w.shape[-2] < 1:
        raise ValueError(f"waypoints must have shape [W, 2] (or [batch, W, 2]) with W >= 1, in m; "
                         f"got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("waypoints must be finite numbers (m); got NaN or inf")
    return w


def los_heading(x, y, x0, y0, x1, y1, lookahead):
    """(desired heading [rad], cross-track error [m]) on the segment (x0, y0) -> (x1, y1)."""
    a = jnp.arctan2(y1 - y0, x1 - x0)
    e = -(x - x0) * jnp.sin(a) + (y - y0) * jnp.cos(a)
    return a + jnp.arctan2(-e, lookahead), e


@struct.dataclass
class CourseInputs:
    """The waypoint loop's parameters, batch-first: the fish before / after ``switch_time``
    (s), the MIMO controller's parameters and state, the waypoints ``wx``, ``wy`` [B, W] (m),
    ``speed_ref`` (m/s), the NCO ``amplitude`` (rad), the line-of-sight ``lookahead`` and the
    arrival ``radius`` (m) and the ``clock`` (``loops.clock.Clock`` leaves; the window is the
    whole course)."""

    fish: object
    fish_after: object
    params: object
    state: object
    wx: jax.Array
    wy: jax.Array
    speed_ref: jax.Array
    switch_time: jax.Array
    amplitude: jax.Array
    lookahead: jax.Array
    radius: jax.Array
    clock: Clock


@struct.dataclass
class CourseSums:
    """The waypoint loop's running sums: ``cross`` (integral of |e|, m s), ``energy`` (J) and
    the peaks ``max_rate`` (rad/s) and ``max_speed`` (m/s); fields in pytree-leaf order."""

    cross: jax.Array
    energy: jax.Array
    max_rate: jax.Array
    max_speed: jax.Array


@struct.dataclass
class CourseCarry:
    """The waypoint loop's carry: the fish ``state`` (its ``drive`` the NCO phase, rad), the
    ``controller``'s state, the ``target`` waypoint's index, the ``arrival`` times [B, W] (s)
    and the ``sums``."""

    state: FishState
    controller: Any
    target: jax.Array
    arrival: jax.Array
    sums: CourseSums


@struct.dataclass
class CourseSignals:
    """The loop's signals at one step: the controller's next ``state``, its command ``u``
    [B, 2] (Hz, rad), the cross-track error ``e`` (m), the desired heading ``psi_d`` (rad),
    the time ``t`` (s), the target ``x1``, ``y1`` (m) and ``damaged``."""

    state: Any
    u: jax.Array
    e: jax.Array
    psi_d: jax.Array
    t: jax.Array
    x1: jax.Array
    y1: jax.Array
    damaged: jax.Array


@functools.lru_cache(maxsize=16)
def _follow_loop(ctrl, n_wp, anchored, n_records, per_record, record_shape=False):
    """The waypoint loop as an ``engine.Loop`` over ``CourseInputs``; its functions do not
    depend on the lengths (``_follow_functions``), so every duration shares one compiled
    program."""
    init, step, sample, finish, finish_padded = _follow_functions(ctrl, n_wp, anchored, record_shape)
    return Loop(init=init, step=step, sample=sample, finish=finish, n_records=n_records, per_record=per_record,
                layout=fish_last, kind="waypoints", finish_padded=finish_padded)


@functools.lru_cache(maxsize=16)
def _follow_functions(ctrl, n_wp, anchored, record_shape):
    """``(init, step, sample, finish, finish_padded)`` of the waypoint loop (see ``_follow_loop``)."""
    control = jax.vmap(ctrl.step)

    def guidance(p, q, idx):
        """``dict(psi_d, e, x1, y1)``: the desired heading, the cross-track error and the
        target for the current target index (one-hot sums)."""
        wx, wy = p.wx, p.wy  # [B, W]
        x, y = q[0], q[1]
        j = jnp.minimum(idx, n_wp - 1)
        pick = lambda w, k: sum(jnp.where(k == i, w[:, i], 0.0) for i in range(n_wp))
        x1, y1 = pick(wx, j), pick(wy, j)
        x0 = jnp.where(j == 0, 0.0, pick(wx, j - 1))
        y0 = jnp.where(j == 0, 0.0, pick(wy, j - 1))
        psi_d, e = los_heading(x, y, x0, y0, x1, y1, p.lookahead)
        return dict(psi_d=psi_d, e=e, x1=x1, y1=y1)

    def signals(p, carry, k):
        cs, idx, q, qd = carry.controller, carry.target, carry.state.q, carry.state.qd
        t = k * p.clock.dt
        g = guidance(p, q, idx)
        out = jnp.stack([measured_speed(q, qd), q[2]], -1)  # [B, 2]
        ref = jnp.stack([p.speed_ref, q[2] + wrap(g["psi_d"] - q[2])], -1)
        u, cs = control(p.params, cs, out, ref, p.clock.dt)
        return CourseSignals(cs, u, g["e"], g["psi_d"], t, g["x1"], g["y1"], t >= p.switch_time)

    def init(p):
        N, B = p.fish.n_segments, p.wx.shape[0]
        dtype = jnp.result_type(p.fish.fin.segment_length)
        zero = jnp.zeros((B,), dtype)
        q0 = jnp.zeros((3 + N, B), dtype)
        arrival = jnp.full((B, n_wp), jnp.inf, dtype)
        sums = CourseSums(cross=zero, energy=zero, max_rate=zero, max_speed=zero)
        return CourseCarry(FishState(q0, q0, zero), p.state, jnp.zeros((B,), jnp.int32), arrival, sums)

    def step(p, carry, k):
        y, idx, arrival, sums = carry.state, carry.target, carry.arrival, carry.sums
        sig = signals(p, carry, k)
        u, e, t, x1, y1 = sig.u, sig.e, sig.t, sig.x1, sig.y1
        f = jax.tree.map(lambda a, b: jnp.where(sig.damaged, a, b), p.fish_after, p.fish)
        dt = p.clock.dt
        freq, turn = u[:, 0].astype(dt.dtype), u[:, 1].astype(dt.dtype)

        def rhs(tt, z):
            qdd, aux = dynamics(f, z.q, z.qd, p.amplitude * jnp.sin(z.drive) - turn, jnp, anchored)
            return FishState(z.qd, qdd, 2 * jnp.pi * freq), aux

        y_next, aux = rk4_step(rhs, 0.0, y, dt)
        q, qd = y.q, y.qd
        near = (jnp.hypot(q[0] - x1, q[1] - y1) < p.radius) & (idx < n_wp)
        arrival = jnp.stack([jnp.where(near & (idx == i), t, arrival[:, i]) for i in range(n_wp)], -1)
        speed = jnp.sqrt(qd[0] ** 2 + qd[1] ** 2)
        sums = CourseSums(cross=sums.cross + dt * jnp.abs(e),
                          energy=sums.energy + dt * jnp.abs(aux["actuator_power"]),
                          max_speed=jnp.maximum(sums.max_speed, speed),
                          max_rate=jnp.maximum(sums.max_rate, jnp.max(jnp.abs(qd[3:]), axis=0)))
        return CourseCarry(y_next, sig.state, idx + near.astype(jnp.int32), arrival, sums)

    def sample(p, carry, j):
        sig = signals(p, carry, j * p.clock.per_record)
        u = sig.u
        q, qd, phase = carry.state.q, carry.state.qd, carry.state.drive
        rec = dict(t=sig.t, x=q[0], y=q[1], psi=q[2], psi_d=sig.psi_d, speed=measured_speed(q, qd), frequency=u[:, 0],
                   turn=u[:, 1], cross_track=sig.e, target=carry.target)
        if record_shape:  # the servo target the step starting at t applies
            rec.update(shape_record(q, p.amplitude * jnp.sin(phase) - u[:, 1].astype(phase.dtype)))
        return rec

    def finish(p, carry, rec):
        idx, arrival, sums, end = carry.target, carry.arrival, carry.sums, carry.state
        ok = feasible([end.q, end.qd, end.drive, *jax.tree.leaves(sums)], sums.max_speed, sums.max_rate, FISH,
                      (p.fish, p.fish_after))
        bad = lambda x: jnp.where(ok.reshape(ok.shape + (1,) * (x.ndim - 1)), x, jnp.nan)
        return dict(arrival=bad(arrival), reached=ok & (idx >= n_wp), cross_track=bad(sums.cross / p.clock.window),
                    energy=bad(sums.energy), feasible=ok,
                    record={k: jnp.moveaxis(v, -1, 0) for k, v in rec.items()})  # (batch, samples[, core])

    def finish_padded(p, carry, rec, n_records):  # the records only moved: padded ones are sliced off after
        return finish(p, carry, rec)

    return init, step, sample, finish, finish_padded


def follow(fish: Fish, controller_params: Any, controller_state: Any, waypoints: npt.ArrayLike, duration: float = 60.0,
           *, kind: Any = "mfac", speed_ref: npt.ArrayLike = 0.1, lookahead: npt.ArrayLike = 0.3,
           radius: npt.ArrayLike = 0.15, amplitude: jax.typing.ArrayLike = DEFAULT_AMPLITUDE,
           fish_after: Fish | None = None, switch_time: jax.typing.ArrayLike = math.inf, dt: float = 2e-3,
           record_dt: float = 0.1, anchored: bool = False, backend: str | None = None,
           record_shape: bool = False) -> dict[str, Any]:
    """Follow ``waypoints`` ([W, 2] or per member [B, W, 2], m, from the start at the origin
    heading +x) for ``duration`` s with a ``kind`` ("mfac": ``MIMOMFACParams``; "pid":
    ``control.mimo.pid_pair``; or any two-channel ``control.closed_loop.ClosedLoopController``)
    speed and heading controller. ``speed_ref`` (m/s),
    ``lookahead`` and ``radius`` (m) may be per member. Returns the module docstring's
    metrics with a leading batch axis (none if nothing was batched). ``record_shape=True``
    adds the fish's shape to ``record`` (``loops.swim.shape_record``: ``pose``, ``joints``,
    ``command`` = the servo target, rad), what ``fishjax.plot`` animates."""
    ctrl = lookup(kind, 2)
    w = check_course(waypoints)
    for name, v, lo in (("speed_ref", speed_ref, 0.0), ("lookahead", lookahead, 1e-6), ("radius", radius, 1e-6)):
        a = np.asarray(v, float)
        if not np.all(np.isfinite(a)) or np.any(a < lo):
            raise ValueError(f"{name} must be finite and >= {lo:g} m{'/s' if name == 'speed_ref' else ''}, got {v!r}")
    n_wp = w.shape[-2]
    fish_after = fish if fish_after is None else fish_after
    dtype = jnp.result_type(float)
    per_member_course = jnp.zeros((w.shape[0],), dtype) if w.ndim == 3 else jnp.zeros((), dtype)
    (fish, fish_after, params, cstate, speed_ref, switch_time, amplitude, lookahead, radius, _), batch, unbatched = \
        broadcast_batch(fish, fish_after, controller_params, controller_state, jnp.asarray(speed_ref, dtype),
                        jnp.asarray(switch_time, dtype), jnp.asarray(amplitude, dtype),
                        jnp.asarray(lookahead, dtype), jnp.asarray(radius, dtype), per_member_course)
    wx, wy = (jnp.broadcast_to(jnp.asarray(w[..., c], dtype), (batch, n_wp)) for c in (0, 1))
    duration, dt, record_dt = seconds("duration", duration), seconds("dt", dt), seconds("record_dt", record_dt)
    clock = Clock.create(duration, dt, record_dt, window_start=0.0)
    loop = _follow_loop(ctrl, n_wp, bool(anchored), clock.n_records, clock.per_record, bool(record_shape))
    p = CourseInputs(fish, fish_after, params, cstate, wx, wy, speed_ref, switch_time, amplitude, lookahead, radius,
                     clock.leaves((batch,), dtype))
    out = engine.run(loop, p, batch, backend, None)
    return jax.tree.map(lambda x: x[0], out) if unbatched else out
