"""Does the chapter-6 MFAC's evolved sampling period T_s (0.7-0.9 ms, below
the 2 ms RK4 step) make the controller depend on the integrator's rate?

The published best controllers of 6.2 and 6.3 (``docs/results/6.x/controller.json``) track the
chapter-6 reference on the default fin and on the 9 Table 6.2 fins:

- at the evolution's dt = 2 ms and at dt = 1 ms and 0.5 ms with the evolved T_s (which is
  below every dt, so the controller updates once per step: a finer step makes it 2x / 4x
  faster);
- at dt = 0.5 ms with T_s forced to 2 ms (the rate it ran at during evolution, now decoupled
  from the step), and with T_s = 10 ms and 50 ms.

If the MAE at (evolved T_s, 0.5 ms) differs from (T_s = 2 ms, 0.5 ms) while the latter matches
dt = 2 ms, the evolved gain is tuned to the integrator's rate (an artefact); if all agree, T_s
below dt is harmless. Writes benchmarks/results/sampling_period.json (~3 min).
"""
import fishjax as fj  # noqa: F401  (before jax: exposes the CPU cores as host devices)

# isort: split

import json
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from fishjax.control.mfac import decode_ch6
from fishjax.experiments.chapter6.speed_control import TABLE_6_2, initial_state, load_controller, run_controllers
from fishjax.units import CM

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "sampling_period.json"
CASES = [("evolved T_s", None, 2e-3), ("evolved T_s", None, 1e-3), ("evolved T_s", None, 5e-4),
         ("T_s = 2 ms", 2e-3, 5e-4), ("T_s = 10 ms", 1e-2, 5e-4), ("T_s = 50 ms", 5e-2, 5e-4)]


def main():
    res = dict(date=time.strftime("%Y-%m-%dT%H:%M:%S"), load_average=os.getloadavg()[0], controllers={})
    for source in ("6.2", "6.3"):
        found = load_controller(ROOT / "docs" / "results" / source / "controller.json")
        if found is None:
            continue
        genes, kd = found
        params = decode_ch6(jnp.asarray(genes)[None])
        state = initial_state(jax.random.wrap_key_data(jnp.asarray(kd)), params)
        rows = {}
        for name, t_s, dt in CASES:
            p = params if t_s is None else params.replace(t_out=jnp.full_like(params.t_out, t_s),
                                                          t_wt=jnp.full_like(params.t_wt, t_s))
            out = run_controllers(p, state, [(100, 100)] + list(TABLE_6_2), "ch6", 60.0, dt=dt)
            mae = out["mae"][0] / CM
            rows[f"{name}, dt {dt * 1e3:g} ms"] = dict(default_fin_cm_s=float(mae[0]),
                                                         table_6_2_mean_cm_s=float(np.nanmean(mae[1:])))
            print(source, name, dt, rows[f"{name}, dt {dt * 1e3:g} ms"], flush=True)
        res["controllers"][source] = dict(evolved_t_s_ms=float(params.t_out[0]) * 1e3, mae=rows)
    OUT.write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
