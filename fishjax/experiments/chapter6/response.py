"""Is the fish direct-acting? Speed vs tail frequency, and its classification (Fig. 6.14).

MFAC assumes a *direct-acting* plant: raising the controller output u (tail frequency)
raises the output y (speed). ``speed_frequency_curve`` measures y(u) open loop (steady
swims at fixed amplitude, one batched call); ``classify_response`` labels a curve

- ``"direct"``: speed never falls significantly as frequency rises;
- ``"reverse"``: it never rises significantly;
- ``"switching"``: both happen, i.e. the sign of dy/du changes (the 200 % fin of
  Fig. 6.14 turns reverse-acting near 1.5 Hz and direct-acting again near 3.5 Hz).

"Significantly": a change of direction counts once the curve has retreated from its last
peak (trough) by more than ``tolerance`` x its speed range (default 5 %), a zigzag filter,
so wiggles and flat stretches neither flip the label nor split a dip in two.
"""
from __future__ import annotations

import numpy as np

DEFAULT_TOLERANCE = 0.05


def _zigzag(v, threshold):
    """Significant monotone runs of ``v``: (start, end, sign) index triples, where a turn
    is confirmed once the curve retreats from its last extreme by more than ``threshold``
    (a zigzag / hysteresis filter, so small wiggles never split or flip a run)."""
    runs, direction, start, lo, hi, ext = [], 0, 0, 0, 0, 0
    for i in range(1, len(v)):
        if direction == 0:
            lo = i if v[i] < v[lo] else lo
            hi = i if v[i] > v[hi] else hi
            if v[i] - v[lo] > threshold:
                direction, start, ext = 1, lo, i
            elif v[hi] - v[i] > threshold:
                direction, start, ext = -1, hi, i
        elif direction * (v[i] - v[ext]) >= 0:
            ext = i
        elif direction * (v[ext] - v[i]) > threshold:
            runs.append((start, ext, direction))
            direction, start, ext = -direction, ext, i
    if direction:
        runs.append((start, ext, direction))
    return runs


def classify_response(frequencies, speeds, tolerance: float = DEFAULT_TOLERANCE) -> dict:
    """Label a speed-vs-frequency curve (see module docstring).

    frequencies [Hz], increasing; speeds [m/s] (any unit), same length >= 3, finite.
    Returns ``dict(kind, switch_frequencies, rising, falling)``: ``switch_frequencies``
    are the frequencies [Hz] where the significant direction changes (peaks / troughs);
    ``rising`` / ``falling`` the (f_start, f_end) spans of significant runs.
    """
    f = np.asarray(frequencies, float)
    v = np.asarray(speeds, float)
    if f.ndim != 1 or f.shape != v.shape or len(f) < 3:
        raise ValueError(f"frequencies and speeds must be 1-D of equal length >= 3, got {f.shape} and {v.shape}")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(v))):
        raise ValueError("frequencies and speeds must be finite (an infeasible swim has no speed)")
    if not np.all(np.diff(f) > 0):
        raise ValueError("frequencies must be strictly increasing")
    if not 0.0 < tolerance < 1.0:
        raise ValueError(f"tolerance must lie in (0, 1), got {tolerance}")
    runs = _zigzag(v, tolerance * float(np.ptp(v)))
    rising = [(float(f[a]), float(f[b])) for a, b, d in runs if d > 0]
    falling = [(float(f[a]), float(f[b])) for a, b, d in runs if d < 0]
    switches = [float(f[b]) for _, b, _ in runs[:-1]]
    kind = "switching" if rising and falling else ("reverse" if falling else "direct")
    return dict(kind=kind, switch_frequencies=switches, rising=rising, falling=falling)


def speed_frequency_curve(fish, frequencies, amplitude, duration: float = 12.0, window_start: float = 6.0,
                          dt: float = 5e-3):
    """Steady mean speed [m/s] of ``fish`` (one, unbatched) at each tail frequency [Hz],
    sinusoid of ``amplitude`` [rad], averaged over [window_start, duration] s; one batched
    ``evaluate`` call. Infeasible (diverged) swims raise."""
    import jax.numpy as jnp

    from ...control.signals import Sinusoid
    from ...loops.swim import evaluate

    fr = jnp.asarray(np.asarray(frequencies, float))
    ctrl = Sinusoid(amplitude=jnp.full(fr.shape, float(amplitude)), frequency=fr)
    m = evaluate(fish, ctrl, duration, window_start=window_start, dt=dt)
    if not bool(np.all(np.asarray(m["feasible"]))):
        bad = np.asarray(frequencies)[~np.asarray(m["feasible"], bool)]
        raise FloatingPointError(f"simulation diverged at frequencies {bad} Hz (try a smaller dt)")
    return np.asarray(m["speed"], float)
