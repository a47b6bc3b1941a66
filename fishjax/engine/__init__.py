"""One fixed-step loop, two executions: ``lax.scan`` (JAX: GPU, gradients) or a C kernel (CPU).

A :class:`Loop` is the whole definition of a simulation: ``init`` (the carry at t = 0),
``step`` (one integrator step), ``sample`` (one record) and ``finish`` (metrics from the
final carry and the records), all pure JAX functions of batch-first parameters. ``run``
executes it for a batch:

- ``backend="jax"``: ``lax.scan`` over records and steps inside one ``jax.jit``, the batch
  split over ``jax.devices()`` (``across_devices``);
- ``backend="cpu-kernel"``: the jaxprs of one member's ``step`` and ``sample`` are lowered
  to C (``fishjax.engine.lower``, built by ``fishjax.engine.build``), so the C kernel runs exactly the JAX definition: members in
  SIMD lanes, the whole swim per block in one call, OpenMP over the cores; ``init`` and
  ``finish`` stay in JAX;
- ``backend="auto"`` (default, or ``$FISHJAX_BACKEND``): the kernel when the default device
  is a CPU and a C compiler is found, else JAX (with a one-line warning on CPU).

The two agree to float32 rounding (tests/test_kernel.py); a loop that uses a primitive the
lowering does not know runs on JAX with a warning naming it.
"""
from __future__ import annotations

import collections
import dataclasses
import functools
import os
import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

BACKENDS = ("auto", "cpu-kernel", "jax")
KERNEL_CHUNK = 1 << 16  # members per kernel call: bounds the host buffers of huge batches
MAX_CHUNK = 16384  # members per compiled JAX call; larger batches run in chunks


# ----------------------------------------------------------------------------- devices
#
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


@dataclasses.dataclass(frozen=True, eq=False)
class Loop:
    """A fixed-step simulation. Every function takes the parameters in ``layout(params)``
    form (``params``: pytree of batch-first leaves); ``k`` and ``j`` are int32 step and
    record indices; records are stacked on a new leading axis by ``run``."""

    init: Callable  # params -> carry
    step: Callable  # (params, carry, k) -> carry
    sample: Callable  # (params, carry, j) -> record sample (pytree)
    finish: Callable  # (params, carry, records) -> outputs, batch-first
    n_records: int
    per_record: int
    layout: Callable = lambda params: params  # batch-first params -> the functions' layout
    kind: str = "loop"  # what it simulates ("swim", "speed", "waypoints", "aquatic"): the cost counter's key


_steps_run: collections.Counter = collections.Counter()
_steps_lock = threading.Lock()


def member_steps() -> dict:
    """Member-steps (members x integrator steps) ``run`` has simulated in this process so
    far, by ``Loop.kind``: a run's cost is the difference of two readings."""
    with _steps_lock:
        return dict(_steps_run)


def resolve_backend(backend=None) -> str:
    """``backend`` or ``$FISHJAX_BACKEND`` or auto, resolved to 'cpu-kernel' or 'jax'."""
    backend = backend or os.environ.get("FISHJAX_BACKEND") or "auto"
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend != "auto":
        return backend
    if jax.default_backend() != "cpu":
        return "jax"
    from .build import compiler

    if compiler() is None:
        _warn_once("no C compiler found: fishjax runs the pure-JAX simulator (slower on CPU); install gcc or set CC")
        return "jax"
    return "cpu-kernel"


_warned = set()


def _warn_once(message):
    if message not in _warned:
        _warned.add(message)
        warnings.warn(message, RuntimeWarning, stacklevel=3)


_cluster = None  # the active ``fishjax.distributed`` session (None: this machine runs everything)


def use_cluster(session) -> None:
    """Route ``run`` through a cluster session (``fishjax.distributed`` sets and clears it)."""
    global _cluster
    _cluster = session


def active_cluster():
    """The cluster session ``run`` goes through (None: this machine)."""
    return _cluster


