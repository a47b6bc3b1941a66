"""Kernel marshalling: a ``Loop``'s step and sample as a C kernel (``lower``, ``build``), the
batch as structure-of-arrays buffers in and out, ``init`` and ``finish`` jitted in JAX."""
from __future__ import annotations

import threading

import jax
import jax.numpy as jnp
import numpy as np

from .jax_path import _record_axes
from .loop import Loop

KERNEL_CHUNK = 1 << 16  # members per kernel call: bounds the host buffers of huge batches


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
        self.finish_padded = None
        if loop.finish_padded is not None:  # records padded to a power of two: one finish for every duration
            finish_padded = loop.finish_padded
            self.finish_padded = jax.jit(lambda p, c, r, n: finish_padded(loop.layout(p), c, r, n))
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
        in_axes = every_leaf_first(params) + self.carry_axes + self.record_axes
        if self.finish_padded is None:
            inputs = (params, pad(carry_end, self.carry_axes), pad(records, self.record_axes))
            out = self.finish(*inputs)
            axes = self._finish_axes(self.finish, inputs, in_axes)
            record_axes = [None] * len(axes)
        else:
            n_pad = 1 << (loop.n_records - 1).bit_length()
            records = jax.tree.map(lambda r: np.concatenate([r, np.zeros((n_pad - r.shape[0],) + r.shape[1:], r.dtype)]),
                                   records)
            inputs = (params, pad(carry_end, self.carry_axes), pad(records, self.record_axes), np.int32(loop.n_records))
            out = self.finish_padded(*inputs)
            axes = self._finish_axes(self.finish_padded, inputs, in_axes + [None])
            record_axes = _record_axes(self.finish_padded, inputs, n_pad)
        cut = lambda x, a, r: x[tuple(slice(batch) if i == a else slice(loop.n_records) if i == r else slice(None)
                                      for i in range(np.ndim(x)))]
        return jax.tree.unflatten(jax.tree.structure(out), [
            cut(np.asarray(x), a, r) for x, a, r in zip(jax.tree.leaves(out), axes, record_axes)])

    def _finish_axes(self, finish, inputs, in_axes):
        """Per output leaf of ``finish``, its member axis (once per input shape)."""
        key = (finish, tuple(np.shape(x) for x in jax.tree.leaves(inputs)))
        if key not in self._out_axes:
            self._out_axes[key] = _batch_axes(finish, inputs, in_axes)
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
    key = (loop.init, loop.step, loop.sample, loop.finish, loop.finish_padded, loop.layout, jax.tree.structure(params), tuple((x.shape[1:], np.dtype(x.dtype)) for x in jax.tree.leaves(params)))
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
