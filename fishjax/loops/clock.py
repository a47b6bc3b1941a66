"""The one clock of every loop: time arguments checked by name, a duration split into records
of whole steps, the evaluation window, and ``Clock``, the struct every loop reads its time
step, record spacing and window from (per-member leaves in the loop's parameters)."""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from .. import struct, validate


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


_COUNTS = ("per_record", "start_step", "n_records")  # the step counts (int32 leaves); the rest are times (s)


@struct.dataclass
class Clock:
    """One loop's timing, the same fields for every loop: the step ``dt`` (s), the steps per
    record ``per_record``, the evaluation window's first step ``start_step`` and length
    ``window`` (s; ``duration - start_step dt``) and the number of records ``n_records``
    (the run is ``n_records * per_record`` steps). Built by ``Clock.create`` (Python numbers,
    checked), made per-member leaves by ``leaves`` for a loop's parameters."""

    dt: jax.Array
    per_record: jax.Array
    start_step: jax.Array
    window: jax.Array
    n_records: jax.Array

    @classmethod
    def create(cls, duration, dt, record_dt=None, *, window_start=None, n_records=None) -> "Clock":
        """``duration`` (s) in steps of ``dt`` (s), recorded every ``record_dt`` s (a whole
        number of steps) or as ``n_records`` equal records; the window opens at
        ``window_start`` (s, default ``duration / 2``). Raises naming the argument."""
        if n_records is None:
            n_records, per_record = record_steps(duration, dt, record_dt)
        else:
            n_records, per_record = split_steps(duration, dt, n_records)
        start_step = window_start_step(duration, dt, window_start)
        return cls(dt=dt, per_record=per_record, start_step=start_step, window=duration - start_step * dt,
                   n_records=n_records)

    @property
    def n_steps(self) -> int:
        """Steps of the whole run (host-side clock)."""
        return int(self.n_records) * int(self.per_record)

    def leaves(self, shape, dtype) -> "Clock":
        """The clock as arrays of ``shape``: step counts int32, times (s) in ``dtype``."""
        return Clock(**{f: jnp.full(shape, getattr(self, f), jnp.int32 if f in _COUNTS else dtype)
                        for f in ("dt", "per_record", "start_step", "window", "n_records")})


def split_steps(duration, dt, n_records):
    """``(n_records, per_record)``: ``duration`` (s) as ``n_records`` records of whole ``dt``
    (s) steps, or a ``ParameterError`` naming what is wrong."""
    for name, value in (("duration", duration), ("dt", dt)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise validate.ParameterError(f"{name} (s) must be a positive finite number, got {value!r}")
    n_records = validate.count("n_samples", n_records, 1)
    steps = round(duration / dt)
    per = steps // n_records
    if abs(steps * dt - duration) > 1e-9 * duration or per * n_records != steps:
        raise validate.ParameterError(
            f"duration={duration} s must be a whole number of steps dt={dt} s, divisible into n_samples={n_records}")
    return n_records, per
