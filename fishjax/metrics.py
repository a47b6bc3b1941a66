"""Swimming metrics from a simulation's window integrals and trajectory (SI units).

- ``speed``: displacement over the window / window length, m/s (what a tank time trial
  measures, chapter 3.1.1); ``path_speed``: mean |V| of the centre of mass, m/s.
- ``heading``: direction of the window displacement, rad; ``angular_velocity``: mean yaw
  rate, rad/s; ``turning_radius``: least-squares circle through the window path, m.
- ``water_power``: mean power the fin puts into the water (eq. 4.3 summed over the fin),
  W; ``effective_power``: mean of (fin force . d)(velocity . d) along the unit window
  displacement d (chapter 4.1.3), W; ``efficiency`` = effective / water power.
- ``actuator_power`` (mean torque x hinge rate) and ``actuator_abs_power`` (mean |.|), W.
- ``thrust``: mean fin force along the initial heading of the window, N.
Every metric is NaN where the simulation diverged; ``feasible`` says which members did.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

#: The scalar metrics of :func:`summarize` (SI units, see above), one value per swim.
METRICS = ("speed", "path_speed", "heading", "angular_velocity", "turning_radius", "water_power",
           "effective_power", "efficiency", "actuator_power", "actuator_abs_power", "thrust")


def _sums0(*fs):
    """Each of ``fs`` summed along axis 0 in a fixed order (one row after another), all in
    one ``lax.scan``: XLA's reductions group the terms by the batch shape, so a batch cut
    into chunks would round differently."""
    add_rows = lambda totals, rows: (tuple(t + r for t, r in zip(totals, rows)), None)
    return jax.lax.scan(add_rows, tuple(jnp.zeros_like(f[0]) for f in fs), fs)[0]


def _circle_radius(x, y, weight):
    """Kasa algebraic circle fit: radius of the circle best through the weighted points.

    Points along axis 0 (any trailing batch axes); every sum in a fixed order (``_sums0``), so
    a member's radius does not depend on the batch it ran in."""
    sw, swx, swy = _sums0(weight, weight * x, weight * y)
    mx, my = swx / sw, swy / sw
    u, v = x - mx, y - my
    suu, svv, suv, suuu, suvv, svvv, svuu = _sums0(*(weight * f for f in (u * u, v * v, u * v, u**3, u * v * v,
                                                                          v**3, v * u * u)))
    b1, b2 = 0.5 * (suuu + suvv), 0.5 * (svvv + svuu)
    det = suu * svv - suv * suv
    uc = (b1 * svv - b2 * suv) / det
    vc = (b2 * suu - b1 * suv) / det
    return jnp.sqrt(uc**2 + vc**2 + (suu + svv) / sw)


def record_times(record):
    """The record's sample times (s) broadcast to the shape of its other leaves."""
    t, x = record["t"], record["x"]
    return jnp.broadcast_to(jnp.reshape(t, jnp.shape(t) + (1,) * (x.ndim - jnp.ndim(t))), x.shape)


def summarize(result, n_records=None):
    """Metrics dict from the output of ``loops.swim.simulate`` (components first, batch last).
    ``n_records``: the records' count (an int32 scalar, may be traced) when they are padded
    on axis 0 (the padding, finite, is left out of the fit: the same bits as unpadded)."""
    sums, T = result["sums"], result["window"]
    start, end = result["pose_start"], result["pose_end"]
    disp = end[:2] - start[:2]
    dist = jnp.sqrt((disp**2).sum(0))
    d = disp / jnp.maximum(dist, 1e-12)
    rec = result["record"]
    t = record_times(rec)
    if n_records is None:
        duration = t[-1] + (t[1] - t[0]) if t.shape[0] > 1 else t[-1]
        in_window = (t >= duration - T - 1e-9).astype(rec["x"].dtype)
    else:
        last = t[n_records - 1]
        duration = last if t.shape[0] == 1 else jnp.where(n_records > 1, last + (t[1] - t[0]), last)
        valid = (jnp.arange(t.shape[0]) < n_records).reshape((-1,) + (1,) * (t.ndim - 1))
        in_window = ((t >= duration - T - 1e-9) & valid).astype(rec["x"].dtype)
    water = sums["water_work"] / T
    effective = (d[:, None] * sums["force_velocity"] * d[None, :]).sum((0, 1)) / T
    thrust = sums["fin_impulse"][0] * jnp.cos(start[2]) + sums["fin_impulse"][1] * jnp.sin(start[2])
    out = dict(
        speed=dist / T,
        path_speed=sums["path_length"] / T,
        heading=jnp.arctan2(disp[1], disp[0]),
        angular_velocity=(end[2] - start[2]) / T,
        turning_radius=_circle_radius(rec["x"], rec["y"], in_window),
        water_power=water,
        effective_power=effective,
        efficiency=effective / water,
        actuator_power=sums["actuator_work"] / T,
        actuator_abs_power=sums["actuator_abs_work"] / T,
        thrust=thrust / T,
    )
    bad = result["diverged"]
    out = {k: jnp.where(bad, jnp.nan, v) for k, v in out.items()}
    out["feasible"] = ~bad
    return out
