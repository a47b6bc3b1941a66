"""Key derivation on the host: ``jax.random.fold_in`` for threefry keys in NumPy.

The driver derives every replicate's and generation's key with ``fold_in``. Compiled
into the generation, each ``fold_in`` is one more threefry for XLA to compile: on this
2-core CPU about 0.3 s of a cold first call, the better part of a second for the
replicate and initial keys of a short run. In NumPy it costs microseconds, and the bits
are the same (tests/test_search_driver.py checks them against ``jax.random``).

Keys of another PRNG implementation (``jax_default_prng_impl`` other than threefry)
are folded by ``jax.random.fold_in`` itself."""
from __future__ import annotations

import jax
import numpy as np

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))


def _rotl(v, r):
    return (v << np.uint32(r)) | (v >> np.uint32(32 - r))


def threefry2x32(key, x0, x1):
    """Threefry-2x32 (20 rounds, Salmon et al. 2011) of the counters ``(x0, x1)`` under
    ``key`` ``[..., 2]`` uint32, as ``jax.random``'s: returns the two output words."""
    key = np.asarray(key, np.uint32)
    k0, k1 = key[..., 0], key[..., 1]
    ks = (k0, k1, k0 ^ k1 ^ np.uint32(0x1BD11BDA))
    with np.errstate(over="ignore"):
        x0 = np.asarray(x0, np.uint32) + ks[0]
        x1 = np.asarray(x1, np.uint32) + ks[1]
        for i in range(5):
            for r in _ROTATIONS[i % 2]:
                x0 = x0 + x1
                x1 = _rotl(x1, r) ^ x0
            x0 = x0 + ks[(i + 1) % 3]
            x1 = x1 + ks[(i + 2) % 3] + np.uint32(i + 1)
    return x0, x1


def is_threefry(keys) -> bool:
    """Whether raw ``keys`` ``[..., 2]`` uint32 are threefry keys (the default)."""
    return jax.config.jax_default_prng_impl == "threefry2x32" and np.shape(keys)[-1:] == (2,)


def fold_in(keys, data):
    """``jax.random.fold_in(k, data)`` for every raw threefry key ``k`` of ``keys``
    ``[..., 2]`` (``data`` a non-negative int, or an array broadcasting against
    ``keys[..., 0]``), as a uint32 NumPy array ``[..., 2]``."""
    keys, data = np.asarray(keys, np.uint32), np.asarray(data)
    lead = np.broadcast_shapes(keys.shape[:-1], data.shape)
    keys = np.broadcast_to(keys, lead + keys.shape[-1:])
    if not is_threefry(keys):
        flat = keys.reshape(-1, keys.shape[-1])
        d = np.broadcast_to(data.astype(np.uint32), lead).reshape(-1)
        return np.asarray(jax.vmap(jax.random.fold_in)(flat, d), np.uint32).reshape(keys.shape)
    if np.any(data < 0) or np.any(data >= 2**32):
        raise ValueError(f"fold_in data must lie in [0, 2**32), got {data}")
    o0, o1 = threefry2x32(keys, np.zeros(lead, np.uint32), np.broadcast_to(data, lead).astype(np.uint32))
    return np.stack([o0, o1], axis=-1)
