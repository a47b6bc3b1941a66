"""Per-generation bookkeeping time of our NSGA-II vs pymoo and our DE vs scipy.

Everything except the objective evaluation: pymoo/scipy evaluation time is measured and
subtracted; ours keeps its (jitted, trivially cheap) ZDT1/sphere evaluation inside the
step, so our figures are upper bounds. Ours is timed as the driver runs it: one jitted,
replicate-vmapped (R = 1) generation step dispatched from Python per generation.
Writes benchmarks/results/search_overhead.json. Medians of repeats, side by side."""
import json
import os
import platform
import time

import jax
import numpy as np

import fishjax.search as fs
from fishjax.search.driver import _compiled_step, _generation_keys, _init_states, _raw_keys

REPEATS, GENS = 5, 20


def ours_per_gen(algo, problem):
    states, run_keys = _init_states(algo, _raw_keys(jax.random.PRNGKey(0), 1), None)
    vstep = _compiled_step(algo, problem, None)
    keys = _generation_keys(run_keys, np.arange(3 + REPEATS * GENS))
    for g in range(3):  # compile + warm up (generation 0 and later)
        states = jax.block_until_ready(vstep(states, keys[g])[0])
    reps = []
    for rep in range(REPEATS):
        t = time.perf_counter()
        for g in range(GENS):
            states = vstep(states, keys[3 + rep * GENS + g])[0]
        jax.block_until_ready(states)
        reps.append((time.perf_counter() - t) / GENS)
    return float(np.median(reps))


def pymoo_per_gen(pop):
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator
    from pymoo.problems import get_problem

    problem = get_problem("zdt1")
    reps = []
    for rep in range(REPEATS):
        algo = NSGA2(pop_size=pop)
        algo.setup(problem, seed=rep, verbose=False)
        ev = Evaluator()
        pop0 = algo.ask()
        ev.eval(problem, pop0)
        algo.tell(infills=pop0)
        total = evalt = 0.0
        for _ in range(GENS):
            t0 = time.perf_counter()
            off = algo.ask()
            t1 = time.perf_counter()
            ev.eval(problem, off)
            t2 = time.perf_counter()
            algo.tell(infills=off)
            t3 = time.perf_counter()
            total += t3 - t0
            evalt += t2 - t1
        reps.append((total - evalt) / GENS)
    return float(np.median(reps))


def scipy_per_gen(pop, d=10):
    from scipy.optimize import differential_evolution

    spent = [0.0]

    def f(x):  # vectorized: x is [D, S]
        t = time.perf_counter()
        y = np.sum(x**2, axis=0)
        spent[0] += time.perf_counter() - t
        return y

    reps = []
    for rep in range(REPEATS):
        spent[0] = 0.0
        t = time.perf_counter()
        differential_evolution(f, [(-5.12, 5.12)] * d, strategy="best2bin", popsize=pop // d, maxiter=GENS, tol=0,
                               atol=0, mutation=0.8, recombination=0.7, polish=False, seed=rep, init="random",
                               updating="deferred", vectorized=True)
        reps.append((time.perf_counter() - t - spent[0]) / (GENS + 1))
    return float(np.median(reps))


def main():
    out = {"machine": {"cpu_count": os.cpu_count(), "python": platform.python_version(), "jax": jax.__version__},
           "repeats": REPEATS, "generations_per_repeat": GENS, "nsga2_zdt1": {}, "de_sphere10": {}}
    for pop in (100, 1000):
        ours, ref = ours_per_gen(fs.NSGA2(pop, 30), fs.zdt1()), pymoo_per_gen(pop)
        out["nsga2_zdt1"][str(pop)] = {"ours_s_per_gen": ours, "pymoo_s_per_gen": ref, "pymoo_over_ours": ref / ours}
        print(f"NSGA-II pop {pop}: ours {ours * 1e3:.3f} ms, pymoo {ref * 1e3:.3f} ms, ratio {ref / ours:.2f}")
    for pop in (50, 1000):
        ours, ref = ours_per_gen(fs.DE(pop, 10), fs.sphere(10)), scipy_per_gen(pop)
        out["de_sphere10"][str(pop)] = {"ours_s_per_gen": ours, "scipy_s_per_gen": ref, "scipy_over_ours": ref / ours}
        print(f"DE pop {pop}: ours {ours * 1e3:.3f} ms, scipy {ref * 1e3:.3f} ms, ratio {ref / ours:.2f}")
    path = os.path.join(os.path.dirname(__file__), "results", "search_overhead.json")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
