"""Hypervolume (minimisation; points not strictly better than ``ref`` in every
objective contribute nothing).

Exact in any number of objectives M, with no dependency beyond NumPy: M = 2 a sort and a
running minimum; M >= 3 the slicing-objectives recursion (HSO; While, Hingston, Barone &
Huband 2006): sort by the last objective, and the volume is the sum over the slices
between consecutive values of the slice's depth times the (M - 1)-objective hypervolume
of the points at or below it. M = 3 evaluates all N slices' 2-D areas in one batched
sweep (O(N^2 log N), about 30 ms for a front of 300 non-dominated points); M >= 4
recurses on the non-dominated points of each slice (about 0.6 s for such a front in 4
objectives: the exact cost grows as N^(M-1)). The test oracle is moocore (tests/test_hypervolume.py).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt

from .operators import sanitize


def hypervolume_2d(points: jax.typing.ArrayLike, ref: jax.typing.ArrayLike,
                   mask: jax.typing.ArrayLike | None = None) -> jax.Array:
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


def hypervolume_2d_np(points: npt.ArrayLike, ref: npt.ArrayLike, mask: npt.ArrayLike | None = None) -> np.ndarray:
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


def hypervolume(points: npt.ArrayLike, ref: npt.ArrayLike, mask: npt.ArrayLike | None = None) -> float:
    """Exact hypervolume of ``points`` ``[N, M]`` for any number of objectives M (NumPy
    float64, module docstring). Rows that are NaN, not strictly better than ``ref`` in every
    objective, or excluded by ``mask`` (bool ``[N]``) contribute nothing."""
    f = np.asarray(points, np.float64)
    ref = np.asarray(ref, np.float64)
    if f.ndim != 2 or ref.shape != (f.shape[1],):
        raise ValueError(f"points must be [N, M] and ref [M], got shapes {f.shape} and {ref.shape}")
    keep = np.all(f < ref, axis=1) & ~np.isnan(f).any(axis=1)
    if mask is not None:
        keep &= np.asarray(mask, bool)
    f = f[keep]
    if len(f) == 0:
        return 0.0
    return float(_hv(f, ref))


#: elements of one batched 2-D sweep of the 3-objective slices (rows x points): memory bound
_CHUNK = 1 << 21


def _nondominated(f: np.ndarray) -> np.ndarray:
    """The rows of ``f`` ``[N, M]`` that no other row weakly dominates (one copy of
    duplicates kept): what the hypervolume of ``f`` depends on."""
    n = len(f)
    if n <= 1:
        return f
    dominated = np.zeros(n, bool)
    step = max(1, _CHUNK // (n * f.shape[1]))
    for lo in range(0, n, step):
        a = f[lo:lo + step, None, :]  # [c, 1, M]: is row i (in a) dominated by row j?
        le = np.all(f[None] <= a, axis=-1)  # j <= i everywhere
        lt = np.any(f[None] < a, axis=-1)  # j < i somewhere
        i = np.arange(lo, min(lo + step, n))[:, None]
        dup = le & ~lt & (np.arange(n)[None] < i)  # an equal row earlier: keep the first copy
        dominated[lo:lo + step] = np.any((le & lt) | dup, axis=1)
    return f[~dominated]


def _hv(f: np.ndarray, ref: np.ndarray) -> float:
    """Hypervolume of ``f`` ``[N, M]``, every row strictly inside ``ref``."""
    m = f.shape[1]
    if m == 1:
        return float(ref[0] - np.min(f[:, 0]))
    if m == 2:
        return float(hypervolume_2d_np(f, ref))
    f = _nondominated(f)
    f = f[np.argsort(f[:, -1], kind="stable")]
    depth = np.diff(np.append(f[:, -1], ref[-1]))  # slice k: from f[k, -1] to the next value
    n = len(f)
    if m == 3:  # every slice's area in batched sweeps: slice k holds rows 0..k
        area = np.empty(n)
        step = max(1, _CHUNK // n)
        for lo in range(0, n, step):
            rows = np.arange(lo, min(lo + step, n))
            inside = np.arange(n)[None] <= rows[:, None]
            area[lo:lo + step] = hypervolume_2d_np(np.broadcast_to(f[:, :2], (len(rows), n, 2)), ref[:2], inside)
        return float(np.sum(area * depth))
    total = 0.0
    for k in np.flatnonzero(depth > 0):
        total += float(depth[k]) * _hv(f[:k + 1, :-1], ref[:-1])
    return total
