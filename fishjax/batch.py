"""One-call batch evaluation: any leaf of the fish or controller may carry a batch axis.

Leaves are broadcast to a common leading batch axis, the batch is split into equal parts,
one per device (``jax.devices()``: the CPU cores when ``XLA_FLAGS`` exposes them, or GPUs),
and one compiled call runs each part (:func:`across_devices`: one host thread per device) --
on the JAX path; the C-kernel path (``fishjax.engine``) runs the whole batch in one call
threaded over the cores. Very large batches run in equal chunks so memory stays bounded.

Why threads and not one sharded call: a sharded (``NamedSharding``) call deadlocks in XLA's
CPU collectives when it is issued from a ``jax.pure_callback`` -- which is how the search
driver reaches the simulator -- so the searches used to run on one core. Independent
per-device calls from threads work inside and outside callbacks, give the same numbers,
and doubled a chapter-6 DE generation on 2 cores (``benchmarks/devices.py``).
"""
from __future__ import annotations

import dataclasses
import functools
import threading
from concurrent.futures import ThreadPoolExecutor

import jax
import jax.numpy as jnp
import numpy as np

from . import engine
from .physics.simulate import clock_leaves, default_dt, default_step, swim_loop

MAX_CHUNK = 16384  # members per compiled call; larger batches run in chunks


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


def _bucket(n: int) -> int:
    """Padded batch size: n rounded up to a multiple of 2^(floor(log2 n) - 2) (at most 25 %
    padding), so nearby batch sizes share one compiled shape."""
    step = 1 << max(n.bit_length() - 3, 0)
    return -(-n // step) * step


_THREAD_PREFIX = "fishjax-device"


@functools.lru_cache(maxsize=4)
def _pool(n_threads: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(n_threads, thread_name_prefix=_THREAD_PREFIX)


def across_devices(run, n: int, devices=None, max_chunk: int = MAX_CHUNK):
    """Evaluate ``run(index)`` over ``n`` members split across ``devices`` (default all).

    ``index`` is an int array of member indices of one chunk; every chunk has the same
    length (padded by repeating member n - 1, so one compiled shape serves them all) and
    runs under ``jax.default_device`` of its device, one host thread per device. ``run``
    returns a pytree of arrays with the chunk on axis 0. Returns the chunks' outputs as
    NumPy arrays, concatenated and trimmed to ``n`` members.
    """
    devices = list(jax.devices() if devices is None else devices)
    if int(n) < 1:
        raise ValueError(f"n must be a positive number of members, got {n!r}")
    chunk = min(_bucket(-(-n // len(devices))), max_chunk)
    n_chunks = -(-n // chunk)
    work = [np.minimum(np.arange(c * chunk, (c + 1) * chunk), n - 1) for c in range(n_chunks)]

    def on_device(d):
        outs = []
        for index in work[d::len(devices)]:
            with jax.default_device(devices[d]):
                outs.append(jax.tree.map(np.asarray, run(index)))
        return outs

    if threading.current_thread().name.startswith(_THREAD_PREFIX):
        # called from a device thread (a nested call): stay on its device, no pool-in-pool deadlock
        devices = [jax.config.jax_default_device or devices[0]]
    if len(devices) == 1 or n_chunks == 1:
        per_device = [on_device(0)]
    else:
        per_device = list(_pool(len(devices)).map(on_device, range(min(len(devices), n_chunks))))
    ordered = [per_device[c % len(per_device)][c // len(per_device)] for c in range(n_chunks)]
    return jax.tree.map(lambda *xs: np.concatenate(xs)[:n], *ordered)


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
    too stiff for it (members grouped by step; a fin fine at the default keeps it exactly).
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
    steps = default_step(fish.fin, default_dt(fish.fin.segment_length.shape[-1])) if dt is None else dt

    def run(step, index):
        loop, clock = swim_loop(duration, seconds("dt", step), window_start, record_dt, bool(anchored), integrator)
        size = batch if index is None else len(index)
        clock = clock_leaves(clock, (size,), jnp.result_type(fish.fin.segment_length))
        return engine.run(loop, (*members((fish, controller, initial_speed), index), clock), size, backend, devices)

    out = run(dt, None) if dt is not None else by_step(steps, run)
    return jax.tree.map(lambda x: x[0], out) if unbatched else out
