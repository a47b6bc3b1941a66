"""``fishjax.search.run`` vs pymoo's ``minimize`` on ZDT1, compile included, and the fixed cost
of a second ``run`` call with the same shapes.

- ZDT1 (30 variables), NSGA-II pop 100 x 250 generations, 1 seed, hypervolume recorded
  (reference 1.1, 1.1); ours with its defaults, pymoo's ``NSGA2(pop_size=100)`` with its own.
  Ours is timed as a user meets it: the first ``run`` call of a fresh process (tracing and
  XLA compilation included; the persistent XLA cache that ``import fishjax`` enables is
  switched off with FISHJAX_XLA_CACHE=0), and the first call of a fresh process whose
  persistent cache a previous process filled. Each of those is its own subprocess; pymoo
  runs in this process between them (side by side: the machine is shared and noisy).
- The fixed per-call cost once compiled: a second ``run`` call with the same algorithm,
  problem and shapes (new key) for 1 generation, and for NSGA-II 250 and DE (sphere-10,
  pop 50) 2 vs 301 generations: ``overhead = t(G) - G x per-generation time``.
- The same measurements with the search code of the commit before the compile cache
  (``BEFORE``), from a ``git archive`` of that commit in a temporary directory.

Writes benchmarks/results/search_vs_pymoo.json and .png.

    python benchmarks/search_vs_pymoo.py   # about 3-4 min on 2 shared cores
"""
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
OUT = os.path.join(HERE, "results", "search_vs_pymoo.json")
FIG = os.path.join(HERE, "results", "search_vs_pymoo.png")
POP, GENS, DIMS, REF = 100, 250, 30, [1.1, 1.1]
REPEATS = 3  # fresh-process runs of ours and pymoo runs, interleaved
OVERHEAD_REPEATS = 7
BEFORE = "d76e7bf"  # last commit before the compile cache (driver re-jitted init every call)

#: one fresh process: import, then the first run call, then second calls (JSON on stdout)
CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import fishjax, jax, numpy as np
import fishjax.search as fs
imported = time.perf_counter() - t0
algo, prob = fs.NSGA2(%(pop)d, %(dims)d), fs.zdt1(%(dims)d)
t = time.perf_counter()
res = fs.run(algo, prob, jax.random.PRNGKey(0), %(gens)d, 1, hv_ref=%(ref)r, progress=False)
first = time.perf_counter() - t
out = dict(import_s=imported, first_call_s=first, hypervolume=float(res.hypervolume[-1, 0]))
if %(second)r:
    def timed(a, p, g, seed):
        t = time.perf_counter()
        fs.run(a, p, jax.random.PRNGKey(seed), g, 1, hv_ref=%(ref)r if p.num_objectives == 2 else None, progress=False)
        return time.perf_counter() - t
    med = lambda xs: float(np.median(xs))
    nsga = {g: med([timed(algo, prob, g, 10 + i) for i in range(%(reps)d)]) for g in (1, 2, %(gens)d)}
    de, sph = fs.DE(50, 10), fs.sphere(10)
    timed(de, sph, 2, 0)  # compile
    dem = {g: med([timed(de, sph, g, 20 + i) for i in range(%(reps)d)]) for g in (1, 2, 301)}
    out.update(nsga2_second_call_s={str(k): v for k, v in nsga.items()}, de_second_call_s={str(k): v for k, v in dem.items()})
