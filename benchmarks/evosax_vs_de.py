"""evosax's CMA-ES and SNES (through ``fishjax.search.EvosaxStrategy``) against the project's
DE/best/2/bin on two chapter problems, at equal evaluations, over 20 seeds:

- **3.2, modulus**: maximise the mean speed of the chapter-3 servo prototype (3 segments,
  0.9 Hz, 30 deg, 10 s swims, speed over the whole swim) over one gene, Young's modulus
  E = gene x 5 GPa (``experiments.common.speed_problem``, as ``chapter3/e3_2.py``). Budget:
  100 evaluations per run, the hill climber's of experiment 3.2; every searcher P 5 x 20
  generations. The speed on a 201-point grid of E is recorded as the reference optimum.
- **6.2, MFAC genes**: minimise the MAE [cm/s] of MFAC tracking the chapter-6 reference on
  the default fin over the five Table 6.1 genes (``chapter6/speed_control.tracking_problem``
  with 6.2's scenario, 60 s, dt 2 ms, 3 segments and the weight key of 6.2's seed-0 run).
  Budget: 1500 evaluations per run (6.2 itself spent 50 x 150 = 7500): DE P 20 x 75
  generations (F 0.8, CR 0.7, as 6.2), CMA-ES and SNES P 10 x 150.

Every run goes through ``fishjax.search.run`` (replicates = seeds, the driver's keys from
``jax.random.key(SEED)``). Per seed: the best value found (best-ever over all evaluated
members) at the end and at a quarter of the budget. Per pair (CMA-ES vs DE, SNES vs DE):
one-sided Mann-Whitney U (``fishjax.verdicts.mann_whitney_u``) in both directions, on both.

Also the adapter's two bounds maps (``"clip"``, the default, and ``"reflect"``) for CMA-ES,
SNES and Sep-CMA-ES on 6-D sphere, Rosenbrock and a box-bound optimum (``edge6``), 8 seeds,
P 12, with DE beside them (pure JAX, about a minute).

Writes benchmarks/results/evosax_vs_de.json and .png.

    nice -n 10 python benchmarks/evosax_vs_de.py          # 6.5 min on 2 cores shared with other work (load 7)
    python benchmarks/evosax_vs_de.py --quick             # smoke run, a minute, writes to /tmp
"""
import fishjax as fj  # noqa: F401,I001  (before jax: exposes the CPU cores as host devices)

import datetime
import json
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import fishjax.search as fs
from fishjax import robots, verdicts
from fishjax.experiments.chapter6.speed_control import SIM, tracking_problem
from fishjax.experiments.common import pyplot, speed_problem
from fishjax.units import GPA

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "results", "evosax_vs_de.json")
FIG = os.path.join(HERE, "results", "evosax_vs_de.png")
SEED = 0

MODULUS = dict(segments=3, frequency_hz=0.9, amplitude_deg=30.0, duration_s=10.0, window_start_s=0.0, e_max_gpa=5.0,
               seeds=20, evaluations=100, population={"DE": 5, "CMA_ES": 5, "SNES": 5}, grid_points=201)
MFAC = dict(scenarios=[[100, 100]], reference="ch6", duration_s=60.0, dt_s=SIM["dt"], segments=SIM["segments"],
            weight_key="jax.random.split(jax.random.key(0))[0], the weights of 6.2's seed-0 run", seeds=20,
            evaluations=1500, population={"DE": 20, "CMA_ES": 10, "SNES": 10})
BOUNDS_STUDY = dict(population=12, seeds=8, generations=dict(sphere=80, rosenbrock=150, edge6=80),
                    key=f"jax.random.key({SEED + 1})", measure="best-ever fitness minus the optimum, per seed")
QUICK = dict(MODULUS=dict(seeds=3, evaluations=20, grid_points=11), MFAC=dict(seeds=2, evaluations=80, duration_s=10.0),
             BOUNDS_STUDY=dict(seeds=2, generations=dict(sphere=5, rosenbrock=5, edge6=5)))
