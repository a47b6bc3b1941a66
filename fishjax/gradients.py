"""Gradients of swim metrics through the JAX simulator, memory bounded over long swims.

The JAX path of the open-loop swim (``loops.swim.swim_loop`` run by ``engine.scan``,
metrics from ``metrics.summarize``) is differentiable end to end; the C kernel
(``backend="cpu-kernel"``) is not, so everything here runs ``lax.scan``. Functional style
(as optax / evosax): builders return pure functions you can ``jax.jit`` and ``jax.vmap``.

- :func:`metric_fn` ``(metric, duration, dt, ...) -> f(fish, controller) -> scalar``: one
  member's metric (``"speed"`` m/s, ``"efficiency"``, ... or a callable on the metrics dict).
- :func:`select` picks leaves of ``(fish, controller)`` by name
  (``"fish.fin.joint_stiffness"``, ``"controller.amplitude"``) and gives the function that
  puts them back; :func:`prototype_sinusoid` is the chapter-3 parametrisation (Young's
  modulus in Pa, which is not a leaf: it enters through eq. 3.3 and the damping).
- :func:`value_and_grad` ``(f) -> g(theta) -> (value, grads, feasible)``.
- :func:`ascend`: optax (default Adam) on many starts in one vmapped, jitted call.

Memory. Reverse mode through ``lax.scan`` keeps every step's residuals: a 10 s swim at
dt = 1 ms stores 10,000 RK4 steps. With ``remat=True`` (the default) each record interval
(``record_dt``, 50 ms = 50 steps) is a ``jax.checkpoint``: the backward pass keeps one carry
per record and recomputes one interval at a time, so memory grows with the number of
records, not of steps, for about one extra forward swim of compute (measured: no slower
than keeping everything; tests/test_gradients.py and benchmarks/gradients.py measure the
memory, docs/gradients.md has the numbers). Choose ``record_dt`` near sqrt(duration x dt)
to balance the two parts of the memory.

Divergence. A swim that diverges (non-finite state, body speed > 5 m/s, joint rate >
2000 rad/s) or a traced parameter outside its valid range (``validate.within``, e.g. a
negative modulus) makes the value NaN *and* every gradient that depends on the parameters
NaN (the value is multiplied by NaN, not masked with ``where``, whose gradient would be a
silent zero); :func:`value_and_grad` returns ``feasible = False`` for it and for any
non-finite gradient, with all its gradients NaN.
"""
from __future__ import annotations

import math
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import validate
from .engine import scan
from .loops.swim import SwimInputs, raw_result, swim_loop
from .metrics import METRICS, summarize
from .physics.integrator import default_dt