print("RESULT " + json.dumps(out))
"""


def child(env_extra, tree=None, second=False):
    code = CHILD % dict(pop=POP, dims=DIMS, gens=GENS, ref=REF, second=second, reps=OVERHEAD_REPEATS)
    env = dict(os.environ, **env_extra)
    if tree:
        env["PYTHONPATH"] = tree
    out = subprocess.run([sys.executable, "-c", code], cwd=tree or REPO, env=env, capture_output=True, text=True, check=True)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[7:])


def pymoo_run(seed):
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem

    from fishjax.search import hypervolume

    t = time.perf_counter()
    res = minimize(get_problem("zdt1", n_var=DIMS), NSGA2(pop_size=POP), ("n_gen", GENS), seed=seed)
    return time.perf_counter() - t, float(hypervolume(res.F, REF))


def overhead(second):
    """Fixed cost of a call: t(G) minus G x the per-generation time from the longest call."""
    g = {int(k): v for k, v in second.items()}
    g_max = max(g)
    per_gen = (g[g_max] - g[1]) / (g_max - 1)
    return dict(per_generation_s=per_gen, **{f"overhead_{k}_generations_s": v - k * per_gen for k, v in sorted(g.items())})


def main():
    import jax

    import fishjax  # noqa: F401  (machine info only)

    cold_env = {"FISHJAX_XLA_CACHE": "0"}
    ours_cold, ours_warm, pymoo = [], [], []
    with tempfile.TemporaryDirectory() as cache:
        warm_env = {"FISHJAX_XLA_CACHE": "1"}
        for i in range(REPEATS):
            ours_cold.append(child(cold_env, second=(i == 0)))
            pymoo.append(pymoo_run(i))
            print(f"[{i}] ours cold first call {ours_cold[-1]['first_call_s']:.2f} s, pymoo {pymoo[-1][0]:.2f} s", flush=True)
        # persistent cache: the first process fills a fresh cache directory, the next ones read it
        env = dict(warm_env, HOME=cache)  # fishjax puts its cache under ~/.cache/fishjax/xla
        child(env)
        for i in range(REPEATS):
            ours_warm.append(child(env))
            print(f"[{i}] ours first call, persistent cache warm {ours_warm[-1]['first_call_s']:.2f} s", flush=True)
    with tempfile.TemporaryDirectory() as tree:
        archive = subprocess.run(["git", "-C", REPO, "archive", BEFORE, "fishjax"], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tree], input=archive, check=True)
        before = child(cold_env, tree=tree, second=True)
        print(f"before ({BEFORE}): first call {before['first_call_s']:.2f} s, second 1-gen call "
              f"{before['nsga2_second_call_s']['1']:.3f} s", flush=True)
    after = ours_cold[0]
    med = lambda xs: float(np.median(xs))
    results = {
        "benchmark": "search_vs_pymoo",
        "timestamp": datetime.datetime.now(datetime.timezone.utc).isoformat(),
        "machine": {"jax": jax.__version__, "numpy": np.__version__, "cpu_count": os.cpu_count(),
                    "platform": platform.platform(), "python": platform.python_version(),
                    "load_average_1_5_15": list(os.getloadavg())},
        "setup": {
            "problem": f"ZDT1, {DIMS} variables", "population": POP, "generations": GENS, "replicates": 1,
            "hv_reference": REF, "ours": "fishjax.search.run(NSGA2(100, 30), zdt1(), key, 250, 1, hv_ref=...) with "
            "its default parameters", "pymoo": "pymoo.optimize.minimize(get_problem('zdt1'), NSGA2(pop_size=100), "
            "('n_gen', 250), seed=s), its defaults",
            "note": "Ours: first run call of a fresh process (import excluded, tracing + XLA compilation "
                    "included), persistent XLA cache off (FISHJAX_XLA_CACHE=0) or warm (a previous process "
                    "filled it). Interleaved with the pymoo runs on a shared 2-core machine (noise about +/-30 %): "
                    "compare medians. Second calls: same algorithm, problem and shapes, new key; overhead = "
                    f"t(G) - G x per-generation time. 'before' = the search code of commit {BEFORE}.",
        },
        "zdt1_first_call": {
            "ours_cold_s": [r["first_call_s"] for r in ours_cold], "ours_cold_median_s": med([r["first_call_s"] for r in ours_cold]),
            "ours_warm_cache_s": [r["first_call_s"] for r in ours_warm],
            "ours_warm_cache_median_s": med([r["first_call_s"] for r in ours_warm]),
            "pymoo_s": [p[0] for p in pymoo], "pymoo_median_s": med([p[0] for p in pymoo]),
            "ours_cold_over_pymoo": med([r["first_call_s"] for r in ours_cold]) / med([p[0] for p in pymoo]),
            "ours_hypervolume": [r["hypervolume"] for r in ours_cold], "pymoo_hypervolume": [p[1] for p in pymoo],
            "before_cold_s": before["first_call_s"],
        },
        "second_call": {
            "nsga2_zdt1_pop100": {"seconds": after["nsga2_second_call_s"], **overhead(after["nsga2_second_call_s"])},
            "de_sphere10_pop50": {"seconds": after["de_second_call_s"], **overhead(after["de_second_call_s"])},
            "before": {
                "nsga2_zdt1_pop100": {"seconds": before["nsga2_second_call_s"], **overhead(before["nsga2_second_call_s"])},
                "de_sphere10_pop50": {"seconds": before["de_second_call_s"], **overhead(before["de_second_call_s"])},
            },
            "target_overhead_s": 0.05,
        },
    }
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as fh:
        json.dump(results, fh, indent=1)
    figure(results)
    z, s = results["zdt1_first_call"], results["second_call"]
    print(json.dumps({"ours_cold_median_s": z["ours_cold_median_s"], "ours_warm_cache_median_s": z["ours_warm_cache_median_s"],
                      "pymoo_median_s": z["pymoo_median_s"],
                      "nsga2_overhead_2_gens_s": s["nsga2_zdt1_pop100"]["overhead_2_generations_s"],
                      "de_overhead_2_gens_s": s["de_sphere10_pop50"]["overhead_2_generations_s"]}, indent=1))


def figure(results):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    z, s = results["zdt1_first_call"], results["second_call"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    labels = ["ours\nno XLA cache", "ours\nwarm XLA cache", "pymoo", f"ours before\n({BEFORE})"]
    vals = [z["ours_cold_s"], z["ours_warm_cache_s"], z["pymoo_s"], [z["before_cold_s"]]]
    a.bar(range(4), [np.median(v) for v in vals], color=["C0", "C0", "C1", "C7"])
    for i, v in enumerate(vals):
        a.plot([i] * len(v), v, "k.", ms=4)
    a.set_xticks(range(4), labels, fontsize=8)
    a.set_ylabel("wall time (s)")
    a.set_title(f"ZDT1, NSGA-II {POP} x {GENS} gens, first call", fontsize=9)
    names = ["NSGA-II ZDT1\n2 gens", "DE sphere-10\n2 gens"]
    now = [s["nsga2_zdt1_pop100"]["overhead_2_generations_s"], s["de_sphere10_pop50"]["overhead_2_generations_s"]]
    old = [s["before"]["nsga2_zdt1_pop100"]["overhead_2_generations_s"], s["before"]["de_sphere10_pop50"]["overhead_2_generations_s"]]
    x = np.arange(2)
    b.bar(x - 0.2, np.asarray(old) * 1e3, 0.4, color="C7", label=f"before ({BEFORE})")
    b.bar(x + 0.2, np.asarray(now) * 1e3, 0.4, color="C0", label="now")
    b.axhline(50, color="k", ls="--", lw=0.8, label="50 ms target")
    b.set_yscale("log")
    b.set_xticks(x, names, fontsize=8)
    b.set_ylabel("fixed cost of a second run call (ms)")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(FIG, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
