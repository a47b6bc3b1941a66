"""Do the 6.4 adaptation limits measure the controller or the plant?

For every fin of the 6.4 sweeps (length 40-180 % at the default flexibility, flexibility
40-300 % at the default length; the chapter-6 fish, 3 segments, dt 2 ms) the plant's top
speed: the fastest open-loop speed over tail frequencies 0.25-3.5 Hz at the loop's 20 deg
(15 s swims, mean of the last 5 s). A fin whose top speed is below the chapter-6 reference's
13 cm/s plateau cannot track it with any controller. Compared with the published 6.4 ranges
(``docs/results/6.4/summary.json``). Writes benchmarks/results/plant_limits.json (~2 min).
"""
import fishjax as fj  # (before jax: exposes the CPU cores as host devices)

# isort: split

import json
import math
import os
import time
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from fishjax.experiments.chapter6.e6_4 import FULL
from fishjax.experiments.chapter6.speed_control import scenario_fish
from fishjax.units import CM

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "plant_limits.json"
PLATEAU = 13.0  # cm/s, control.references.CH6_V_CM.max()


FREQS = np.arange(0.25, 3.51, 0.25)  # Hz


def top_speed(flex, length, freqs=FREQS):
    """Fastest open-loop speed (cm/s) of each (flexibility %, length %) fin over ``freqs``."""
    fish = scenario_fish(np.repeat(flex, len(freqs)), np.repeat(length, len(freqs)))
    f = jnp.asarray(np.tile(freqs, len(flex)))
    out = fj.evaluate(fish, fj.Sinusoid(jnp.full_like(f, math.radians(20)), f), 15.0, dt=2e-3, window_start=10.0,
                      record_dt=15.0)
    v = np.where(np.asarray(out["feasible"]), np.asarray(out["speed"]), np.nan).reshape(len(flex), len(freqs))
    return np.nanmax(v, axis=1) / CM


def first_below(x, v, side):
    """The first sweep value beyond 100 % (``side`` +1 up, -1 down) whose top speed < PLATEAU."""
    order = np.argsort(x)[::side]
    for i in order:
        if side * (x[i] - 100.0) > 0 and v[i] < PLATEAU:
            return float(x[i])
    return None


def main():
    lengths, flexes = np.asarray(FULL["lengths"]), np.asarray(FULL["flexibilities"])
    v_len = top_speed(np.full(len(lengths), 100.0), lengths)
    v_flex = top_speed(flexes, np.full(len(flexes), 100.0))
    pub = json.loads((ROOT / "docs" / "results" / "6.4" / "summary.json").read_text())
    res = dict(date=time.strftime("%Y-%m-%dT%H:%M:%S"), load_average=os.getloadavg()[0], plateau_cm_s=PLATEAU,
               published_length_range_pct=pub["length_range_pct"],
               published_flexibility_range_pct=pub["flexibility_range_pct"],
               length=dict(pct=lengths.tolist(), top_speed_cm_s=v_len.tolist(),
                           plant_fails_above_pct=first_below(lengths, v_len, 1),
                           plant_fails_below_pct=first_below(lengths, v_len, -1)),
               flexibility=dict(pct=flexes.tolist(), top_speed_cm_s=v_flex.tolist(),
                                plant_fails_above_pct=first_below(flexes, v_flex, 1),
                                plant_fails_below_pct=first_below(flexes, v_flex, -1)))
    OUT.write_text(json.dumps(res, indent=1))
    print(json.dumps({k: v for k, v in res.items() if k not in ("length", "flexibility")}, indent=1))
    for k in ("length", "flexibility"):
        print(k, "plant fails above", res[k]["plant_fails_above_pct"], "below", res[k]["plant_fails_below_pct"])


if __name__ == "__main__":
    main()