def run(loop: Loop, params, batch: int, backend=None, devices=None):
    """Outputs of ``loop.finish`` for ``batch`` members (params leaves batch-first). Inside
    ``fishjax.distributed`` a large batch runs as member chunks on the cluster's workers
    (``run_here`` on each), gathered in member order."""
    with _steps_lock:
        _steps_run[loop.kind] += int(batch) * loop.n_records * loop.per_record
    if _cluster is not None and _cluster.chunks(batch) > 1:
        return _cluster.map_members(loop, params, batch, backend)
    return run_here(loop, params, batch, backend, devices)


def run_here(loop: Loop, params, batch: int, backend=None, devices=None):
    """``run`` on this machine: the C kernel or JAX (``resolve_backend``)."""
    asked = backend or os.environ.get("FISHJAX_BACKEND") or "auto"
    if resolve_backend(backend) == "cpu-kernel":
        try:
            return run_kernel(loop, params, batch)
        except (NotImplementedError, RuntimeError, OSError) as exc:  # no C lowering, or the build failed
            if asked == "cpu-kernel":  # asked for explicitly: no silent fallback
                raise
            _warn_once(f"C kernel unavailable for this loop ({str(exc).splitlines()[0]}); running it on JAX")
    return run_jax(loop, params, batch, devices)


# ----------------------------------------------------------------------------- JAX
@functools.lru_cache(maxsize=64)
def _jax_program(loop: Loop):
    def program(params):
        p = loop.layout(params)
        return loop.finish(p, *scan(loop, p))

    return jax.jit(program)


def scan(loop: Loop, p, remat: bool = False):
    """``(final carry, records)`` of ``loop`` by ``lax.scan`` (``p`` in the loop's layout).

    ``remat=True`` wraps each record interval's inner scan in ``jax.checkpoint``: reverse-mode
    differentiation then keeps one carry per record and recomputes the ``per_record`` steps
    of one interval at a time in the backward pass (about one extra forward swim), so its
    memory grows with the number of records, not of steps (``fishjax.gradients``). The
    forward values are identical."""

    def interval(p, carry, j):
        steps = j * loop.per_record + jnp.arange(loop.per_record, dtype=jnp.int32)
        carry, _ = jax.lax.scan(lambda c, k: (loop.step(p, c, k), None), carry, steps)
        return carry

    if remat:
        interval = jax.checkpoint(interval, prevent_cse=False)

    def record(carry, j):
        sample = loop.sample(p, carry, j)
        return interval(p, carry, j), sample

    return jax.lax.scan(record, loop.init(p), jnp.arange(loop.n_records, dtype=jnp.int32))


def run_jax(loop: Loop, params, batch: int, devices=None):
    fn = _jax_program(loop)
    return across_devices(lambda index: fn(jax.tree.map(lambda x: jnp.asarray(x)[index], params)), batch, devices)


# ----------------------------------------------------------------------------- kernel
def _batch_axes(fn, args, in_axes=None):
    """Per output leaf of ``fn(*args)``, the axis that carries the batch (None: not
    batched), found by evaluating its shapes at batch sizes 2 and 3. ``in_axes``: per leaf
    of ``args``, its batch axis (None: not batched; default: every leaf batch-first)."""
    leaves, tree = jax.tree.flatten(args)
    in_axes = [0] * len(leaves) if in_axes is None else in_axes

    def at(b):
        shapes = [jax.ShapeDtypeStruct(x.shape if a is None else x.shape[:a] + (b,) + x.shape[a + 1:], x.dtype)
                  for x, a in zip(leaves, in_axes)]
        return jax.tree.leaves(jax.eval_shape(fn, *jax.tree.unflatten(tree, shapes)))

    axes = []
    for a, b in zip(at(2), at(3)):
        diff = [i for i, (x, y) in enumerate(zip(a.shape, b.shape)) if x != y]
        axes.append(diff[0] if diff else None)
    return axes


