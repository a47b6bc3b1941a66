"""Closed speed loop: reference -> discrete controller -> NCO -> servo -> fish -> speed.

One physics step of ``dt`` (step k, time t = k dt):

    y(t)  = measured speed of the fish state at t              [m/s]
    e(t)  = r(t) - y(t)                                        [m/s]
    u     = controller.step(y, r) with sample-and-hold         [Hz]   (``control.closed_loop``)
    RK4 over [t, t + dt] of the fish and of the NCO phase, with u held over the step:
        phase' = 2 pi u,   command = amplitude sin(phase)      [rad]  (servo target)

The discrete controller is updated once per physics step (``mfac_control`` and
``pid_control`` sample every ``t_s``/``t_out`` and hold in between). The NCO
(numerically controlled oscillator) accumulates phase, so a change of u changes the
beat frequency without a jump in the command.

Measured speed (``measure``): ``"surge"`` (default) is the body-frame surge speed
``u_b = cos(psi) x' + sin(psi) y'``; ``"speed"`` is the speed magnitude
``sqrt(x'^2 + y'^2)``.

Batching: any leaf of the fish, the controller params, the reference arguments and
``switch_time`` may carry a leading batch axis (``fishjax.broadcast_batch``); the
controller state is batched when its ``step`` leaf has a leading axis. Everything runs
in one jitted ``lax.scan`` (fish leaves batch-last for ``articulated.dynamics``; the
controller stays batch-first and its step is vmapped), one call per device on its share of
the batch.

Fin damage: pass ``fish_after`` and ``switch_time`` (s); each step uses
``fish_after`` once ``t >= switch_time`` (leaves selected with ``jnp.where``, so both
fish must have the same number of segments). Without ``fish_after`` the fish is used
throughout. Likewise ``controller_params_after`` replaces the controller's parameters
from ``switch_time`` on (its state carries over), e.g. eta = 0 to stop MFAC learning at
the damage (a controller that adapted until then and is non-adaptive after).
"""
from __future__ import annotations

import functools
import math
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .. import engine, struct
from ..control.closed_loop import controller as lookup
from ..engine import Loop
from ..physics.articulated import dynamics
from ..physics.integrator import DEFAULT_DT, default_step, rk4_step, warn_if_unstable
from ..physics.model import Fish
from .batch import broadcast_batch, by_step, fish_last, members
from .clock import Clock, seconds
from .guard import FISH, feasible
from .swim import FishState, shape_record

DEFAULT_AMPLITUDE = math.radians(20.0)  # rad, fixed tail amplitude of the speed loop


def _constant_reference(t, args):
    return args


def measured_speed(q, qd, measure: str = "surge"):
    """Measured speed [m/s] of state (q, qd) (components first): see module docstring."""
    if measure == "surge":
        return jnp.cos(q[2]) * qd[0] + jnp.sin(q[2]) * qd[1]
    if measure == "speed":
        return jnp.sqrt(qd[0] ** 2 + qd[1] ** 2)
    raise ValueError(f"measure must be 'surge' or 'speed', got {measure!r}")


@struct.dataclass
class TrackingInputs:
    """The speed loop's parameters, batch-first: the fish before / after ``switch_time`` (s),
    the controller's parameters before / after and its state, the reference's arguments, the
    NCO ``amplitude`` (rad) and the ``clock`` (``loops.clock.Clock`` leaves)."""

    fish: object
    fish_after: object
    params: object
    params_after: object
    state: object
    reference_args: object
    switch_time: jax.Array
    amplitude: jax.Array
    clock: Clock


@struct.dataclass
class TrackingSums:
    """The speed loop's running sums: ``abs_error`` (integral of |e| over the window, m) and
    the peaks ``max_rate`` (rad/s) and ``max_speed`` (m/s); fields in pytree-leaf order."""

    abs_error: jax.Array
    max_rate: jax.Array
    max_speed: jax.Array