def _positive_seconds(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(float(value)) or float(value) <= 0:
        raise ValueError(f"{name} must be a positive finite number of seconds, got {value!r}")
    return float(value)


def metric_fn(metric="speed", duration: float = 2.0, dt: float | None = None, *, window_start=None,
              record_dt: float = 0.05, initial_speed: float = 0.0, anchored: bool = False,
              integrator: str = "rk4", remat: bool = True, has_aux: bool = False) -> Callable:
    """``f(fish, controller) -> scalar``: one swim's ``metric`` on the JAX path, differentiable.

    ``metric``: a name in :data:`METRICS` (``"speed"``, m/s, displacement over the window
    divided by its length; ``"efficiency"``; ``"water_power"``, W; ...) or a callable
    ``metrics dict -> scalar`` (e.g. ``lambda m: m["speed"] - 0.1 * m["actuator_power"]``).
    ``duration`` (s), ``dt`` (s, default ``simulate.default_dt(N)``), ``window_start`` (s,
    default ``duration / 2``), ``record_dt`` (s, the rematerialisation interval and the
    record spacing), ``initial_speed`` (m/s), ``anchored``, ``integrator`` as in
    ``fishjax.evaluate``. ``remat``: checkpoint each record interval (memory ~ records,
    not steps; see the module docstring).

    ``fish`` and ``controller`` are one member (a fin's segment arrays of shape (N,)); use
    ``jax.vmap`` for many. The value is NaN, with NaN gradients, when the swim diverges or
    a traced parameter is out of range. ``has_aux=True`` returns ``(scalar, aux)`` with
    ``aux = {"feasible": bool, "metrics": every metric}`` (for ``jax.value_and_grad(...,
    has_aux=True)`` and :func:`value_and_grad`).
    """
    if isinstance(metric, str):
        if metric not in METRICS:
            raise ValueError(f"metric must be one of {METRICS} or a callable on the metrics dict, got {metric!r}")
        pick = lambda m: m[metric]
    elif callable(metric):
        pick = metric
    else:
        raise ValueError(f"metric must be one of {METRICS} or a callable on the metrics dict, got {metric!r}")
    duration = _positive_seconds("duration", duration)
    record_dt = _positive_seconds("record_dt", record_dt)
    dt_given = None if dt is None else _positive_seconds("dt", dt)
    if window_start is not None:
        window_start = float(window_start)
    for name, flag in (("anchored", anchored), ("remat", remat), ("has_aux", has_aux)):
        if not isinstance(flag, (bool, np.bool_)):
            raise ValueError(f"{name} must be True or False, got {flag!r}")
    validate.check("initial_speed", initial_speed, validate.real("m/s"), scalar=True)
    if integrator not in ("rk4", "euler"):
        raise ValueError(f"integrator must be 'rk4' or 'euler', got {integrator!r}")

    def f(fish, controller):
        _one_member(fish, controller)
        n = fish.n_segments
        step = default_dt(n) if dt_given is None else dt_given
        loop, clock = swim_loop(duration, step, window_start, record_dt, bool(anchored), integrator)
        dtype = jnp.result_type(fish.fin.segment_length)
        if not jnp.issubdtype(dtype, jnp.floating):
            raise ValueError(f"fish.fin.segment_length must be floating point (m), got dtype {dtype}")
        clock = clock.leaves((), dtype)
        p = SwimInputs(fish, controller, jnp.asarray(initial_speed, dtype), clock)
        carry, record = scan(loop, p, remat=bool(remat))
        raw = raw_result(carry, record, clock.window)
        feasible = ~raw["diverged"] & validate.within((fish, controller))
        raw["diverged"] = jnp.zeros_like(raw["diverged"])  # unmasked metrics: mask by poisoning below
        metrics = summarize(raw)
        del metrics["feasible"]
        value = jnp.asarray(pick(metrics))
        if value.shape != ():
            raise ValueError(f"metric must give a scalar per member, got shape {value.shape}")
        # NaN x value, not where(): a where's gradient would be a silent zero for a diverged swim
        value = value * jnp.where(feasible, 1.0, jnp.nan).astype(value.dtype)
        feasible = feasible & jnp.isfinite(value)
        return (value, dict(feasible=feasible, metrics=metrics)) if has_aux else value

    return f


def _one_member(fish, controller):
    """Raise naming the first leaf that carries a batch axis (rank above its core rank)."""
    from .loops.batch import leaf_ranks

    tree = dict(fish=fish, controller=controller)
    ranks = dict(fish=leaf_ranks(fish), controller=leaf_ranks(controller))
    for (path, leaf), rank in zip(jax.tree_util.tree_flatten_with_path(tree)[0], jax.tree.leaves(ranks)):
        if jnp.ndim(leaf) != rank:
            raise ValueError(f"{_name(path)} has shape {jnp.shape(leaf)} (rank {rank} per member): metric_fn takes "
                             "one member; use jax.vmap over a batch")


def value_and_grad(fn: Callable) -> Callable:
    """``g(theta) -> (value, grads, feasible)`` for ``fn(theta) -> (scalar, aux)`` with
    ``aux["feasible"]`` (a :func:`metric_fn` with ``has_aux=True``, composed with a builder
    such as :func:`prototype_sinusoid` or :func:`select`'s), or for ``fn(theta) -> scalar``
    (a :func:`metric_fn` without ``has_aux``): its value is NaN where the swim is not
    feasible, so feasible = a finite value. Anything else raises one
    ``validate.ParameterTypeError`` (a TypeError and a ValueError) saying what to return.

    ``grads`` has ``theta``'s structure (units: metric per unit of each leaf, e.g. m/s per
    Pa). ``feasible`` is False when the swim diverged, a parameter is out of range, or any
    gradient is non-finite; then the value and every gradient are NaN, never data."""

    def with_aux(theta):
        out = fn(theta)
        if isinstance(out, tuple) and len(out) == 2 and isinstance(out[1], dict) and "feasible" in out[1]:
            return out
        if hasattr(out, "shape") and jnp.shape(out) == ():
            return out, dict(feasible=jnp.isfinite(out))
        raise validate.ParameterTypeError(
            "value_and_grad: fn must return a scalar metric or (scalar, aux) with aux['feasible'] "
            f"(metric_fn(..., has_aux=True) gives that), got {_shape_of(out)}")

    vg = jax.value_and_grad(with_aux, has_aux=True)
    return lambda theta: checked(*vg(theta))


def _shape_of(out) -> str:
    """``fn``'s output for an error message: its type and shapes, not its (traced) values."""
    if isinstance(out, tuple):
        return f"a tuple of {len(out)}: ({', '.join(_shape_of(x) for x in out)})"
    if isinstance(out, dict):
        return f"a dict with keys {sorted(map(str, out))}"
    return f"an array of shape {jnp.shape(out)}" if hasattr(out, "shape") else f"a {type(out).__name__}"


def checked(value_aux, grads):
    """``(value, grads, feasible)`` from ``jax.value_and_grad(fn, has_aux=True)``'s output
    ``((value, aux), grads)``: feasible = ``aux["feasible"]``, a finite value and every gradient
    finite;
    where not feasible the value and all gradients are NaN."""
    value, aux = value_aux
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(grads)] or [jnp.bool_(True)]))
    feasible = jnp.asarray(aux["feasible"]) & finite & jnp.isfinite(value)
    nan = lambda x: jnp.where(feasible, x, jnp.nan)
    return nan(value), jax.tree.map(nan, grads), feasible


