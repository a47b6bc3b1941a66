"""The chapter-7 feasibility test of a fin (dissertation section 7.2.2), batched.

A fin (length, depth, modulus) is simulated open loop for ``duration`` = 15 s at each tail
frequency 0.5, 1.5 and 2.5 Hz (sinusoid of the speed loop's amplitude, 20 deg); its speed is
the mean over the last ``window`` = 5 s. The fin is **feasible** iff

- the speed is monotone in frequency: strictly increasing (direct acting, ``acting = +1``) or
  strictly decreasing (reverse acting, ``-1``); a response that switches is ``0``;
- the fastest of the three speeds reaches ``min_speed`` = 15 cm/s;
- length >= 3 x depth (the slender-body fin model's limit; such fins are not simulated).

A swim that diverges at ``dt`` is re-run at dt/2 and dt/4; one still diverged is reported in
``diverged`` (and infeasible), never scored as a speed. Any number of fins is one call: the
members (fin x frequency) go to ``fishjax.evaluate`` in chunks.
"""
from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from .. import robots
from ..batch import evaluate
from ..control.signals import Sinusoid
from ..units import CM

FREQUENCIES = (0.5, 1.5, 2.5)  # Hz, section 7.2.2
DURATION = 15.0  # s
WINDOW = 5.0  # s, the last 5 s
MIN_SPEED = 15.0 * CM  # m/s
AMPLITUDE = math.radians(20.0)  # rad, the speed loop's NCO amplitude (closed_loop.DEFAULT_AMPLITUDE)
MIN_ASPECT = 3.0  # length >= 3 x depth
DT = 2e-3  # s, RK4 (docs/chapter7.md: the 3-segment fin; stiff short fins need the retry)
SEGMENTS = 3


def _speeds(length, depth, modulus, frequencies, amplitude, duration, window, dt, n_segments, backend):
    """Mean speed [n, F] m/s over the last ``window`` s, NaN where the swim diverged."""
    f = np.asarray(frequencies, float)
    rep = lambda x: jnp.asarray(np.repeat(x, len(f)))
    fish = robots.chapter7_fish(rep(length), rep(depth), rep(modulus), n_segments)
    ctrl = Sinusoid(jnp.full(len(length) * len(f), amplitude), jnp.asarray(np.tile(f, len(length))))
    out = evaluate(fish, ctrl, duration, dt=dt, window_start=duration - window, record_dt=duration,
                   backend=backend)
    speed = np.where(np.asarray(out["feasible"]), np.asarray(out["speed"], float), np.nan)
    return speed.reshape(len(length), len(f))


def fin_feasibility(length, depth, modulus, *, frequencies=FREQUENCIES, amplitude=AMPLITUDE,
                    min_speed=MIN_SPEED, duration=DURATION, window=WINDOW, dt=DT, n_segments=SEGMENTS,
                    chunk=8192, progress=False, backend=None) -> dict:
    """Feasibility of fins ``length``, ``depth`` (m) and ``modulus`` (Pa), broadcast to one
    shape [n] (see module docstring). Returns a dict of arrays [n] (``speed`` [n, F] m/s):
    ``feasible``, ``acting`` (+1 direct, -1 reverse, 0 switching), ``reaches`` (fastest >=
    min_speed), ``aspect_ok``, ``diverged``, ``speed``. ``chunk`` fins per simulator call."""
    L, D, E = (np.asarray(x, float).ravel() for x in np.broadcast_arrays(length, depth, modulus))
    if len(frequencies) < 2 or np.any(np.diff(frequencies) <= 0):
        raise ValueError(f"frequencies must be at least two increasing values in Hz, got {frequencies!r}")
    if not 0 < window <= duration:
        raise ValueError(f"window must lie in (0, duration={duration}] s, got {window!r}")
    for name, v in (("length", L), ("depth", D), ("modulus", E)):
        if not np.all(np.isfinite(v) & (v > 0)):
            raise ValueError(f"{name} must be positive and finite (m, m, Pa), got {v[~(np.isfinite(v) & (v > 0))][:3]}")
    n = len(L)
    aspect_ok = L >= MIN_ASPECT * D - 1e-12
    speed = np.full((n, len(frequencies)), np.nan)
    todo = np.flatnonzero(aspect_ok)
    from tqdm.auto import tqdm

    bar = tqdm(total=len(todo), disable=not progress, desc="feasibility", unit="fin")
    for s in range(0, len(todo), chunk):
        idx = todo[s:s + chunk]
        speed[idx] = _speeds(L[idx], D[idx], E[idx], frequencies, amplitude, duration, window, dt, n_segments,
                             backend)
        bar.update(len(idx))
    bar.close()
    for div in (2, 4):  # diverged swims: retry with a smaller step
        idx = np.flatnonzero(aspect_ok & np.any(np.isnan(speed), axis=1))
        if len(idx) == 0:
            break
        speed[idx] = _speeds(L[idx], D[idx], E[idx], frequencies, amplitude, duration, window, dt / div,
                             n_segments, backend)
    diverged = aspect_ok & np.any(np.isnan(speed), axis=1)
    with np.errstate(invalid="ignore"):
        d = np.diff(speed, axis=1)
        acting = np.where(np.all(d > 0, axis=1), 1, np.where(np.all(d < 0, axis=1), -1, 0))
        reaches = np.nanmax(np.where(np.isnan(speed), -np.inf, speed), axis=1) >= min_speed
    acting = np.where(aspect_ok & ~diverged, acting, 0)
    feasible = aspect_ok & ~diverged & (acting != 0) & reaches
    return dict(feasible=feasible, acting=acting, reaches=reaches & aspect_ok, aspect_ok=aspect_ok,
                diverged=diverged, speed=speed)


def scenario_feasibility(space, rows, **kw) -> dict:
    """``fin_feasibility`` of the fins of scenario rows [n, k] of ``space`` (columns
    length, depth, modulus)."""
    x = space.check(rows)
    return fin_feasibility(*(x[:, space.index(c)] for c in ("length", "depth", "modulus")), **kw)