ADAPTER = dict(bounds="clip", std_init=0.3, mean_init="random")  # EvosaxStrategy defaults
DE_PARAMS = dict(differential_weight=0.8, crossover_rate=0.7, bound_handling="random")


def searchers(pop, num_dims):
    return {"DE": fs.DE(pop["DE"], num_dims),
            "CMA_ES": fs.EvosaxStrategy("CMA_ES", pop["CMA_ES"], num_dims, **ADAPTER),
            "SNES": fs.EvosaxStrategy("SNES", pop["SNES"], num_dims, **ADAPTER)}


def compare(problem, cfg, maximise):
    """Run the three searchers at cfg's budget; per-seed best-ever curves and the tests."""
    out = {}
    for name, algo in searchers(cfg["population"], problem.num_dims).items():
        p = algo.population_size
        g = cfg["evaluations"] // p
        params = algo.default_params(DE_PARAMS["differential_weight"], DE_PARAMS["crossover_rate"]) if name == "DE" else None
        t = time.perf_counter()
        res = fs.run(algo, problem, jax.random.key(SEED), g, cfg["seeds"], params=params, progress=False)
        wall = time.perf_counter() - t
        best = res.best[:, :, 0].astype(float)  # [G, R] population best, problem sense
        best = np.where(np.isnan(best), -np.inf if maximise else np.inf, best)
        ever = (np.maximum if maximise else np.minimum).accumulate(best, axis=0)
        evals = (np.arange(g) + 1) * p
        quarter = int(np.searchsorted(evals, cfg["evaluations"] // 4))
        out[name] = dict(population=p, generations=g, evaluations=int(evals[-1]), wall_s=round(wall, 1),
                         final=ever[-1].tolist(), at_quarter=ever[quarter].tolist(),
                         quarter_evaluations=int(evals[quarter]), final_median=float(np.median(ever[-1])),
                         final_iqr=[float(q) for q in np.percentile(ever[-1], [25, 75])],
                         at_quarter_median=float(np.median(ever[quarter])),
                         curve_evaluations=evals.tolist(), curve_median=np.median(ever, axis=1).tolist(),
                         curve_q25=np.percentile(ever, 25, axis=1).tolist(),
                         curve_q75=np.percentile(ever, 75, axis=1).tolist())
        print(f"  {name}: P {p} x {g}, median final {out[name]['final_median']:.5g}, {wall:.0f} s", flush=True)
    better = "greater" if maximise else "less"
    worse = "less" if maximise else "greater"
    tests = {}
    for name in ("CMA_ES", "SNES"):
        for what in ("final", "at_quarter"):
            x, y = out[name][what], out["DE"][what]
            u, p_better = verdicts.mann_whitney_u(x, y, better)
            _, p_worse = verdicts.mann_whitney_u(x, y, worse)
            tests[f"{name}_vs_DE_{what}"] = dict(u=u, p_better_than_DE=p_better, p_worse_than_DE=p_worse,
                                                 median=float(np.median(x)), median_DE=float(np.median(y)))
    return out, tests


def edge6():
    """sum((x - c)^2) on [0, 1]^6 with c = (0.5, 1.0, 1.3, -0.2, 0.9, 0.1): the optimum on
    the bound in three coordinates (minimum sum of the squared overshoots, 0.13)."""
    c = jnp.asarray([0.5, 1.0, 1.3, -0.2, 0.9, 0.1], jnp.float32)
    return fs.Problem("edge6", 6, lambda x: jnp.sum((x - c) ** 2, axis=1)), float(jnp.sum((jnp.clip(c, 0, 1) - c) ** 2))


def bounds_study(cfg):
    """The adapter's two bounds maps, CMA-ES / SNES / Sep-CMA-ES, on sphere, Rosenbrock and
    edge6 (6-D, pure JAX): final best-ever minus the optimum per seed; DE beside them."""
    (edge, edge_min), out = edge6(), {}
    problems = [(fs.sphere(6), cfg["generations"]["sphere"], 0.0), (fs.rosenbrock(6), cfg["generations"]["rosenbrock"], 0.0),
                (edge, cfg["generations"]["edge6"], edge_min)]
    for prob, g, f_min in problems:
        row = {}
        runs = [(f"{n} {b}", fs.EvosaxStrategy(n, cfg["population"], 6, bounds=b)) for n in ("CMA_ES", "SNES", "Sep_CMA_ES")
                for b in ("clip", "reflect")] + [("DE", fs.DE(cfg["population"], 6))]
        for name, algo in runs:
            res = fs.run(algo, prob, jax.random.key(SEED + 1), g, cfg["seeds"], progress=False)
            gap = np.asarray(res.state.best_fitness, float) - f_min
            row[name] = dict(median=float(np.median(gap)), max=float(np.max(gap)), per_seed=gap.tolist())
        out[prob.name] = dict(generations=g, optimum=f_min, runs=row)
        print(f"  {prob.name}: " + ", ".join(f"{k} {v['median']:.2g}/{v['max']:.2g}" for k, v in row.items()), flush=True)
    return out


def modulus_problem(cfg):
    return speed_problem("modulus", lambda e: robots.servo_prototype(cfg["segments"], modulus=e), cfg["frequency_hz"],
                         cfg["amplitude_deg"], float(cfg["duration_s"]), float(cfg["window_start_s"]), 0.0,
                         cfg["e_max_gpa"] * GPA)


def mfac_problem(cfg):
    k_weights = jax.random.split(jax.random.key(0))[0]
    return tracking_problem("mfac-6.2", [tuple(s) for s in cfg["scenarios"]], k_weights, cfg["reference"],
                            float(cfg["duration_s"]), dt=float(cfg["dt_s"]), segments=int(cfg["segments"]))


def plot(res, path):
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    colours = {"DE": "tab:blue", "CMA_ES": "tab:red", "SNES": "tab:green"}
    for col, (key, label, scale) in enumerate([("modulus_3_2", "3.2 modulus: best speed (cm/s)", 100.0),
                                               ("mfac_6_2", "6.2 MFAC: best MAE (cm/s)", 1.0)]):
        runs = res[key]["runs"]
        ax = axes[0, col]
        for name, r in runs.items():
            e = np.asarray(r["curve_evaluations"])
            ax.plot(e, np.asarray(r["curve_median"]) * scale, color=colours[name], label=f"{name} (P {r['population']})")
            ax.fill_between(e, np.asarray(r["curve_q25"]) * scale, np.asarray(r["curve_q75"]) * scale,
                            color=colours[name], alpha=0.2)
        if key == "modulus_3_2":
            ax.axhline(res[key]["grid_optimum"]["speed_m_s"] * scale, color="k", ls=":", lw=1, label="grid optimum")
            ax.set_ylim(res[key]["grid_optimum"]["speed_m_s"] * scale * 0.9, res[key]["grid_optimum"]["speed_m_s"] * scale * 1.01)
        else:
            ax.set_yscale("log")
            ref = res[key].get("reference_6_2_full_de_median_cm_s")
            if ref:
                ax.axhline(ref, color="k", ls=":", lw=1, label="6.2 full DE median (7500 evals)")
        ax.set_xlabel("evaluations")
        ax.set_ylabel(label)
        ax.set_title(f"{label.split(':')[0]}: median and IQR of {res[key]['setup']['seeds']} seeds", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax = axes[1, col]
        names = list(runs)
        for i, name in enumerate(names):
            v = np.asarray(runs[name]["final"]) * scale
            ax.plot(np.full(v.shape, i) + np.linspace(-0.15, 0.15, len(v)), v, "o", color=colours[name], ms=4, alpha=0.7)
        ax.set_xticks(range(len(names)), names)
        ax.set_ylabel(label.replace("best", "final best"))
        if key == "mfac_6_2":
            ax.set_yscale("log")
        t = res[key]["tests"]
        ax.set_title("final, one-sided Mann-Whitney p (better / worse than DE):\n" + ", ".join(
            f"{n} {t[f'{n}_vs_DE_final']['p_better_than_DE']:.2g} / {t[f'{n}_vs_DE_final']['p_worse_than_DE']:.2g}"
            for n in ("CMA_ES", "SNES")), fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(quick=False):
    from importlib.metadata import version

    mod_cfg = dict(MODULUS, **(QUICK["MODULUS"] if quick else {}))
    mfac_cfg = dict(MFAC, **(QUICK["MFAC"] if quick else {}))
    t0 = time.perf_counter()
    res = {
        "benchmark": "evosax_vs_de",
        "timestamp": datetime.datetime.now(datetime.timezone.utc).isoformat(),
        "machine": {"jax": jax.__version__, "numpy": np.__version__, "evosax": version("evosax"),
                    "cpu_count": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
                    "load_average_1_5_15_at_start": list(os.getloadavg())},
        "setup": {"key": f"jax.random.key({SEED}), replicate r = seed r (the driver's fold_in(key, r))",
                  "adapter": dict(ADAPTER, note="EvosaxStrategy defaults: genome = clip(sample, 0, 1), the clipped "
                                  "genomes told to evosax; std_init in gene units; start mean uniform in [0, 1]; "
                                  "evosax's other CMA-ES / SNES params at their defaults"),
                  "de": dict(DE_PARAMS, note="fishjax.search.DE, DE/best/2/bin, as experiment 6.2"),
                  "measure": "per seed, the best value among all members evaluated so far (best-ever), at the end "
                             "and at the first generation reaching a quarter of the budget; equal evaluations per "
                             "searcher (generation 0 counts: P x G)",
                  "statistics": "fishjax.verdicts.mann_whitney_u(x=evosax strategy, y=DE), one-sided, each direction"},
    }
    print("3.2 modulus", flush=True)
    prob = modulus_problem(mod_cfg)
    grid = jnp.linspace(0.0, 1.0, mod_cfg["grid_points"])[:, None]
    speeds = np.asarray(prob.evaluate(grid)[0][:, 0], float)
    i = int(np.nanargmax(speeds))
    runs, tests = compare(prob, mod_cfg, maximise=True)
    res["modulus_3_2"] = dict(setup=mod_cfg, objective="mean speed (m/s) over the swim, maximised; E = gene x 5 GPa",
                              grid_optimum=dict(modulus_gpa=float(grid[i, 0]) * mod_cfg["e_max_gpa"],
                                                speed_m_s=float(speeds[i]), grid_points=mod_cfg["grid_points"]),
                              runs=runs, tests=tests)
    for r in runs.values():
        r["final_gap_to_grid_optimum_median_percent"] = float(
            np.median((speeds[i] - np.asarray(r["final"])) / speeds[i] * 100))
    print("6.2 MFAC", flush=True)
    runs, tests = compare(mfac_problem(mfac_cfg), mfac_cfg, maximise=False)
    res["mfac_6_2"] = dict(setup=mfac_cfg, objective="MAE (cm/s) tracking the chapter-6 reference, minimised",
                           runs=runs, tests=tests)
    summary = os.path.join(os.path.dirname(HERE), "docs", "results", "6.2", "summary.json")
    if os.path.exists(summary) and not quick:
        with open(summary) as fh:
            full = json.load(fh)
        res["mfac_6_2"]["reference_6_2_full_de_median_cm_s"] = float(np.median(full["fitness_cm_s"]))
        res["mfac_6_2"]["reference_note"] = ("docs/results/6.2: DE P 50 x 150 generations (7500 evaluations), "
                                             "20 runs, same problem and weight key")
    print("bounds maps (clip vs reflect)", flush=True)
    b_cfg = dict(BOUNDS_STUDY, **(QUICK["BOUNDS_STUDY"] if quick else {}))
    res["bounds_study"] = dict(setup=b_cfg, problems=bounds_study(b_cfg))
    res["wall_s"] = round(time.perf_counter() - t0, 1)
    res["machine"]["load_average_1_5_15_at_end"] = list(os.getloadavg())
    out, fig = (os.path.join("/tmp", os.path.basename(f)) for f in (OUT, FIG)) if quick else (OUT, FIG)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    with open(out, "w") as fh:
        json.dump(res, fh, indent=1)
    plot(res, fig)
    print(f"wrote {out} and {fig} ({res['wall_s']} s)")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
