"""Fixed-step integration of fish + controller inside ``lax.scan``, with running metrics.

The scan carries the state and a handful of running integrals over the evaluation window
(so memory does not grow with the horizon) and records a decimated trajectory for plots and
turning-radius fits. Leaves may carry trailing batch axes (components first, batch last,
as in ``articulated.dynamics``); ``fishjax.evaluate`` arranges that from a leading batch axis.
"""
from __future__ import annotations

import functools
import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from .. import validate
from ..engine import Loop, scan
from ..metrics import record_times, summarize
from .articulated import dynamics
from .model import Fish

DEFAULT_DT = 1e-3  # s; chosen by the convergence study in docs/model.md (N <= 9)
#: (most segments, dt s): the default step for finer fins. Measured on the prototype fin,
#: 0.1-10 GPa, 30 deg at 0.9 Hz (session 5): at 1 ms 2 of 16 moduli diverge at N = 10 and
#: 7 at N = 15; at 0.5 ms all swim up to N = 12; 0.25 ms for N = 13-15.
STABLE_DT = ((9, 1e-3), (12, 5e-4), (15, 2.5e-4))


def default_dt(n_segments: int) -> float:
    """The default RK4 step (s) for a fin of ``n_segments`` (see ``STABLE_DT``)."""
    for most, dt in STABLE_DT:
        if n_segments <= most:
            return dt
    return STABLE_DT[-1][1]
#: RK4 step bound: fastest joint rate (``fin.joint_rates``) x dt <= this. Measured on the
#: chapter-7 3-segment fins (session 6): at 2 ms a 3 cm x 0.5 cm, 3 GPa fin (rate x dt 1.03)
#: swims as at 0.25 ms, while a 2 cm x 0.5 cm, 0.825 GPa fin (1.21) swims a spurious, bounded
#: 4.9 cm/s at every frequency (0.02-0.43 cm/s at 1 ms and below) that no divergence test
#: catches; 0.5 keeps a factor 2 from that edge.
STABLE_RATE_DT = 0.5


def stable_dt(fin, dt_max: float, limit: float = STABLE_RATE_DT):
    """Per member, the largest ``dt_max / 2**k`` (k >= 0) with fastest joint rate x dt <=
    ``limit``: an array over the fin's batch shape (s)."""
    k = np.maximum(0, np.ceil(np.log2(np.maximum(_fastest_rate(fin) * dt_max / limit, 1e-300))))
    return dt_max / 2.0 ** k


def _fastest_rate(fin):
    """Per member, the fastest joint rate (rad/s, ``fin.joint_rates``; 0 without joints)."""
    from .fin import joint_rates

    return np.asarray(jnp.max(joint_rates(fin), axis=-1, initial=0.0), float)


#: The default step halves at most this often (a fin that needs a step 2**8 = 256 times finer
#: than the default is an error that names the step, not a silent 256-fold slower swim).
MAX_HALVINGS = 8


def default_step(fin, base: float):
    """The default RK4 step (s) of each member of ``fin`` (leaves batch-first, (..., N)):
    ``base`` where its fastest joint rate x ``base`` <= ``STABLE_RATE_DT``, else halved to
    that bound (``stable_dt``).

    Chosen, not refused: fins in the documented ranges (N = 1..15, moduli up to 1e12 Pa on
    the prototype fin, commands up to 720 deg at 20 Hz) diverge at any fixed table step once
    stiff enough (the chain's fastest mode is ~4 x the joint rate at N >= 9, and RK4
    diverges at rate x dt 0.70-0.75; measured, docs/model.md), so a step from the fin lets
    them swim where an error would only move the same computation to the caller; a fin fine
    at ``base`` keeps exactly ``base`` (bit-identical results). 0.5 is chapter 7's bound
    (accurate there, a factor 1.4 inside the divergence edge). A member whose parameters are
    out of range (``validate.within``: flagged infeasible anyway) keeps ``base``. Raises
    ``ParameterError`` naming the ``dt`` to pass when a fin would need more than
    ``MAX_HALVINGS`` halvings. Returns an array over the fin's batch shape."""
    steps = np.where(np.asarray(validate.within(fin, batch_last=False)), stable_dt(fin, base), base)
    if np.any(steps < base / 2.0 ** MAX_HALVINGS):
        i = np.unravel_index(int(np.argmin(steps)), steps.shape)
        member = f"member {[int(j) for j in i]}" if steps.ndim else "the fin"
        raise validate.ParameterError(
            f"dt: {member} is too stiff for a default step: its fastest joint rate "
            f"{_fastest_rate(fin)[i]:.3g} rad/s needs dt <= {steps[i]:.3g} s (rate x dt <= {STABLE_RATE_DT}), "
            f"1/{base / steps[i]:.0f} of the default {base:g} s; pass dt={float(steps[i])!r} explicitly "
            "(or a softer fin)")
    return steps


