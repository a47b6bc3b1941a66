"""Chapter-7 costs: the full parameter sweep and one Mode Discovery generation.

- ``sweep``: the 7.3 grid (1 mm x 1 mm x 0.1 GPa over Table 7.3; 143,970 fins with
  length >= 3 x depth, x 3 frequencies x 15 s) through ``modes.fin_feasibility``, timed
  end to end. ``--fraction F`` times a random F of the fins and scales the time by 1 / F
  (marked ``extrapolated``), for a machine that cannot spare the whole sweep.
- ``discovery``: generations of a full-size volume-selection run (pop 90, 5 scenarios, 60 s,
  dt 2 ms) at 1 and at ``--runs`` replicate runs batched, timed after a warm-up call; the
  estimate of a full run (110 evaluations of the population: 100 generations + 10 re-scorings)
  and of 40 runs follows.

Writes benchmarks/results/chapter7.json (key ``sweep_wall_s``) with the load average, which
on this shared machine says how much of the two cores the run had.
``python benchmarks/chapter7.py [--fraction 1.0] [--runs 4]``.
"""
import fishjax as fj  # noqa: F401  (before jax: exposes the CPU cores as host devices)

# isort: split

import argparse
import datetime
import json
import os
import time

import jax
import numpy as np

from fishjax import modes
from fishjax.experiments.chapter7.e7_3 import grid

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "chapter7.json")


def sweep(fraction: float) -> dict:
    fins, _ = grid(1e-3, 1e-3, 0.1e9)
    fins = fins[fins[:, 0] >= 3 * fins[:, 1] - 1e-12]
    n_all = len(fins)
    if fraction < 1:
        rng = np.random.default_rng(0)
        fins = fins[rng.choice(n_all, int(round(fraction * n_all)), replace=False)]
    modes.fin_feasibility(fins[:64, 0], fins[:64, 1], fins[:64, 2])  # compile outside the timing
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    r = modes.fin_feasibility(fins[:, 0], fins[:, 1], fins[:, 2], chunk=16384, progress=True)
    wall = time.perf_counter() - t0
    fish_s = 3 * 15.0 * len(fins)
    return dict(sweep_wall_s=round(wall / fraction, 1), extrapolated=fraction < 1, fraction=fraction,
                fins_timed=int(len(fins)), fins_full=int(n_all), feasible_timed=int(r["feasible"].sum()),
                fish_seconds_per_second=round(fish_s / wall), load_average_start=load,
                load_average_end=os.getloadavg()[0])


def discovery(runs: int) -> dict:
    cost = modes.Chapter7Tracking()
    rng = np.random.default_rng(1)
    scen = np.repeat(np.asarray(modes.CHAPTER7.base)[None], 5, 0)
    scen[:, 3:] = modes.CHAPTER7.sample(rng, 5)[:, 3:]  # base fin, 5 random references
    out = {}
    for r in sorted({1, runs}):
        genes = rng.random((r * 90 * 5, 9))
        rows = np.tile(scen, (r * 90, 1))
        cost(genes[:64], rows[:64])  # compile
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        cost(genes, rows)
        wall = time.perf_counter() - t0
        out[f"runs_{r}"] = dict(generation_s=round(wall, 2), members=len(genes),
                                fish_seconds_per_second=round(len(genes) * 60.0 / wall), load_average=load)
    per_gen = out[f"runs_{runs}"]["generation_s"] / runs
    out.update(full_run_h=round(110 * per_gen / 3600, 2), forty_runs_h=round(40 * 110 * per_gen / 3600, 1),
               note="110 population evaluations per run (100 generations + 10 re-scorings), 5 scenarios each; "
                    f"per-run cost from the {runs}-run batch")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fraction", type=float, default=1.0)
    ap.add_argument("--runs", type=int, default=4)
    args = ap.parse_args()
    res = dict(date=datetime.datetime.now().isoformat(timespec="seconds"), jax=jax.__version__,
               cpu_count=os.cpu_count(), sweep=sweep(args.fraction), discovery=discovery(args.runs))
    res["sweep_wall_s"] = res["sweep"]["sweep_wall_s"]
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(res, f, indent=1)
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
