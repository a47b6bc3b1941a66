"""The one clock of every loop: time arguments checked by name, a duration split into records
of whole steps, the evaluation window, the clock as per-member leaves, and the divergence
limits every fish loop applies."""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

MAX_SPEED = 5.0  # m/s; a body speed above this is divergence, not swimming
MAX_RATE = 2e3  # rad/s; a joint rate above this is divergence


def seconds(name, value) -> float:
    """A time argument (s) as a Python float, so it keys compile caches by value (a NumPy
    or 0-d JAX scalar of the same value is the same key). Raises naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating, np.ndarray, jax.Array)):
        raise ValueError(f"{name} must be a positive finite number of seconds, got {value!r}")
    if np.ndim(value) != 0 or not np.isrealobj(value):
        raise ValueError(f"{name} must be a positive finite real scalar (s), got {value!r}")
    return float(value)


def record_steps(duration: float, dt: float, record_dt: float):
    """``(n_records, per_record)``: ``duration`` (s) as records of ``record_dt`` (s), each a
    whole number of ``dt`` (s) steps; raises naming the argument that does not divide."""
    for name, value in (("duration", duration), ("dt", dt), ("record_dt", record_dt)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite number of seconds, got {value!r}")
    per_record = round(record_dt / dt)
    n_records = round(duration / record_dt)
    if per_record < 1 or abs(per_record * dt - record_dt) > 1e-9 * record_dt:
        raise ValueError(f"record_dt={record_dt} s must be a whole multiple of dt={dt} s")
    if n_records < 1 or abs(n_records * record_dt - duration) > 1e-9 * duration:
        raise ValueError(f"duration={duration} s must be a whole multiple of record_dt={record_dt} s")
    return n_records, per_record


def window_start_step(duration, dt, window_start):
    """The first step of the evaluation window opening at ``window_start`` (s; default
    ``duration / 2``)."""
    if window_start is None:
        window_start = 0.5 * duration
    if not 0.0 <= window_start < duration:
        raise ValueError(f"window_start must lie in [0, duration={duration}) s, got {window_start}")
    return round(window_start / dt)


def clock_leaves(clock, shape, dtype):
    """The clock as arrays of ``shape``: step counts int32, times (s) in ``dtype``."""
    return {k: jnp.full(shape, v, jnp.int32 if isinstance(v, int) else dtype) for k, v in clock.items()}
