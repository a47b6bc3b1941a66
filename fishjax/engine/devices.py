"""The batch split over devices: equal padded chunks, one host thread per device."""
from __future__ import annotations

import functools
import threading
from concurrent.futures import ThreadPoolExecutor

import jax
import numpy as np

MAX_CHUNK = 16384  # members per compiled JAX call; larger batches run in chunks

# Why threads and not one sharded call: a sharded (``NamedSharding``) call deadlocks in XLA's
# CPU collectives when it is issued from a ``jax.pure_callback`` -- which is how the search
# driver reaches the simulator -- so the searches used to run on one core. Independent
# per-device calls from threads work inside and outside callbacks, give the same numbers,
# and doubled a chapter-6 DE generation on 2 cores (``benchmarks/devices.py``).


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
    runs under ``jax.default_device`` of its device (and the caller's ``jax_enable_x64``),
    one host thread per device. ``run``
    returns a pytree of arrays with the chunk on axis 0. Returns the chunks' outputs as
    NumPy arrays, concatenated and trimmed to ``n`` members.
    """
    devices = list(jax.devices() if devices is None else devices)
    if int(n) < 1:
        raise ValueError(f"n must be a positive number of members, got {n!r}")
    chunk = min(_bucket(-(-n // len(devices))), max_chunk)
    n_chunks = -(-n // chunk)
    work = [np.minimum(np.arange(c * chunk, (c + 1) * chunk), n - 1) for c in range(n_chunks)]

    x64 = bool(jax.config.jax_enable_x64)  # the caller's (a ``jax.enable_x64`` context is per thread)

    def on_device(d):
        outs = []
        for index in work[d::len(devices)]:
            with jax.default_device(devices[d]), jax.enable_x64(x64):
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
