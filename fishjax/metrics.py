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

import jax.numpy as jnp


def _circle_radius(x, y, weight):
    """Kasa algebraic circle fit: radius of the circle best through the weighted points."""
    sw = weight.sum()
    mx, my = (weight * x).sum() / sw, (weight * y).sum() / sw
    u, v = x - mx, y - my
    suu, svv, suv = (weight * u * u).sum(), (weight * v * v).sum(), (weight * u * v).sum()
    suuu, svvv = (weight * u**3).sum(), (weight * v**3).sum()
    suvv, svuu = (weight * u * v * v).sum(), (weight * v * u * u).sum()
    b1, b2 = 0.5 * (suuu + suvv), 0.5 * (svvv + svuu)
    det = suu * svv - suv * suv
    uc = (b1 * svv - b2 * suv) / det
    vc = (b2 * suu - b1 * suv) / det
    return jnp.sqrt(uc**2 + vc**2 + (suu + svv) / sw)


def summarize(result):
    """Metrics dict from the output of ``physics.simulate`` (works on batches via vmap)."""
    sums, T = result["sums"], result["window"]
    start, end = result["pose_start"], result["pose_end"]
    disp = end[:2] - start[:2]
    dist = jnp.sqrt((disp**2).sum())
    d = disp / jnp.maximum(dist, 1e-12)
    rec = result["record"]
    in_window = (rec["t"] >= rec["t"][-1] + (rec["t"][1] - rec["t"][0]) - T - 1e-9).astype(rec["x"].dtype)
    water = sums["water_work"] / T
    effective = d @ sums["force_velocity"] @ d / T
    e_psi = jnp.stack([jnp.cos(start[2]), jnp.sin(start[2])])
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
        thrust=sums["fin_impulse"] @ e_psi / T,
    )
    bad = result["diverged"]
    out = {k: jnp.where(bad, jnp.nan, v) for k, v in out.items()}
    out["feasible"] = ~bad
    return out