def _name(path) -> str:
    parts = []
    for k in path:
        if isinstance(k, jax.tree_util.DictKey):
            parts.append(str(k.key))
        elif isinstance(k, jax.tree_util.GetAttrKey):
            parts.append(k.name)
        elif isinstance(k, jax.tree_util.SequenceKey):
            parts.append(str(k.idx))
        else:
            parts.append(str(k))
    return ".".join(parts)


def leaf_names(fish, controller) -> list[str]:
    """Every differentiable leaf of ``(fish, controller)`` by name, e.g.
    ``"fish.fin.joint_stiffness"`` (N m/rad), ``"fish.body.drag_coefficient"``,
    ``"fish.actuator.rate_limit"`` (rad/s), ``"controller.frequency"`` (Hz)."""
    flat, _ = jax.tree_util.tree_flatten_with_path(dict(fish=fish, controller=controller))
    return [_name(p) for p, _ in flat]


def select(fish, controller, names):
    """``(theta, build)``: the leaves named in ``names`` (see :func:`leaf_names`) as a dict
    ``{name: array}``, and ``build(theta) -> (fish, controller)`` with them replaced (the
    other leaves fixed). Differentiate ``f(*build(theta))``. Raises naming an unknown leaf."""
    tree = dict(fish=fish, controller=controller)
    flat, treedef = jax.tree_util.tree_flatten_with_path(tree)
    keys = [_name(p) for p, _ in flat]
    names = [names] if isinstance(names, str) else list(names)
    if not names:
        raise ValueError("names must name at least one leaf")
    for n in names:
        if n not in keys:
            raise ValueError(f"no leaf named {n!r}; the leaves are {keys}")
    index = {k: i for i, k in enumerate(keys)}
    leaves = [x for _, x in flat]
    theta = {n: jnp.asarray(leaves[index[n]], jnp.result_type(leaves[index[n]], float)) for n in names}

    def build(theta):
        unknown = set(theta) - set(names)
        if unknown:
            raise ValueError(f"theta has leaves {sorted(unknown)} that select() was not given ({names})")
        new = list(leaves)
        for n, v in theta.items():
            new[index[n]] = v
        out = jax.tree_util.tree_unflatten(treedef, new)
        return out["fish"], out["controller"]

    return theta, build


#: the chapter-3 parameters of :func:`prototype_sinusoid` and their units
PROTOTYPE_PARAMETERS = dict(modulus="Pa", amplitude="rad", frequency="Hz", bias="rad")


def prototype_sinusoid(n_segments: int = 3, **fixed):
    """``build(theta) -> (fish, controller)``: the chapter-3 servo prototype
    (``robots.servo_prototype``) under a sinusoid (eq. 3.4). ``theta`` is a dict with any of
    ``modulus`` (Pa; the fin's springs and dampers follow by eq. 3.3 and ``fin.segment_fin``),
    ``amplitude`` (rad), ``frequency`` (Hz), ``bias`` (rad); the others take ``fixed``'s
    values or the defaults 1.9 GPa, 30 degrees, 0.9 Hz, 0 rad."""
    from . import robots
    from .control.signals import Sinusoid

    n_segments = validate.count("n_segments", n_segments, 1, 15)
    base = dict(modulus=1.9e9, amplitude=float(np.deg2rad(30.0)), frequency=0.9, bias=0.0)
    for k, v in fixed.items():
        if k not in base:
            raise ValueError(f"unknown parameter {k!r}; prototype_sinusoid takes {PROTOTYPE_PARAMETERS}")
        base[k] = v

    def build(theta):
        unknown = set(theta) - set(base)
        if unknown:
            raise ValueError(f"unknown parameters {sorted(unknown)}; prototype_sinusoid takes {PROTOTYPE_PARAMETERS}")
        p = {**base, **theta}
        fish = robots.servo_prototype(n_segments, modulus=p["modulus"])
        return fish, Sinusoid(amplitude=p["amplitude"], frequency=p["frequency"], bias=p["bias"])

    return build


