"""The JAX path: a ``Loop`` jitted, the batch over ``across_devices``.

``run_jax`` compiles one program per loop kind and batch bucket: the loop (``init``, then
records and steps by ``lax.while_loop`` with the record count and steps per record as
runtime values, records written into a buffer padded to a power of two) and, separately,
``finish`` on the records sliced to their count, so a new duration recompiles only
``finish`` -- or nothing, for a loop with ``finish_padded`` (the padded records and the
count as a runtime value; its record-length outputs sliced here). ``scan`` (static lengths,
``lax.scan``) is the path reverse-mode AD needs.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .devices import across_devices
from .loop import Loop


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


RUNTIME_LENGTHS = True  # False: one program per duration (init, lax.scan and finish in one jit)


@functools.lru_cache(maxsize=64)
def _loop_program(init, step, sample, layout):
    """The jitted loop of these functions: ``(params, n_records, per_record)`` ->
    ``(final carry, records)``, records padded to ``n_pad`` (static) on axis 0."""

    def program(params, n_records, per_record, n_pad):
        p = layout(params)
        carry = init(p)
        shapes = jax.eval_shape(lambda c: sample(p, c, jnp.int32(0)), carry)
        records = jax.tree.map(lambda a: jnp.zeros((n_pad,) + a.shape, a.dtype), shapes)

        def steps(i_c, j):
            i, c = i_c
            return i + 1, step(p, c, j * per_record + i)

        def record(state):
            j, c, recs = state
            recs = jax.tree.map(lambda r, x: r.at[j].set(x), recs, sample(p, c, j))
            _, c = jax.lax.while_loop(lambda i_c: i_c[0] < per_record, lambda i_c: steps(i_c, j), (jnp.int32(0), c))
            return j + 1, c, recs

        _, carry, records = jax.lax.while_loop(lambda s: s[0] < n_records, record, (jnp.int32(0), carry, records))
        return carry, records

    return jax.jit(program, static_argnums=3)


@functools.lru_cache(maxsize=64)
def _finish_program(finish, layout):
    """The jitted ``finish`` of padded records: the first ``n_records`` (static) are kept."""

    def program(params, carry, records, n_records):
        return finish(layout(params), carry, jax.tree.map(lambda r: r[:n_records], records))

    return jax.jit(program, static_argnums=3)


@functools.lru_cache(maxsize=64)
def _padded_finish_program(finish_padded, layout):
    """The jitted ``Loop.finish_padded``: padded records and a runtime record count."""

    def program(params, carry, records, n_records):
        return finish_padded(layout(params), carry, records, n_records)

    return jax.jit(program)


_record_axes_cache = {}


def _record_axes(program, args, n_pad):
    """Per output leaf of ``program(params, carry, records, n)``, the axis that has the
    records' padded length (None: none), found from its shapes at ``n_pad`` and ``2 n_pad``."""
    params, carry, records, n = args
    key = (program, jax.tree.structure(args), tuple((np.shape(x), np.dtype(x.dtype)) for x in jax.tree.leaves(args)))
    if key not in _record_axes_cache:
        at = lambda m: jax.tree.leaves(jax.eval_shape(program, params, carry, jax.tree.map(
            lambda r: jax.ShapeDtypeStruct((m,) + r.shape[1:], r.dtype), records), n))
        axes = []
        for a, b in zip(at(n_pad), at(2 * n_pad)):
            diff = [i for i, (x, y) in enumerate(zip(a.shape, b.shape)) if x != y]
            axes.append(diff[0] if diff else None)
        _record_axes_cache[key] = axes
    return _record_axes_cache[key]


def run_jax(loop: Loop, params, batch: int, devices=None):
    """``loop`` for ``batch`` members on the JAX path (members picked on the host, so a new
    batch size compiles no gather)."""
    params = jax.tree.map(np.asarray, params)
    pick = lambda index: jax.tree.map(lambda x: x[index], params)
    if not RUNTIME_LENGTHS:
        fn = _jax_program(loop)
        return across_devices(lambda index: fn(pick(index)), batch, devices)
    body = _loop_program(loop.init, loop.step, loop.sample, loop.layout)
    finish = _finish_program(loop.finish, loop.layout)
    n_pad = 1 << (loop.n_records - 1).bit_length()
    lengths = np.int32(loop.n_records), np.int32(loop.per_record)

    if loop.finish_padded is not None:  # the record count a runtime value: one program for every duration
        padded = _padded_finish_program(loop.finish_padded, loop.layout)

        def run(index):
            p = pick(index)
            args = (p, *body(p, *lengths, n_pad), lengths[0])
            out = padded(*args)
            axes = _record_axes(padded, args, n_pad)
            return jax.tree.unflatten(jax.tree.structure(out), [
                np.asarray(x) if a is None else np.asarray(x)[(slice(None),) * a + (slice(loop.n_records),)]
                for x, a in zip(jax.tree.leaves(out), axes)])

        return across_devices(run, batch, devices)

    def run(index):
        p = pick(index)
        return finish(p, *body(p, *lengths, n_pad), loop.n_records)

    return across_devices(run, batch, devices)
