"""Batches: leaves broadcast to one leading batch axis, members grouped by time step, and
the batch-last layout the physics sees."""
from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import validate


def leaf_ranks(tree):
    """Pytree of core (unbatched) ranks: fields declared ``struct.field(metadata={'rank': k})``
    have rank k, every other array field rank 0 (a tree of ints, e.g. 0 for a mass: built
    ``validate.unchecked()``, since ranks are not parameter values)."""
    if dataclasses.is_dataclass(tree):
        changes = {}
        for f in dataclasses.fields(tree):
            if not f.metadata.get("pytree_node", True):
                continue
            value = getattr(tree, f.name)
            changes[f.name] = leaf_ranks(value) if dataclasses.is_dataclass(value) else f.metadata.get("rank", 0)
        with validate.unchecked():
            return tree.replace(**changes)
    return 0


def broadcast_batch(*trees: Any) -> tuple[tuple[Any, ...], int, bool]:
    """Broadcast all leaves to one leading batch axis. Returns (trees, batch_size,
    unbatched): ``unbatched`` when no leaf had a batch axis (``batch_size`` is then 1).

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
        jax.tree_util.tree_map_with_path(inspect, tree, leaf_ranks(tree))
    if len(set(sizes.values())) > 1:
        raise ValueError(f"batched leaves disagree on the batch size: {sizes}")
    batch = next(iter(sizes.values()), None)
    unbatched = batch is None
    batch = 1 if unbatched else batch

    def expand(leaf, rank):
        leaf = jnp.asarray(leaf)
        return jnp.broadcast_to(leaf, (batch,) + leaf.shape[leaf.ndim - rank :])

    out = tuple(jax.tree.map(expand, t, leaf_ranks(t)) for t in trees)
    return out, batch, unbatched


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


def fish_last(p):
    """Loop inputs (a struct with ``fish`` and ``fish_after``) with the two fish moved
    batch-last for ``articulated.dynamics``: the layout of the closed loops."""
    return p.replace(fish=batch_last(p.fish), fish_after=batch_last(p.fish_after))


def batch_last(tree):
    """Move every leaf's leading batch axis to the end (the layout of ``articulated.dynamics``)."""
    return jax.tree.map(lambda x: jnp.moveaxis(jnp.asarray(x), 0, -1), tree)
