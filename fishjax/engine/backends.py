"""Backend choice (``resolve_backend``), the cluster hook and ``run``: one entry for both paths."""
from __future__ import annotations

import os
import warnings

import jax

from .jax_path import run_jax
from .kernel import run_kernel
from .loop import Loop, _steps_lock, _steps_run

BACKENDS = ("auto", "cpu-kernel", "jax")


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