@struct.dataclass
class TrackingCarry:
    """The speed loop's carry: the fish ``state`` (its ``drive`` the NCO phase, rad), the
    ``controller``'s state, the frequency ``u`` (Hz) last applied and the ``sums``."""

    state: FishState
    controller: Any
    u: jax.Array
    sums: TrackingSums


@struct.dataclass
class TrackingSignals:
    """The loop's signals at one step: the controller's next ``state``, the command ``u``
    (Hz), the error ``e``, measured speed ``y`` and reference ``r`` (m/s), the time ``t``
    (s) and ``damaged`` (t past the switch)."""

    state: Any
    u: jax.Array
    e: jax.Array
    y: jax.Array
    r: jax.Array
    t: jax.Array
    damaged: jax.Array


@functools.lru_cache(maxsize=32)
def _tracking_loop(ctrl, reference_fn, measure, anchored, n_records, per_record, record_shape=False):
    """The closed speed loop as an ``engine.Loop`` over ``TrackingInputs``: fish leaves
    batch-last, the rest batch-first (the controller's step is vmapped over members);
    ``record_shape`` adds ``loops.swim.shape_record`` to the record. Its functions do not
    depend on the lengths (``_tracking_functions``), so every duration shares one compiled
    program."""
    init, step, sample, finish, finish_padded = _tracking_functions(ctrl, reference_fn, measure, anchored, record_shape)
    return Loop(init=init, step=step, sample=sample, finish=finish, n_records=n_records,
                per_record=per_record, layout=fish_last, kind="speed", finish_padded=finish_padded)


@functools.lru_cache(maxsize=32)
def _tracking_functions(ctrl, reference_fn, measure, anchored, record_shape):
    """``(init, step, sample, finish, finish_padded)`` of the closed speed loop (see ``_tracking_loop``)."""
    control = jax.vmap(ctrl.step)

    def reference(p, t):  # one member per call: a reference may be any scalar function of (t, its args)
        return jax.vmap(lambda ti, args: jnp.asarray(reference_fn(ti, args), t.dtype).reshape(()))(t, p.reference_args)

    def controller(p, carry, k):
        """The ``TrackingSignals`` at step k from the carry (no side effects)."""
        cs, q, qd = carry.controller, carry.state.q, carry.state.qd
        t = k * p.clock.dt
        speed = measured_speed(q, qd, measure)
        r = reference(p, t)
        e = r - speed
        damaged = t >= p.switch_time
        pick = lambda after, before: jax.tree.map(
            lambda x, z: jnp.where(damaged.reshape(damaged.shape + (1,) * (x.ndim - 1)), x, z), after, before)
        u, cs = control(pick(p.params_after, p.params), cs, speed, r, p.clock.dt)
        return TrackingSignals(cs, u.astype(speed.dtype), e, speed, r, t, damaged)

    def init(p):
        N, B = p.fish.n_segments, p.switch_time.shape[0]
        dtype = jnp.result_type(p.fish.fin.segment_length)
        zero = jnp.zeros((B,), dtype)
        q0 = jnp.zeros((3 + N, B), dtype)
        return TrackingCarry(FishState(q0, q0, zero), p.state, zero, TrackingSums(zero, zero, zero))

    def step(p, carry, k):
        y, sums = carry.state, carry.sums
        sig = controller(p, carry, k)
        f = jax.tree.map(lambda a, b: jnp.where(sig.damaged, a, b), p.fish_after, p.fish)
        dt, u = p.clock.dt, sig.u

        def rhs(t, z):
            qdd, aux = dynamics(f, z.q, z.qd, p.amplitude * jnp.sin(z.drive), jnp, anchored)
            return FishState(z.qd, qdd, 2 * jnp.pi * u), aux

        y_next = rk4_step(rhs, 0.0, y, dt)[0]
        qd = y.qd
        w = (k >= p.clock.start_step).astype(dt.dtype) * dt
        speed = jnp.sqrt(qd[0] ** 2 + qd[1] ** 2)
        sums = TrackingSums(
            abs_error=sums.abs_error + w * jnp.abs(sig.e),
            max_speed=jnp.maximum(sums.max_speed, speed),
            max_rate=jnp.maximum(sums.max_rate, jnp.max(jnp.abs(qd[3:]), axis=0)),
        )
        return TrackingCarry(y_next, sig.state, u, sums)

    def sample(p, carry, j):
        """The loop's signals at t = j record_dt: u is what the step starting at t applies."""
        sig = controller(p, carry, j * p.clock.per_record)
        if not record_shape:
            return dict(t=sig.t, r=sig.r, y=sig.y, u=sig.u)
        q, phase = carry.state.q, carry.state.drive
        return dict(t=sig.t, r=sig.r, y=sig.y, u=sig.u, **shape_record(q, p.amplitude * jnp.sin(phase)))

    def finish(p, carry, rec):
        sums, end = carry.sums, carry.state
        # a traced fish parameter out of range: infeasible
        ok = feasible([end.q, end.qd, end.drive, *jax.tree.leaves(sums)], sums.max_speed, sums.max_rate, FISH,
                      (p.fish, p.fish_after))
        record = {k: jnp.moveaxis(v, -1, 0) for k, v in rec.items()}  # (batch, samples[, core])
        nan_if_bad = lambda x: jnp.where(ok, x, jnp.nan)  # a diverged loop is reported, not returned
        return dict(mae=nan_if_bad(sums.abs_error / p.clock.window), feasible=ok,
                    max_speed=nan_if_bad(sums.max_speed), record=record)

    def finish_padded(p, carry, rec, n_records):  # the records only moved: padded ones are sliced off after
        return finish(p, carry, rec)

    return init, step, sample, finish, finish_padded


