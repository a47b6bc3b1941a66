"""One-call batch evaluation: any leaf of the fish or controller may carry a batch axis.

Leaves are broadcast to a common leading batch axis, the batch is split into equal parts,
one per device (``jax.devices()``: the CPU cores when ``XLA_FLAGS`` exposes them, or GPUs),
and one compiled call runs each part (``engine.across_devices``: one host thread per device) --
on the JAX path; the C-kernel path (``fishjax.engine``) runs the whole batch in one call
threaded over the cores. Very large batches run in equal chunks so memory stays bounded.
"""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from . import engine
from .physics.simulate import clock_leaves, default_dt, default_step, swim_loop, warn_if_unstable


def _leaf_ranks(tree):
    """Pytree of core (unbatched) ranks: fields declared ``struct.field(metadata={'rank': k})``
    have rank k, every other array field rank 0."""
    if dataclasses.is_dataclass(tree):
        changes = {}
        for f in dataclasses.fields(tree):
            if not f.metadata.get("pytree_node", True):
                continue
            value = getattr(tree, f.name)
            changes[f.name] = _leaf_ranks(value) if dataclasses.is_dataclass(value) else f.metadata.get("rank", 0)
        return tree.replace(**changes)
    return 0


def broadcast_batch(*trees):
    """Broadcast all leaves to one leading batch axis. Returns (trees, batch_size).

    A leaf is batched when its rank is its core rank + 1; all batched leaves must agree on
    the batch size. Raises ValueError naming the offending field otherwise.
    """
    sizes = {}

    def inspect(path, leaf, rank):
        nd = np.ndim(leaf)
        name = jax.tree_util.keystr(path)
        if nd == rank + 1:
            sizes[name] = np.shape(leaf)[0]
        elif nd != rank:
            raise ValueError(f"{name} has shape {np.shape(leaf)}: expected rank {rank} (one member) or {rank + 1} (a batch)")

    for tree in trees:
        jax.tree_util.tree_map_with_path(inspect, tree, _leaf_ranks(tree))
    if len(set(sizes.values())) > 1:
        raise ValueError(f"batched leaves disagree on the batch size: {sizes}")
    batch = next(iter(sizes.values()), None)
    unbatched = batch is None
    batch = 1 if unbatched else batch

    def expand(leaf, rank):
        leaf = jnp.asarray(leaf)
        return jnp.broadcast_to(leaf, (batch,) + leaf.shape[leaf.ndim - rank :])

    out = tuple(jax.tree.map(expand, t, _leaf_ranks(t)) for t in trees)
    return out, batch, unbatched




def seconds(name, value) -> float:
    """A time argument (s) as a Python float, so it keys compile caches by value (a NumPy
    or 0-d JAX scalar of the same value is the same key). Raises naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating, np.ndarray, jax.Array)):
        raise ValueError(f"{name} must be a positive finite number of seconds, got {value!r}")
    if np.ndim(value) != 0 or not np.isrealobj(value):
        raise ValueError(f"{name} must be a positive finite real scalar (s), got {value!r}")
    return float(value)


def by_step(steps, run):
    """``run(dt, index)`` over the members (batch-first, ``index`` an int array) that share
    each distinct step of ``steps`` (s, one per member), the outputs (pytrees with the
    members on axis 0) put back in member order. One step: one ``run(dt, None)`` call."""
    steps = np.asarray(steps, float).reshape(-1)
    values = np.unique(steps)
    if len(values) == 1:
        return run(float(values[0]), None)
    parts = [(index, run(float(v), index)) for v in values for index in [np.flatnonzero(steps == v)]]

    def assemble(*leaves):
        out = np.empty((len(steps),) + np.shape(leaves[0])[1:], np.asarray(leaves[0]).dtype)
        for (index, _), leaf in zip(parts, leaves):
            out[index] = leaf
        return out

    return jax.tree.map(assemble, *[p for _, p in parts])


def members(tree, index):
    """The members ``index`` of a batch-first pytree (all of it for ``index=None``)."""
    return tree if index is None else jax.tree.map(lambda x: jnp.asarray(x)[index], tree)


def evaluate(
    fish,
    controller,
    duration: float = 10.0,
    *,
    initial_speed=0.0,
    dt: float | None = None,
    max_dt: float | None = None,
    window_start: float | None = None,
    record_dt: float = 0.05,
    anchored: bool = False,
    integrator: str = "rk4",
    devices=None,
    backend: str | None = None,
):
    """Metrics for every member of a batch of robots x controllers, in one compiled call.

    Any leaf may carry a leading batch axis. Returns a dict of arrays with that leading
    batch axis (none if nothing was batched): the metrics of ``fishjax.metrics`` plus
    ``record``, the trajectory every ``record_dt`` s, shape (batch, samples). ``dt`` (s):
    without it each member gets ``physics.simulate.default_step``: the segment-count
    default ``default_dt(N)`` (1 ms up to 9 segments, less for finer fins), halved for a fin
    too stiff for it (members grouped by step; a fin fine at the default keeps it exactly);
    ``max_dt`` (s) replaces that default as the base (a search's step setting: a fin fine at
    ``max_dt`` swims at exactly ``max_dt``, a stiffer one at ``max_dt / 2**k``). An explicit
    ``dt`` is used as given, with a warning (once) when a member's fastest joint rate x
    ``dt`` exceeds ``physics.simulate.STABLE_RATE_DT``: such a swim can be spurious and
    bounded, which no divergence test catches (docs/model.md).
    ``backend``: "auto" (default, or ``$FISHJAX_BACKEND``), "cpu-kernel" or "jax" (see
    ``fishjax.engine``); on the JAX path ``devices`` (default all of ``jax.devices()``)
    share the batch.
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
        loop, clock = swim_loop(duration, seconds("dt", step), window_start, record_dt, bool(anchored), integrator)
        size = batch if index is None else len(index)
        clock = clock_leaves(clock, (size,), jnp.result_type(fish.fin.segment_length))
        return engine.run(loop, (*members((fish, controller, initial_speed), index), clock), size, backend, devices)

    out = run(dt, None) if dt is not None else by_step(steps, run)
    return jax.tree.map(lambda x: x[0], out) if unbatched else out