class _Kernel:
    """The compiled C loop of one ``Loop`` at one parameter structure."""

    def __init__(self, loop: Loop, params):
        from .build import LANES, Slots, load, loop_source

        member = jax.tree.map(lambda x: jax.ShapeDtypeStruct((1,) + x.shape[1:], x.dtype), params)

        def init(p):
            return loop.init(loop.layout(p))

        carry1 = jax.eval_shape(init, member)
        self.carry_tree = jax.tree.structure(carry1)
        self.carry_axes = _batch_axes(init, (params,))
        sample_fn = lambda p: loop.sample(loop.layout(p), init(p), jnp.int32(0))
        sample1 = jax.eval_shape(sample_fn, member)
        self.sample_tree = jax.tree.structure(sample1)
        self.sample_axes = _batch_axes(sample_fn, (params,))
        k = jax.ShapeDtypeStruct((), jnp.int32)
        step_jaxpr = jax.make_jaxpr(lambda p, c, k: jax.tree.leaves(loop.step(loop.layout(p), c, k)))(member, carry1, k)
        sample_jaxpr = jax.make_jaxpr(lambda p, c, j: jax.tree.leaves(loop.sample(loop.layout(p), c, j)))(member, carry1, k)
        self.p_slots = Slots(jax.tree.leaves(member))
        self.c_slots = Slots(jax.tree.leaves(carry1))
        self.r_slots = Slots(jax.tree.leaves(sample1))
        floats = {np.dtype(a.dtype) for s in (self.p_slots, self.c_slots, self.r_slots) for a in s.avals
                  if np.dtype(a.dtype).kind == "f"}
        if len(floats) > 1:
            raise NotImplementedError(f"mixed float dtypes {sorted(map(str, floats))} in one loop")
        self.real = floats.pop() if floats else np.dtype(np.float32)
        source = loop_source(step_jaxpr, sample_jaxpr, self.p_slots, self.c_slots, self.r_slots,
                             "double" if self.real == np.float64 else "float")
        self.fn, self._lib = load(source)
        self.lanes = LANES["double" if self.real == np.float64 else "float"]

        def finish(p, c, r):
            return loop.finish(loop.layout(p), c, r)

        self.init = jax.jit(init)
        self.finish = jax.jit(finish)
        self.record_axes = [None if a is None else a + 1 for a in self.sample_axes]  # records: (n_records, ...)
        self._out_axes = {}

    def _soa(self, leaves, axes, slots, n):
        """Leaves -> (real [n_f, n], int64 [n_i, n]) structure-of-arrays buffers."""
        f = np.empty((max(slots.n_f, 1), n), self.real)
        i = np.empty((max(slots.n_i, 1), n), np.int64)
        for leaf, axis, leaf_slots in zip(leaves, axes, slots.slots):
            if not leaf_slots:
                continue
            x = np.asarray(leaf)
            x = np.moveaxis(x, axis, -1) if axis is not None else np.broadcast_to(x[..., None], x.shape + (n,))
            x = _pad_members(x.reshape(-1, x.shape[-1])[:, :n], 1, n)
            kind, start = leaf_slots[0]
            (f if kind == "f" else i)[start:start + len(leaf_slots)] = x
        return f, i

    def _unsoa(self, f, i, avals, axes, slots, tree, n, lead=()):
        leaves = []
        for aval, axis, leaf_slots in zip(avals, axes, slots.slots):
            core = aval.shape if axis is None else aval.shape[:axis] + aval.shape[axis + 1:]
            if not leaf_slots:
                shape = core if axis is None else core[:axis] + (n,) + core[axis:]
                leaves.append(np.zeros(lead + shape, aval.dtype))
                continue
            kind, start = leaf_slots[0]
            buf = f if kind == "f" else i
            x = buf[..., start:start + len(leaf_slots), :n].reshape(lead + core + (n,)).astype(aval.dtype)
            if axis is None:
                x = x[..., 0]
            else:
                x = np.moveaxis(x, -1, len(lead) + axis)
            leaves.append(x)
        return jax.tree.unflatten(tree, leaves)

    def __call__(self, loop, params, batch):
        # init and finish run on the batch padded to a power of two m (repeating the last
        # member), so each compiles once per bucket, not once per batch size (a finish
        # compile costs ~0.8 s); the C loop runs the batch rounded up to its lanes
        m = 1 << (batch - 1).bit_length()
        pad = lambda tree, axes: jax.tree.unflatten(jax.tree.structure(tree), [
            x if a is None else _pad_members(x, a, m) for x, a in zip(jax.tree.leaves(tree), axes)])
        every_leaf_first = lambda tree: [0] * len(jax.tree.leaves(tree))
        params = pad(params, every_leaf_first(params))
        n = -(-batch // self.lanes) * self.lanes
        carry = self.init(params)
        cf, ci = self._soa(jax.tree.leaves(carry), self.carry_axes, self.c_slots, n)
        pf, pi = self._soa(jax.tree.leaves(params), every_leaf_first(params), self.p_slots, n)
        rf = np.empty((loop.n_records, max(self.r_slots.n_f, 1), n), self.real)
        ri = np.empty((loop.n_records, max(self.r_slots.n_i, 1), n), np.int64)
        ptr = lambda a: a.ctypes.data
        self.fn(n, ptr(pf), ptr(pi), ptr(cf), ptr(ci), ptr(rf), ptr(ri), loop.n_records, loop.per_record)
        carry_avals = [jax.ShapeDtypeStruct(np.shape(x), np.asarray(x).dtype) for x in jax.tree.leaves(carry)]
        carry_end = self._unsoa(cf, ci, carry_avals, self.carry_axes, self.c_slots, self.carry_tree, batch)
        records = self._unsoa(rf, ri, self.r_slots.avals, self.sample_axes, self.r_slots, self.sample_tree, batch,
                              lead=(loop.n_records,))
        inputs = (params, pad(carry_end, self.carry_axes), pad(records, self.record_axes))
        out = self.finish(*inputs)
        axes = self._finish_axes(inputs, every_leaf_first(params) + self.carry_axes + self.record_axes)
        return jax.tree.unflatten(jax.tree.structure(out), [
            np.asarray(x) if a is None else np.asarray(x)[(slice(None),) * a + (slice(batch),)]
            for x, a in zip(jax.tree.leaves(out), axes)])

    def _finish_axes(self, inputs, in_axes):
        """Per output leaf of ``finish``, its member axis (once per input shape)."""
        key = tuple(np.shape(x) for x in jax.tree.leaves(inputs))
        if key not in self._out_axes:
            self._out_axes[key] = _batch_axes(self.finish, inputs, in_axes)
        return self._out_axes[key]


def _pad_members(x, axis: int, m: int):
    """``x`` with its member axis ``axis`` padded to ``m`` by repeating the last member."""
    x = np.asarray(x)
    extra = m - x.shape[axis]
    return x if extra <= 0 else np.concatenate([x, np.repeat(np.take(x, [-1], axis=axis), extra, axis=axis)], axis)


_kernels = {}
_kernels_lock = threading.Lock()


def _kernel(loop: Loop, params):
    """The kernel of ``loop``'s functions at this parameter structure (loops that differ
    only in their lengths share one)."""
    key = (loop.init, loop.step, loop.sample, loop.finish, loop.layout, jax.tree.structure(params), tuple((x.shape[1:], np.dtype(x.dtype)) for x in jax.tree.leaves(params)))
    with _kernels_lock:
        if key not in _kernels:
            _kernels[key] = _Kernel(loop, params)
        return _kernels[key]


def run_kernel(loop: Loop, params, batch: int, chunk: int = KERNEL_CHUNK):
    """``loop`` for ``batch`` members on the C kernel, in chunks of at most ``chunk``."""
    params = jax.tree.map(np.asarray, params)
    kernel = _kernel(loop, params)
    outs = []
    for start in range(0, batch, chunk):
        stop = min(batch, start + chunk)
        part = jax.tree.map(lambda x, start=start, stop=stop: x[start:stop], params)
        outs.append(jax.tree.map(np.asarray, kernel(loop, part, stop - start)))
    return outs[0] if len(outs) == 1 else jax.tree.map(lambda *xs: np.concatenate(xs), *outs)
