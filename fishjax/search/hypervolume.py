"""Hypervolume (minimisation; points not strictly better than ``ref`` in every
objective contribute nothing)."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .operators import sanitize


def hypervolume_2d(points, ref, mask=None):
    """Exact 2-D hypervolume, jit/vmap-able: sort by f1, sweep with a running min of f2.

    ``mask`` (bool [N]) excludes rows, e.g. infeasible ones."""
    f = sanitize(points)
    ref = jnp.asarray(ref, jnp.float32)
    ok = jnp.all(f < ref, axis=1)
    if mask is not None:
        ok = ok & mask
    f = jnp.where(ok[:, None], f, ref)
    order = jnp.lexsort((f[:, 1], f[:, 0]))
    f0, f1 = f[order, 0], f[order, 1]
    width = jnp.concatenate([f0[1:], ref[:1]]) - f0
    height = ref[1] - jax.lax.cummin(f1)
    return jnp.sum(width * height)


def hypervolume_2d_np(points, ref, mask=None) -> np.ndarray:
    """:func:`hypervolume_2d` in NumPy float64, batched over leading axes: ``points``
    ``[..., N, 2]``, ``mask`` ``[..., N]`` -> ``[...]``."""
    f = np.asarray(points, np.float64)
    f = np.where(np.isnan(f), np.inf, f)
    ref = np.asarray(ref, np.float64)
    ok = np.all(f < ref, axis=-1)
    if mask is not None:
        ok = ok & np.asarray(mask, bool)
    f = np.where(ok[..., None], f, ref)
    order = np.lexsort((f[..., 1], f[..., 0]), axis=-1)
    f0 = np.take_along_axis(f[..., 0], order, axis=-1)
    f1 = np.take_along_axis(f[..., 1], order, axis=-1)
    width = np.concatenate([f0[..., 1:], np.broadcast_to(ref[0], f0.shape[:-1] + (1,))], axis=-1) - f0
    height = ref[1] - np.minimum.accumulate(f1, axis=-1)
    return np.sum(width * height, axis=-1)


def hypervolume(points, ref, mask=None) -> float:
    """Exact hypervolume for any number of objectives (NumPy; moocore for M > 2)."""
    f = np.asarray(points, np.float64)
    ref = np.asarray(ref, np.float64)
    keep = np.all(f < ref, axis=1) & ~np.isnan(f).any(axis=1)
    if mask is not None:
        keep &= np.asarray(mask, bool)
    f = f[keep]
    if len(f) == 0:
        return 0.0
    if f.shape[1] == 2:
        return float(hypervolume_2d_np(f, ref))
    import moocore

    return float(moocore.hypervolume(f, ref=ref))