def track(
    fish: Fish,
    controller_params: Any,
    controller_state: Any,
    reference_fn: Callable[[jax.Array, Any], jax.typing.ArrayLike] | None = None,
    duration: float = 20.0,
    *,
    kind: Any = "mfac",
    reference_args: Any = 0.0,
    fish_after: Fish | None = None,
    controller_params_after: Any = None,
    switch_time: jax.typing.ArrayLike = math.inf,
    amplitude: jax.typing.ArrayLike = DEFAULT_AMPLITUDE,
    dt: float | None = None,
    record_dt: float = 0.05,
    window_start: float = 0.0,
    measure: str = "surge",
    anchored: bool = False,
    devices: Sequence[jax.Device] | None = None,
    backend: str | None = None,
    record_shape: bool = False,
) -> dict[str, Any]:
    """Run the closed speed loop from rest for ``duration`` s (batched: one compiled call per device).

    fish: ``model.Fish`` (leaves optionally with a leading batch axis).
    controller_params / controller_state: ``MFACParams`` / ``MFACState`` (kind="mfac",
    from ``mfac_init``) or ``PIDParams`` / ``PIDState`` (kind="pid", from ``pid_init``);
    ``kind`` may also be any ``control.closed_loop.ClosedLoopController`` (init / step);
    the state is batched iff ``controller_state.step`` has a leading axis (a state without
    ``step`` is copied to every member) (build a batch
    with ``jax.vmap(mfac_init)``); an unbatched state is copied to every member.
    reference_fn(t, reference_args) -> r [m/s] (scalar or (batch,)); a reference that
    needs no arguments can ignore them; ``reference_args`` may be any pytree of per-member
    scalars (e.g. a ``references.FourSegment``), batched on a leading axis. ``None`` gives the constant reference
    ``r = reference_args`` (m/s, scalar or batch). reference_fn must be hashable (a
    module-level function): one compilation per distinct function and configuration.
    amplitude: NCO amplitude [rad] (default 20 degrees); switch_time [s] with fish_after
    and / or controller_params_after: see the module docstring. dt [s]: without it each
    member gets ``physics.integrator.default_step`` of ``DEFAULT_DT`` (1 ms) for the stiffer of
    its two fins: 1 ms, halved for a fin too stiff for it (members grouped by step; a fin
    fine at 1 ms keeps it exactly); an explicit ``dt`` too coarse for a member warns, as in
    ``evaluate``.

    Returns a dict with a leading batch axis (none if nothing was batched):
    ``mae`` mean |r - y| over [window_start, duration] [m/s] (NaN where infeasible); ``feasible`` (finite and
    speed < 5 m/s, joint rates < 2e3 rad/s, as in ``simulate``); ``max_speed`` [m/s];
    ``record`` with ``t, r, y, u`` (s, m/s, m/s, Hz) sampled every ``record_dt`` s,
    shape (batch, duration / record_dt); y is the measured speed used by the loop and
    u the frequency applied over the step that starts at t. ``backend``: "auto" (default),
    "cpu-kernel" or "jax" (``fishjax.engine``); on the JAX path ``devices`` (default all
    of ``jax.devices()``) share the batch. ``record_shape=True`` adds the fish's shape to
    ``record`` (``loops.swim.shape_record``: ``pose``, ``joints``, ``command`` = the NCO's
    servo target, rad), what ``fishjax.plot`` animates; the other outputs are unchanged.
    """
    ctrl = lookup(kind, 1)
    measured_speed(jnp.zeros(3), jnp.zeros(3), measure)  # validates measure
    if not 0.0 <= window_start < duration:
        raise ValueError(f"window_start must lie in [0, duration={duration}) s, got {window_start}")
    if reference_fn is None:
        reference_fn = _constant_reference
    if fish_after is None:
        fish_after = fish
    if controller_params_after is None:
        controller_params_after = controller_params
    if jnp.shape(fish_after.fin.segment_length)[-1] != jnp.shape(fish.fin.segment_length)[-1]:
        raise ValueError("fish_after must have the same number of segments as fish")
    dtype = jnp.result_type(float)
    (fish, fish_after, controller_params, controller_params_after, ref_args, switch_time, amplitude), batch, \
        unbatched = broadcast_batch(fish, fish_after, controller_params, controller_params_after,
                                    jax.tree.map(lambda a: jnp.asarray(a, dtype), reference_args),
                                    jnp.asarray(switch_time, dtype),
                                    jnp.asarray(amplitude, dtype))
    # batched iff its ``step`` counter has a leading axis; a state without one is per member
    state_batched = jnp.ndim(getattr(controller_state, "step", 0)) == 1
    if state_batched:
        n = jnp.shape(controller_state.step)[0]
        if unbatched:
            unbatched, batch = False, n
            (fish, fish_after, controller_params, controller_params_after, ref_args, switch_time, amplitude) = (
                jax.tree.map(lambda x: jnp.broadcast_to(x[:1], (n,) + x.shape[1:]),
                             (fish, fish_after, controller_params, controller_params_after, ref_args, switch_time,
                              amplitude)))
        elif n != batch:
            raise ValueError(f"controller_state has batch size {n}, the other inputs {batch}")
    else:
        controller_state = jax.tree.map(
            lambda x: jnp.broadcast_to(jnp.asarray(x), (batch,) + jnp.shape(x)), controller_state)
    duration, record_dt = seconds("duration", duration), seconds("record_dt", record_dt)
    window_start = seconds("window_start", window_start)
    inputs = (fish, fish_after, controller_params, controller_params_after, controller_state, ref_args,
              switch_time, amplitude)

    def run(step, index):
        clock = Clock.create(duration, step, record_dt, window_start=window_start)
        loop = _tracking_loop(ctrl, reference_fn, measure, bool(anchored), clock.n_records, clock.per_record,
                              bool(record_shape))
        size = batch if index is None else len(index)
        return engine.run(loop, TrackingInputs(*members(inputs, index), clock.leaves((size,), dtype)), size, backend,
                          devices)

    if dt is not None:
        for f in (fish, fish_after):
            warn_if_unstable(f.fin, seconds("dt", dt))
        out = run(seconds("dt", dt), None)
    else:
        out = by_step(np.minimum(default_step(fish.fin, DEFAULT_DT), default_step(fish_after.fin, DEFAULT_DT)), run)
    return jax.tree.map(lambda x: x[0], out) if unbatched else out
