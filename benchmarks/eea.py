"""The EEA's cost per round and per run at the text's sizes (section 7.4.2: exploration 25 x 25,
estimation 25 x 100), on both plants:

- the aquatic robot of 7.7 (25 experiments per run, positions known; inference adds its GA
  every 35 generations), on both of its backends side by side: the host path that 7.7 uses
  (``AQUATIC``, backend "auto": every batch through ``fishjax.engine.run``, the C kernel here)
  and the pure-JAX plant the EEA jits whole (``AquaticPlant(backend="jax")``, 7.7 before
  fishjax 0.6);
- the chapter-7 fin of 8.1 (8 experiments per run).

Every round simulates the same fixed batch (experiments live in [max_experiments] arrays,
masked), so a round costs the same whatever its number: per run = rounds x per round. One
round is timed after a warm-up round (compilation and kernel builds excluded; they are
reported separately). The dissertation gave each EEA run 48 h of CPU for 25 rounds.

Writes benchmarks/results/eea.json. ``python benchmarks/eea.py`` (~5 min idle).
"""
import fishjax as fj  # noqa: F401  (before jax: exposes the CPU cores as host devices)

# isort: split

import datetime
import json
import os
import time

import jax

from fishjax.experiments.chapter7 import e7_7
from fishjax.modes import selfmodel
from fishjax.modes.aquatic import AQUATIC, AquaticPlant
from fishjax.search import eea
from fishjax.units import CM, GPA

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "eea.json")


def time_rounds(ee, target, rounds_per_run):
    t0 = time.perf_counter()
    st = ee.round(ee.init(jax.random.key(0), target))  # warm-up: compiles, builds kernels
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    ee.round(st)
    per_round = time.perf_counter() - t0
    return dict(first_round_s=first, per_round_s=per_round, rounds_per_run=rounds_per_run,
                per_run_s=per_round * rounds_per_run, per_run_min=per_round * rounds_per_run / 60,
                simulated_robot_seconds_per_round=ee.duration * (ee.action_generations * ee.action_population
                                                                 * (ee.n_hypotheses or ee.model_population)
                                                                 + ee.model_generations * ee.model_population
                                                                 * ee.max_experiments),
                load_average=os.getloadavg()[0])


def main():
    res = dict(when=datetime.datetime.now().isoformat(timespec="seconds"), cores=os.cpu_count(),
               load_average_at_start=os.getloadavg()[0], dissertation_per_run_h=48.0)
    for name, plant in (("aquatic_7_7_known", AQUATIC), ("aquatic_7_7_known_jax", AquaticPlant(backend="jax"))):
        res[name] = time_rounds(eea.EEA(plant=plant, positions="known", max_experiments=25), e7_7.TARGET, 25)
        print(name, res[name], flush=True)
    res["aquatic_jax_over_host_per_round"] = (res["aquatic_7_7_known_jax"]["per_round_s"]
                                              / res["aquatic_7_7_known"]["per_round_s"])
    res["fin_8_1"] = time_rounds(selfmodel.fin_eea(max_experiments=8), selfmodel.FinModel(8 * CM, 2.6 * CM, 1.5 * GPA), 8)
    print("fin", res["fin_8_1"], flush=True)
    res["load_average_at_end"] = os.getloadavg()[0]
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as fh:
        json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
