"""One-call batch evaluation: any leaf of the fish or controller may carry a batch axis.

Leaves are broadcast to a common leading batch axis, the batch is split across all host
devices (``jax.devices()``: the CPU cores when ``XLA_FLAGS`` exposes them, or GPUs), and one
compiled ``vmap(simulate)`` runs it. Very large batches run in equal chunks so memory stays
bounded.
"""
from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .metrics import summarize
from .physics.simulate import DEFAULT_DT, simulate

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


@functools.lru_cache(maxsize=64)
def _compiled(**config):
    def run(fish, controller, initial_speed):  # leaves batch-last
        result = simulate(fish, controller, initial_speed=initial_speed, **config)
        out = summarize(result)
        record = result["record"]
        record["t"] = jnp.broadcast_to(record["t"][:, None], record["x"].shape)
        out["record"] = {k: v.T for k, v in record.items()}
        return out

    return jax.jit(run)


def evaluate(
    fish,
    controller,
    duration: float = 10.0,
    *,
    initial_speed=0.0,
    dt: float = DEFAULT_DT,
    window_start: float | None = None,
    record_dt: float = 0.05,
    anchored: bool = False,
    integrator: str = "rk4",
    devices=None,
):
    """Metrics for every member of a batch of robots x controllers, in one compiled call.

    Any leaf may carry a leading batch axis. Returns a dict of arrays with that leading
    batch axis (none if nothing was batched): the metrics of ``fishjax.metrics`` plus
    ``record``, the trajectory every ``record_dt`` s, shape (batch, samples).
    ``devices`` (default all of ``jax.devices()``) share the batch.
    """
    (fish, controller, initial_speed), batch, unbatched = broadcast_batch(
        fish, controller, jnp.asarray(initial_speed, float)
    )
    devices = list(jax.devices() if devices is None else devices)
    fn = _compiled(duration=duration, dt=dt, window_start=window_start, record_dt=record_dt,
                   anchored=anchored, integrator=integrator)
    chunk = min(_bucket(batch), MAX_CHUNK)
    chunk = -(-chunk // len(devices)) * len(devices)  # a multiple of the device count
    n_chunks = -(-batch // chunk)
    index = jnp.minimum(jnp.arange(n_chunks * chunk), batch - 1)  # pad: repeat the last member
    # components first, batch last (see physics.model), split across devices on that axis
    args = jax.tree.map(lambda x: jnp.moveaxis(x[index], 0, -1), (fish, controller, initial_speed))
    mesh = Mesh(np.array(devices), ("batch",))
    put = lambda x: jax.device_put(x, NamedSharding(mesh, PartitionSpec(*([None] * (x.ndim - 1)), "batch")))
    outs = [fn(*jax.tree.map(lambda x: put(x[..., c * chunk : (c + 1) * chunk]), args)) for c in range(n_chunks)]
    out = jax.tree.map(lambda *xs: jnp.concatenate(xs)[:batch], *outs)
    return jax.tree.map(lambda x: x[0], out) if unbatched else out