def warn_if_unstable(fin, dt: float) -> None:
    """Warn (once per message) when a member of ``fin`` (leaves batch-first) has fastest
    joint rate x ``dt`` above ``STABLE_RATE_DT`` (an explicit step the fin is too stiff for)."""
    product = _fastest_rate(fin) * dt
    bad = int(np.sum(np.asarray(validate.within(fin, batch_last=False)) & (product > STABLE_RATE_DT)))
    if bad:
        warnings.warn(f"dt={dt:g} s is too coarse for {bad} member(s) (fastest joint rate x dt up to "
                   f"{float(np.max(product)):.2f} > {STABLE_RATE_DT}): their swims can be spurious; pass "
                   "max_dt instead of dt for a step chosen per member", RuntimeWarning, stacklevel=3)


MAX_SPEED = 5.0  # m/s; a body speed above this is divergence, not swimming
MAX_RATE = 2e3  # rad/s; a joint rate above this is divergence


_RK4_NODES = (0.0, 0.5, 0.5, 1.0)
_RK4_WEIGHTS = (1 / 6, 1 / 3, 1 / 3, 1 / 6)


def rk4_step(rhs, t, y, dt):
    """One classical RK4 step of ``y' = rhs(t, y)[0]`` (``rhs`` returns ``(dy, aux)``; y any
    pytree). Returns ``(y(t + dt), aux of the first stage)``. The four stages run as a
    4-iteration ``lax.scan`` over one traced ``rhs``, so XLA compiles the right-hand side
    once instead of four times (compile time drops about 3x; run time is unchanged within
    noise, see docs/model.md)."""
    zeros = jax.tree.map(jnp.zeros_like, y)

    def stage(carry, node_weight):
        acc, k_prev = carry
        node, weight = node_weight
        k, aux = rhs(t + node * dt, jax.tree.map(lambda a, b: a + (node * dt) * b, y, k_prev))
        return (jax.tree.map(lambda a, b: a + weight * b, acc, k), k), aux

    nodes = jnp.asarray(_RK4_NODES, jnp.result_type(dt))
    weights = jnp.asarray(_RK4_WEIGHTS, jnp.result_type(dt))
    (incr, _), aux = jax.lax.scan(stage, (zeros, zeros), (nodes, weights))
    return jax.tree.map(lambda a, b: a + dt * b, y, incr), jax.tree.map(lambda x: x[0], aux)


