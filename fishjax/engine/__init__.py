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

from .backends import BACKENDS, active_cluster, resolve_backend, run, run_here, use_cluster
from .backends import _warn_once as _warn_once
from .backends import _warned as _warned
from .devices import MAX_CHUNK, across_devices
from .devices import _bucket as _bucket
from .jax_path import run_jax, scan
from .kernel import KERNEL_CHUNK, run_kernel
from .kernel import _kernels as _kernels  # the kernel cache (tests count its compiled programs)
from .loop import Loop, member_steps

__all__ = ["BACKENDS", "KERNEL_CHUNK", "MAX_CHUNK", "Loop", "across_devices", "active_cluster", "member_steps",
           "resolve_backend", "run", "run_here", "run_jax", "run_kernel", "scan", "use_cluster"]
