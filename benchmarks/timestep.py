"""Time step of the servo-fish searches: does RK4 at 2 or 5 ms give the fitness of 1 ms?

The chapter-3 GAs (3.3-3.9) and the chapter-4 NSGA-II (4.1) swim the 3-segment servo
prototype, at dt = 1 ms they are the bulk of the remaining full-scale cost
(docs/runs.md). For each of their
gene spaces this swims the same random genomes (uniform in [0, 1], plus the corners of the
box where it has <= 4 genes) with each experiment's own duration, window and fitness at
several steps, and compares the fitness with dt = 1 ms: feasibility changes, the largest
difference relative to the largest fitness, Spearman's rank correlation (what selection
sees) and whether the best genome stays best; plus the wall time of each step, side by side.
Writes benchmarks/results/timestep.json.

    python benchmarks/timestep.py [--genomes 256] [--steps 1e-3 5e-4 2e-3 5e-3]

The first step is the reference; a smaller second one shows how converged the reference is.
"""
import argparse
import itertools
import json
import platform
import time

import fishjax

# isort: split
import jax
import numpy as np
from scipy.stats import spearmanr

from fishjax import robots
from fishjax.design import evaluate_designs
from fishjax.experiments import chapter3
from fishjax.experiments.chapter3 import e3_3, e3_4, e3_5, e3_7, e3_8, e3_9
from fishjax.experiments.chapter4 import e4_1
from fishjax.experiments.common import turning_rate


def speed(metrics, params=None):
    """Fitness: mean speed over the window, m/s."""
    return metrics["speed"]

def families():
    """{name: (gene space, design, fitness, experiment config)} of the servo-fish searches."""
    c37 = chapter3.controller_designs(dict(segments=3), with_spring=True)
    segs = 3
    ctrl = chapter3.sinusoid({}, amplitude=np.deg2rad(30.0), frequency=0.9)
    return {
        "3.3 modulus": (e3_3.MODULUS_GENES, lambda p: (robots.servo_prototype(segs, modulus=p["modulus"]), ctrl),
                        speed, e3_3.GA_E_FULL),
        "3.4 modulus, length": (e3_4.SHAPE_GENES, lambda p: (e3_4.fixed_area_fish(p["modulus"], p["length"]), ctrl),
                                speed, e3_4.SHAPE_FULL),
        "3.5 spring, 30 deg at 0.9 Hz": (chapter3.SPRING_GENES, lambda p: (chapter3.prototype(p, segs), ctrl), speed,
                                         e3_5.SPRING_FULL),
        "3.6/3.7 sinusoid + spring": (*c37["sinusoid"], speed, e3_7.COEVOLVE_FULL),
        "3.6/3.7 Matsuoka + spring": (*c37["mno"], speed, e3_7.COEVOLVE_FULL),
        "3.8 turning": (e3_8.TURN_GENES, lambda p: (chapter3.prototype(p, segs), chapter3.sinusoid(p)), turning_rate,
                        e3_8.TURN_FULL),
        "3.9 swim and turn": (e3_9.DUAL_GENES, e3_9.dual_design(segs), e3_9.speed_times_turning, e3_9.DUAL_FULL),
        "4.1 speed": (e4_1.TABLE_4_1, table_4_1_design, speed, e4_1.NSGA_FULL),
        "4.1 efficiency": (e4_1.TABLE_4_1, table_4_1_design, efficiency, e4_1.NSGA_FULL),
    }


def table_4_1_design(p):
    return e4_1.make_fish(p, 3), fishjax.Sinusoid(amplitude=p["amplitude"], frequency=p["frequency"])


def efficiency(m):
    """Chapter 4's second objective: effective / shaft power (as e4_1.swim)."""
    power = np.asarray(m["actuator_power"], np.float64)
    return np.where(power > 0, np.asarray(m["effective_power"]) / np.where(power > 0, power, 1.0), np.nan)


def genomes_for(size: int, n: int, seed: int):
    g = np.random.default_rng(seed).uniform(size=(n, size)).astype(np.float32)
    if size <= 4:
        g = np.concatenate([np.array(list(itertools.product([0.0, 1.0], repeat=size)), np.float32), g])
    return g


def compare(ref, other):
    both = np.isfinite(ref) & np.isfinite(other)
    scale = np.nanmax(np.abs(ref))
    diff = np.abs(other - ref)[both]
    return dict(feasible_lost=int(np.sum(np.isfinite(ref) & ~np.isfinite(other))),
                feasible_gained=int(np.sum(~np.isfinite(ref) & np.isfinite(other))),
                max_diff_over_max_fitness=float(diff.max() / scale),
                median_diff_over_max_fitness=float(np.median(diff) / scale),
                spearman=float(spearmanr(ref[both], other[both]).statistic),
                best_unchanged=bool(np.nanargmax(ref) == np.nanargmax(other)),
                best_fitness_rel_change=float((np.nanmax(other) - np.nanmax(ref)) / np.nanmax(ref)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--genomes", type=int, default=256)
    ap.add_argument("--steps", type=float, nargs="+", default=[1e-3, 5e-4, 2e-3, 5e-3])
    ap.add_argument("--out", default="benchmarks/results/timestep.json")
    args = ap.parse_args()
    report = dict(machine=platform.processor() or platform.machine(), devices=len(jax.devices()),
                  genomes=args.genomes, reference_dt_s=args.steps[0], families={})
    for name, (space, design, fitness, cfg) in families().items():
        g = genomes_for(space.size, args.genomes, seed=0)
        fit, seconds = {}, {}
        for dt in args.steps:
            kw = dict(duration=float(cfg["duration"]), window_start=float(cfg["window_start"]), max_dt=dt,
                      record_dt=0.05)
            evaluate_designs(space, design, g, **kw)  # compile outside the timing
            t = time.perf_counter()
            m = evaluate_designs(space, design, g, **kw)
            seconds[dt] = time.perf_counter() - t
            swims = [m] if "feasible" in m else list(m.values())
            ok = np.logical_and.reduce([np.asarray(s["feasible"], bool) for s in swims])
            fit[dt] = np.where(ok, np.asarray(fitness(m), np.float64), np.nan)
        ref = fit[args.steps[0]]
        entry = dict(genomes=len(g), feasible_at_reference=int(np.isfinite(ref).sum()),
                     duration_s=float(cfg["duration"]), by_step={})
        for dt in args.steps:
            e = dict(seconds=seconds[dt], speedup=seconds[args.steps[0]] / seconds[dt])
            if dt != args.steps[0]:
                e.update(compare(ref, fit[dt]))
            entry["by_step"][f"{dt * 1e3:g} ms"] = e
        report["families"][name] = entry
        print(name, json.dumps(entry["by_step"], indent=1), flush=True)
    with open(args.out, "w") as f:
        json.dump(report, f, indent=1)


if __name__ == "__main__":
    main()