def ascend(fn: Callable, theta0, steps: int, optimizer=None, *, maximize: bool = True, lower=None, upper=None,
           backtrack: float = 0.5):
    """Gradient ascent (or descent) of ``fn(theta) -> (scalar, aux)`` from many starts at
    once: ``theta0`` leaves carry a leading axis of starts; one jitted, vmapped call.

    ``optimizer``: an optax ``GradientTransformation`` (default ``optax.adam(0.05)``; pick
    theta's units so that such a step is sensible, e.g. a gene in [0, 1]). ``lower`` /
    ``upper``: pytrees or scalars the iterate is clipped to after each update (projected
    gradient). An infeasible evaluation (divergence, out-of-range, non-finite gradient)
    is never used as a gradient: that start returns to its previous iterate, its optimiser
    state is kept and its later steps are scaled by ``backtrack`` (halved by default). A
    start that is infeasible at its first evaluation has no previous iterate and stays put
    (its ``best_value`` stays NaN): start inside the feasible region.

    Returns ``dict(theta [steps, starts, ...], value [steps, starts], feasible [steps,
    starts], best_theta, best_value)``: row ``i`` is the i-th evaluation (one swim + its
    gradient per start), ``best_*`` the best feasible evaluation per start (NaN if none).
    """
    import optax

    steps = validate.count("steps", steps, 1)
    if not 0.0 < backtrack <= 1.0:
        raise ValueError(f"backtrack must be in (0, 1], got {backtrack!r}")
    optimizer = optax.adam(0.05) if optimizer is None else optimizer
    sign = 1.0 if maximize else -1.0
    vg = jax.vmap(value_and_grad(fn))
    theta0 = jax.tree.map(lambda x: jnp.asarray(x, jnp.result_type(x, float)), theta0)
    starts = {jnp.shape(x)[0] if jnp.ndim(x) else None for x in jax.tree.leaves(theta0)}
    if len(starts) != 1 or None in starts:
        raise ValueError(f"every leaf of theta0 needs the same leading axis of starts, got shapes "
                         f"{[jnp.shape(x) for x in jax.tree.leaves(theta0)]}")
    lo = None if lower is None else jax.tree.map(jnp.asarray, lower)
    hi = None if upper is None else jax.tree.map(jnp.asarray, upper)

    def project(theta):
        if lo is not None:
            theta = jax.tree.map(jnp.maximum, theta, lo) if jax.tree.structure(lo) == jax.tree.structure(theta) \
                else jax.tree.map(lambda x: jnp.maximum(x, lo), theta)
        if hi is not None:
            theta = jax.tree.map(jnp.minimum, theta, hi) if jax.tree.structure(hi) == jax.tree.structure(theta) \
                else jax.tree.map(lambda x: jnp.minimum(x, hi), theta)
        return theta

    def pick(mask, a, b):
        return jax.tree.map(lambda x, y: jnp.where(mask.reshape(mask.shape + (1,) * (x.ndim - 1)), x, y), a, b)

    @jax.jit
    def step(carry):
        theta, prev, opt, scale, best_t, best_v = carry
        value, grads, ok = vg(theta)
        # an infeasible start goes back to its previous iterate with a shorter step
        back = ~ok
        theta_used = pick(back, prev, theta)
        scale = jnp.where(back, scale * backtrack, scale)
        grads = jax.tree.map(lambda g: jnp.where(ok.reshape(ok.shape + (1,) * (g.ndim - 1)), -sign * g, 0.0), grads)
        upd, opt_new = jax.vmap(optimizer.update)(grads, opt, theta_used)
        upd = jax.tree.map(lambda u: u * scale.reshape(scale.shape + (1,) * (u.ndim - 1)).astype(u.dtype), upd)
        opt = pick(ok, opt_new, opt)
        nxt = project(optax.apply_updates(theta_used, upd))
        better = ok & ~(sign * value <= sign * best_v)  # best_v NaN at first: any feasible value wins
        best_t = pick(better, theta, best_t)
        best_v = jnp.where(better, value, best_v)
        return (nxt, theta_used, opt, scale, best_t, best_v), (theta, value, ok)

    # one jitted step in a Python loop (not a scan over steps): the compiled program does not
    # depend on ``steps``, so runs of any length share it (and the persistent XLA cache)
    theta0 = project(theta0)
    n = jax.tree.leaves(theta0)[0].shape[0]
    dtype = jnp.result_type(*jax.tree.leaves(theta0))
    carry = (theta0, theta0, jax.vmap(optimizer.init)(theta0), jnp.ones(n, dtype),
             jax.tree.map(lambda x: jnp.full_like(x, jnp.nan), theta0), jnp.full(n, jnp.nan, dtype))
    history = []
    for _ in range(steps):
        carry, row = step(carry)
        history.append(row)
    hist_t, hist_v, hist_ok = jax.tree.map(lambda *xs: jnp.stack(xs), *history)
    return dict(theta=hist_t, value=hist_v, feasible=hist_ok, best_theta=carry[4], best_value=carry[5])
