"""Search-objective time on one host device vs all of them (``fishjax.engine.across_devices``).

The chapter-6 DE objective (``speed_control.tracking_problem``: population x Table 6.2's 9
fins, closed loop on the chapter-6 reference) and a chapter-4 swim objective, each called as
the search driver calls it: from a ``jax.pure_callback`` inside a jitted step (the chapter-4
case swims fixed designs of Table 4.1; the genomes only set the batch). Medians of
repeats, one device and all devices side by side in one run. Then one whole NSGA-II
generation with the step fused into one jitted call (the callback inside it) vs the
driver's split ask / evaluate / tell (``search.driver._compiled_step``). Writes
benchmarks/results/devices.json. ``--duration`` shortens the simulated window (s)."""
import argparse
import json
import os
import platform
import time

import fishjax  # noqa: F401  (first: exposes the CPU cores as host devices before jax loads)

# isort: split
import jax
import jax.numpy as jnp
import numpy as np

from fishjax import Sinusoid, evaluate
from fishjax.experiments.chapter4 import e4_1
from fishjax.experiments.chapter5 import e5_1
from fishjax.experiments.chapter6 import speed_control
from fishjax.search import NSGA2, Problem, make_step
from fishjax.search.driver import _compiled_step, _generation_keys, _init_states, _raw_keys

REPEATS = 3


def seconds_per_call(problem, genomes):
    fn = jax.jit(problem.evaluate)
    jax.block_until_ready(fn(genomes))  # compile
    reps = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        out = jax.block_until_ready(fn(genomes))
        reps.append(time.perf_counter() - t)
    return float(np.median(reps)), np.asarray(out[0])


def driver_generation(duration):
    """Seconds and process CPU / wall of one NSGA-II generation on Table 5.1 swims (8 x 64
    designs): the step fused into one jitted call vs the driver's ask / evaluate / tell."""
    cfg = dict(e5_1.NSGA_FULL, runs=8, duration=duration, window_start=duration / 2)
    prob, algo = e5_1.chapter5_problem(cfg), NSGA2(64, 5, 2)
    states, run_keys = _init_states(algo, _raw_keys(jax.random.PRNGKey(0), 8), algo.chapter5_params())
    keys = _generation_keys(run_keys, np.arange(2 + REPEATS))
    steps = {"fused": jax.jit(jax.vmap(make_step(algo, prob))), "split": _compiled_step(algo, prob, None)}
    out = {}
    for name, step in steps.items():
        st = states
        for g in range(2):  # compile: the first generation and the later ones
            st = jax.block_until_ready(step(st, keys[g])[0])
        walls, cpus = [], []
        for g in range(2, 2 + REPEATS):
            t0, w = os.times(), time.perf_counter()
            st = jax.block_until_ready(step(st, keys[g])[0])
            w = time.perf_counter() - w
            walls.append(w)
            cpus.append((os.times().user - t0.user) / w)
        out[name] = dict(seconds=float(np.median(walls)), cpu_per_wall=float(np.median(cpus)))
    out["speedup_split_over_fused"] = out["fused"]["seconds"] / out["split"]["seconds"]
    return out


def _max_rel(a, b):
    """Largest |a - b| / |a| over members finite in both; NaN patterns must agree."""
    if not np.array_equal(np.isnan(a), np.isnan(b)):
        return float("inf")
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.max(np.abs(a[ok] - b[ok]) / np.maximum(np.abs(a[ok]), 1e-12), initial=0.0))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--population", type=int, default=50)
    args = ap.parse_args()
    genomes = jax.random.uniform(jax.random.PRNGKey(0), (args.population, 5))
    cases = {}
    for devices in ([jax.devices()[0]], jax.devices()):
        prob = speed_control.tracking_problem("bench", speed_control.TABLE_6_2, jax.random.PRNGKey(1),
                                              duration=args.duration, devices=devices, **speed_control.SIM)
        cases[f"ch6_de_objective/{len(devices)}"] = seconds_per_call(prob, genomes)
    cfg = dict(e4_1.NSGA_FULL, duration=args.duration, window_start=args.duration / 2)
    genomes4 = jax.random.uniform(jax.random.PRNGKey(0), (4 * args.population, e4_1.TABLE_4_1.size))
    params = e4_1.TABLE_4_1.decode(genomes4)
    fish = e4_1.make_fish(params, int(cfg["segments"]))
    ctrl = Sinusoid(amplitude=params["amplitude"], frequency=params["frequency"])
    for devices in ([jax.devices()[0]], jax.devices()):
        def host(x, devices=devices):
            m = evaluate(fish, ctrl, float(cfg["duration"]), window_start=float(cfg["window_start"]),
                         dt=float(cfg["dt"]), devices=devices)
            return np.asarray(m["speed"], np.float32)

        swim = Problem("bench-ch4", e4_1.TABLE_4_1.size, lambda x: jax.pure_callback(
            host, jax.ShapeDtypeStruct(x.shape[:1], jnp.float32), x))
        cases[f"ch4_swim_objective/{len(devices)}"] = seconds_per_call(swim, genomes4)
    n = len(jax.devices())
    result = {
        "benchmark": "devices",
        "machine": {"jax": jax.__version__, "devices": n, "cpu_count": os.cpu_count(),
                    "python": platform.python_version(), "xla_flags": os.environ.get("XLA_FLAGS", "")},
        "setup": {"duration_s": args.duration, "ch6_members": args.population * 9,
                  "ch4_members": 4 * args.population, "repeats": REPEATS},
        "seconds": {k: v[0] for k, v in cases.items()},
        "speedup_all_over_one": {name: cases[f"{name}/1"][0] / cases[f"{name}/{n}"][0]
                                 for name in ("ch6_de_objective", "ch4_swim_objective")},
        "ch5_nsga2_generation": driver_generation(args.duration),
        "max_relative_difference": {name: _max_rel(cases[f"{name}/1"][1], cases[f"{name}/{n}"][1])
                                    for name in ("ch6_de_objective", "ch4_swim_objective")},
    }
    os.makedirs("benchmarks/results", exist_ok=True)
    with open("benchmarks/results/devices.json", "w") as f:
        json.dump(result, f, indent=1)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
