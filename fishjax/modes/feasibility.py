"""The chapter-7 feasibility test of a fin (dissertation section 7.2.2), batched.

A fin (length, depth, modulus) is simulated open loop for ``duration`` = 15 s at each tail
frequency 0.5, 1.5 and 2.5 Hz (sinusoid of the speed loop's amplitude, ``loop_amplitude()``); its speed is
the mean over the last ``window`` = 5 s. The fin is **feasible** iff

- the speed is monotone in frequency: strictly increasing (direct acting, ``acting = +1``) or
  strictly decreasing (reverse acting, ``-1``); a response that switches is ``0``;
- the fastest of the three speeds reaches ``min_speed`` = 15 cm/s;
- length >= 3 x depth (the slender-body fin model's limit; such fins are not simulated).

Each fin swims at the step ``physics.integrator.stable_dt`` gives it (``dt`` = 2 ms for most,
a power-of-two fraction for short stiff fins, whose fastest joint mode would otherwise make a
bounded, spurious swim); a swim that diverges is re-run at half and a quarter of its step; one
still diverged is reported in ``diverged`` (and infeasible), never scored as a speed. Any number of fins is one call: the
members (fin x frequency) go to ``fishjax.evaluate`` in chunks.
"""
from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from .. import readings, robots
from ..control.signals import Sinusoid
from ..loops.swim import evaluate
from ..units import CM

FREQUENCIES = (0.5, 1.5, 2.5)  # Hz, section 7.2.2
DURATION = 15.0  # s
WINDOW = 5.0  # s, the last 5 s
MIN_SPEED = 15.0 * CM  # m/s
def loop_amplitude() -> float:
    """rad, the chapter-7 speed loop's NCO amplitude: the base system's (section 7.1: "the three
    morphological parameters and control amplitude ... represent our base system"), which presses
    on the servo's 55 deg stroke; the reading ``chapter7_amplitude_deg`` (``fishjax.readings``;
    20 deg, the chapter-6 NCO, before model revision 2: docs/chapter7.md)."""
    return math.radians(readings.get("chapter7_amplitude_deg"))
MIN_ASPECT = 3.0  # length >= 3 x depth
DT = 2e-3  # s, RK4 (docs/chapter7.md: the 3-segment fin; stiff short fins need the retry)
SEGMENTS = 3


def open_loop_swim(length, depth, modulus, amplitude, frequency, *, duration=DURATION, window=WINDOW, dt=DT,
                   n_segments=SEGMENTS, record_dt=None, backend=None) -> dict:
    """Open-loop swims of ``robots.chapter7_fish`` fins driven by sinusoids (``amplitude`` rad,
    ``frequency`` Hz), all broadcast to [n]: ``speed`` [n] m/s, the mean over the last
    ``window`` s, and ``record`` (``evaluate``'s trajectory every ``record_dt`` s, default one
    record per swim; leaves [n, samples]). Each fin runs at ``physics.integrator.stable_dt``
    (``dt`` or a power-of-two fraction, from its fastest joint); a swim that still diverges is
    re-run at half and a quarter of its step; NaN (speed and record) if it never swims."""
    from ..physics.integrator import stable_dt

    record_dt = duration if record_dt is None else record_dt
    cols = [np.asarray(x, float).ravel() for x in np.broadcast_arrays(length, depth, modulus, amplitude, frequency)]
    steps = stable_dt(robots.chapter7_fish(*(jnp.asarray(c) for c in cols[:3]), n_segments).fin, dt)
    speed = np.full(len(cols[0]), np.nan)
    record = {}
    for div in (1, 2, 4):
        for step in np.unique(steps):
            idx = np.flatnonzero((steps == step) & np.isnan(speed))
            if len(idx) == 0:
                continue
            c = [jnp.asarray(x[idx]) for x in cols]
            out = evaluate(robots.chapter7_fish(*c[:3], n_segments), Sinusoid(c[3], c[4]), duration,
                           dt=float(step) / div, window_start=duration - window, record_dt=record_dt, backend=backend)
            ok = np.asarray(out["feasible"])
            speed[idx] = np.where(ok, np.asarray(out["speed"], float), np.nan)
            for k, v in out["record"].items():
                v = np.asarray(v, float).reshape(len(idx), -1)
                record.setdefault(k, np.full((len(speed), v.shape[1]), np.nan))[idx] = np.where(ok[:, None], v, np.nan)
    return dict(speed=speed, record=record)


def open_loop_speed(length, depth, modulus, amplitude, frequency, **kw):
    """``open_loop_swim(...)["speed"]``: mean speed [n] m/s over the last ``window`` s (NaN if
    the swim never runs)."""
    return open_loop_swim(length, depth, modulus, amplitude, frequency, **kw)["speed"]


def fin_feasibility(length, depth, modulus, *, frequencies=FREQUENCIES, amplitude=None,
                    min_speed=MIN_SPEED, duration=DURATION, window=WINDOW, dt=DT, n_segments=SEGMENTS,
                    chunk=8192, progress=False, backend=None) -> dict:
    """Feasibility of fins ``length``, ``depth`` (m) and ``modulus`` (Pa), broadcast to one
    shape [n] (see module docstring). Returns a dict of arrays [n] (``speed`` [n, F] m/s):
    ``feasible``, ``acting`` (+1 direct, -1 reverse, 0 switching), ``reaches`` (fastest >=
    min_speed), ``aspect_ok``, ``diverged``, ``speed``. ``chunk`` fins per simulator call;
    ``amplitude`` (rad) defaults to ``loop_amplitude()``."""
    amplitude = loop_amplitude() if amplitude is None else amplitude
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

    f = np.asarray(frequencies, float)
    bar = tqdm(total=len(todo), disable=not progress, desc="feasibility", unit="fin")
    for s in range(0, len(todo), chunk):
        idx = todo[s:s + chunk]
        rep = lambda x, idx=idx: np.repeat(x[idx], len(f))
        v = open_loop_speed(rep(L), rep(D), rep(E), amplitude, np.tile(f, len(idx)), duration=duration,
                            window=window, dt=dt, n_segments=n_segments, backend=backend)
        speed[idx] = v.reshape(len(idx), len(f))
        bar.update(len(idx))
    bar.close()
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