def _steps(duration: float, dt: float, record_dt: float):
    for name, value in (("duration", duration), ("dt", dt), ("record_dt", record_dt)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite number of seconds, got {value!r}")
    per_record = round(record_dt / dt)
    n_records = round(duration / record_dt)
    if per_record < 1 or abs(per_record * dt - record_dt) > 1e-9 * record_dt:
        raise ValueError(f"record_dt={record_dt} s must be a whole multiple of dt={dt} s")
    if n_records < 1 or abs(n_records * record_dt - duration) > 1e-9 * duration:
        raise ValueError(f"duration={duration} s must be a whole multiple of record_dt={record_dt} s")
    return n_records, per_record


def _window(duration, dt, window_start):
    if window_start is None:
        window_start = 0.5 * duration
    if not 0.0 <= window_start < duration:
        raise ValueError(f"window_start must lie in [0, duration={duration}) s, got {window_start}")
    return round(window_start / dt)


def swim_loop(duration: float, dt: float, window_start, record_dt: float, anchored: bool, integrator: str):
    """The open-loop swim as an ``engine.Loop`` and its clock: returns ``(loop, clock)``.

    The loop runs over params ``(fish, controller, initial_speed, clock)`` (batch-first;
    the functions see them batch-last); ``clock`` holds the time step ``dt`` (s), the
    window's first step and the window length (s), so swims of any duration share one
    compiled step. ``finish`` gives ``metrics.summarize`` of the raw result plus ``record``
    (batch, samples)."""
    n_records, per_record = _steps(duration, dt, record_dt)
    start_step = _window(duration, dt, window_start)
    clock = dict(dt=dt, start_step=start_step, per_record=per_record, window=duration - start_step * dt)
    return _swim_loop(n_records, per_record, anchored, integrator), clock


@functools.lru_cache(maxsize=64)
def _swim_loop(n_records, per_record, anchored, integrator):
    if integrator not in ("rk4", "euler"):
        raise ValueError(f"integrator must be 'rk4' or 'euler', got {integrator!r}")
    return Loop(init=_init, step=_stepper(anchored, integrator), sample=_sample, finish=_finish,
                n_records=n_records, per_record=per_record, layout=batch_last)


def clock_leaves(clock, shape, dtype):
    """The clock as arrays of ``shape``: step counts int32, times (s) in ``dtype``."""
    return {k: jnp.full(shape, v, jnp.int32 if isinstance(v, int) else dtype) for k, v in clock.items()}


def batch_last(tree):
    """Move every leaf's leading batch axis to the end (the layout of ``articulated.dynamics``)."""
    return jax.tree.map(lambda x: jnp.moveaxis(jnp.asarray(x), 0, -1), tree)


def _init(params):
    fish, controller, initial_speed, _ = params
    N = fish.n_segments
    batch = fish.fin.segment_length.shape[1:]
    dtype = jnp.result_type(fish.fin.segment_length)
    q0 = jnp.zeros((3 + N,) + batch, dtype)
    qd0 = q0.at[0].set(jnp.broadcast_to(jnp.asarray(initial_speed, dtype), batch))
    c0 = controller.init_state().astype(dtype)
    c0 = jnp.broadcast_to(c0.reshape(c0.shape + (1,) * len(batch)), c0.shape + batch)
    zero = jnp.zeros(batch, dtype)
    sums0 = dict(
        path_length=zero,
        water_work=zero,
        actuator_work=zero,
        actuator_abs_work=zero,
        force_velocity=jnp.zeros((2, 2) + batch, dtype),  # integral of F_fin V^T, N m
        fin_impulse=jnp.zeros((2,) + batch, dtype),  # integral of the fin force, N s
        max_speed=zero,
        max_rate=zero,
    )
    return (q0, qd0, c0), sums0, jnp.zeros((3,) + batch, dtype)


@functools.lru_cache(maxsize=None)
def _stepper(anchored, integrator):
    return functools.partial(_step, anchored=anchored, integrator=integrator)


def _step(params, carry, k, *, anchored, integrator):
    fish, controller, _, clock = params
    y, sums, pose_start = carry
    dtype = y[0].dtype
    dt, start_step = clock["dt"], clock["start_step"]
    t = k * dt

    def rhs(t, y):
        q, qd, c = y
        qdd, aux = dynamics(fish, q, qd, controller.command(t, c), jnp, anchored)
        return (qd, qdd, controller.state_derivative(t, c)), aux

    if integrator == "rk4":
        y_next, aux = rk4_step(rhs, t, y, dt)
    else:  # semi-implicit Euler: velocities first, then positions
        k1, aux = rhs(t, y)
        qd = y[1] + dt * k1[1]
        y_next = (y[0] + dt * qd, qd, y[2] + dt * k1[2])
    q, qd, c = y
    w = (k >= start_step).astype(dtype) * dt
    speed = jnp.sqrt(qd[0] ** 2 + qd[1] ** 2)
    F = aux["fin_force"]
    sums = dict(
        path_length=sums["path_length"] + w * speed,
        water_work=sums["water_work"] + w * aux["water_power"],
        actuator_work=sums["actuator_work"] + w * aux["actuator_power"],
        actuator_abs_work=sums["actuator_abs_work"] + w * jnp.abs(aux["actuator_power"]),
        force_velocity=sums["force_velocity"] + w * F[:, None] * qd[None, :2],
        fin_impulse=sums["fin_impulse"] + w * F,
        max_speed=jnp.maximum(sums["max_speed"], speed),
        max_rate=jnp.maximum(sums["max_rate"], jnp.max(jnp.abs(qd[3:]), axis=0)),
    )
    pose_start = jnp.where(k == start_step, q[:3], pose_start)
    return y_next, sums, pose_start


def _sample(params, carry, j):
    _, controller, _, clock = params
    q, qd, c = carry[0]
    t = j * clock["per_record"] * clock["dt"]
    return dict(t=t, x=q[0], y=q[1], psi=q[2], hinge=q[3], command=controller.command(t, c), tip=q[3:].sum(0))


def _raw(carry, record, window):
    """The raw result of a swim (see ``simulate``) from the final carry and the records."""
    y_end, sums, pose_start = carry
    q_end = y_end[0]
    batch = q_end.shape[1:]
    finite = jnp.all(jnp.isfinite(q_end), axis=0) & jnp.all(jnp.isfinite(y_end[1]), axis=0)
    for value in sums.values():
        finite &= jnp.all(jnp.isfinite(value).reshape((-1,) + batch), axis=0)
    diverged = ~finite | (sums["max_speed"] > MAX_SPEED) | (sums["max_rate"] > MAX_RATE)
    return dict(
        sums=sums,
        pose_start=pose_start,
        pose_end=q_end[:3],
        window=jnp.broadcast_to(jnp.asarray(window, q_end.dtype), batch),
        record=record,
        diverged=diverged,
    )


def _finish(params, carry, record):
    raw = _raw(carry, record, params[3]["window"])
    # a traced parameter outside its valid range (the constructors reject concrete ones) is
    # reported like a diverged swim, never returned as data
    raw["diverged"] = raw["diverged"] | ~validate.within(params[:2])
    out = summarize(raw)
    record = dict(record)
    record["t"] = record_times(record)
    out["record"] = {k: v.T for k, v in record.items()}
    return out


def simulate(
    fish: Fish,
    controller,
    duration: float = 10.0,
    *,
    dt: float | None = None,
    window_start: float | None = None,
    record_dt: float = 0.05,
    initial_speed=0.0,
    anchored: bool = False,
    integrator: str = "rk4",
):
    """Simulate one robot (or a batch-last batch) for ``duration`` s from rest at the origin,
    heading +x, with ``lax.scan`` (the JAX path; ``fishjax.evaluate`` is the batched entry).

    ``window_start`` (s, default ``duration / 2``) opens the evaluation window over which
    the running metrics are accumulated; ``initial_speed`` (m/s) is an initial surge speed;
    ``dt`` (s) defaults to ``default_dt(N)``. Returns a dict of raw window integrals, the start/end poses of the window, a trajectory
    sampled every ``record_dt`` s and a ``diverged`` flag; ``fishjax.metrics.summarize``
    turns it into speeds, powers, radii.
    """
    dt = default_dt(fish.n_segments) if dt is None else dt
    loop, clock = swim_loop(duration, dt, window_start, record_dt, anchored, integrator)
    batch = jnp.shape(fish.fin.segment_length)[1:]
    dtype = jnp.result_type(fish.fin.segment_length)
    clock = clock_leaves(clock, batch, dtype)
    p = (fish, controller, jnp.broadcast_to(jnp.asarray(initial_speed, dtype), batch), clock)
    carry, record = scan(loop, p)
    return _raw(carry, record, clock["window"])
