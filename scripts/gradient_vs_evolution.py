"""Gradient ascent (optax Adam through ``fishjax.gradients``) vs evolution (the project's
hill climber and GA) on the same budget of simulated fish-seconds.

Problems (chapter 3, servo prototype, 3 segments, fitness = mean speed over the whole swim,
window_start 0, as experiment 3.2):

- ``modulus`` (default; experiment 3.2): one gene g in [0, 1], Young's modulus E = 5 GPa x g,
  sinusoid 30 degrees at 0.9 Hz. Smooth and unimodal (optimum ~1.1 GPa in 2-3 s swims).
- ``sinusoid``: two genes, amplitude = 180 deg x g0 and frequency = 0.1 + 2.9 Hz x g1, fin
  at 1.9 GPa. Above 55 degrees the servo clips the command and above 1 rev/s it is
  rate-limited: a kinked, nearly flat plateau (the saturating servo).

Every method gets ``evaluations`` swims of ``duration`` s per run (Adam: one swim plus its
gradient per step; hill climber: one swim per step; GA: ``ga_pop`` swims per generation).
The curve is the best speed found so far against simulated fish-seconds, median (and
quartiles) over ``runs`` runs; Adam's runs are ``runs`` starts in one vmapped call, on the JAX
path (the C kernel is not differentiable), evolution runs on the default backend (the C
kernel on CPU). A dense sweep gives the optimum for reference. Writes
``<out>/<problem>.json`` and ``<out>/<problem>.png``.

    python scripts/gradient_vs_evolution.py                      # modulus, small default
    python scripts/gradient_vs_evolution.py --problem sinusoid
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import fishjax as fj  # before jax: one device per core

# isort: split
import jax
import jax.numpy as jnp
import numpy as np
import optax

from fishjax import gradients as G
from fishjax.control.signals import Sinusoid
from fishjax.experiments.common import pyplot
from fishjax.genes import GeneSpace
from fishjax.search import GA, HillClimber, run

GPA = 1e9
E_MAX = 5.0 * GPA  # Pa, experiment 3.2's range
A_MAX = np.pi  # rad (180 degrees)
F_LO, F_SPAN = 0.1, 2.9  # Hz


def physical(problem, genes):
    """genes [..., D] in [0, 1] -> dict of physical values (Pa, rad, Hz)."""
    if problem == "modulus":
        return dict(modulus=E_MAX * genes[..., 0])
    return dict(amplitude=A_MAX * genes[..., 0], frequency=F_LO + F_SPAN * genes[..., 1])


def evolution_problem(problem, duration):
    if problem == "modulus":
        space = GeneSpace.create({"modulus": (0.0, E_MAX)})
        ctrl = Sinusoid(amplitude=float(np.deg2rad(30.0)), frequency=0.9)
        design = lambda p: (fj.robots.servo_prototype(3, modulus=p["modulus"]), ctrl)
    else:
        space = GeneSpace.create({"amplitude": (0.0, A_MAX), "frequency": (F_LO, F_LO + F_SPAN)})
        design = lambda p: (fj.robots.servo_prototype(3), Sinusoid(amplitude=p["amplitude"], frequency=p["frequency"]))
    return fj.fish_problem(design, space, "speed", duration=duration, window_start=0.0, name=problem)


def sweep(problem, duration, n):
    """Dense grid of speeds (m/s): the reference optimum."""
    if problem == "modulus":
        g = np.linspace(0.0, 1.0, n)[:, None]
    else:
        a, f = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
        g = np.stack([a.ravel(), f.ravel()], -1)
    p = physical(problem, g)
    if problem == "modulus":
        fish, ctrl = fj.robots.servo_prototype(3, modulus=jnp.asarray(p["modulus"])), Sinusoid(float(np.deg2rad(30)), 0.9)
    else:
        fish, ctrl = fj.robots.servo_prototype(3), Sinusoid(jnp.asarray(p["amplitude"]), jnp.asarray(p["frequency"]))
    m = fj.evaluate(fish, ctrl, duration, window_start=0.0)
    v = np.where(np.asarray(m["feasible"]), np.asarray(m["speed"]), np.nan)
    i = int(np.nanargmax(v))
    return dict(best_speed=float(v[i]), best_genes=g[i].tolist(), grid_genes=g.tolist(), grid_speed=v.tolist())


def adam(problem, duration, runs, evaluations, lr, rng):
    f = G.metric_fn("speed", duration=duration, window_start=0.0, has_aux=True)
    build = G.prototype_sinusoid(3)
    fn = lambda th: f(*build(physical(problem, th["genes"])))  # one start: genes (D,)
    dims = 1 if problem == "modulus" else 2
    starts = {"genes": jnp.asarray(rng.uniform(0.0, 1.0, (runs, dims)), jnp.float32)}
    t0 = time.time()
    first = G.ascend(fn, starts, steps=1, optimizer=optax.adam(lr), lower=0.01, upper=1.0)
    jax.block_until_ready(first)
    t1 = time.time()
    out = G.ascend(fn, starts, steps=evaluations, optimizer=optax.adam(lr), lower=0.01, upper=1.0)
    jax.block_until_ready(out)
    t2 = time.time()
    values = np.asarray(out["value"], float)  # [evaluations, runs], NaN where infeasible
    return dict(values=values.T, wall_first_call_s=t1 - t0, wall_s=t2 - t1,
                infeasible=int((~np.asarray(out["feasible"])).sum()),
                final_genes=np.asarray(out["best_theta"]["genes"]).tolist())


def evolve(problem, duration, algo, generations, runs, seed, params=None):
    prob = evolution_problem(problem, duration)
    t0 = time.time()
    res = run(algo, prob, jax.random.PRNGKey(seed), generations, runs, params=params, history="all", progress=False)
    wall = time.time() - t0
    v = np.asarray(res.history_objectives[..., 0], float)  # [G, R, P] speed, NaN infeasible
    v = np.moveaxis(v, 1, 0).reshape(runs, -1)  # evaluations in order
    return dict(values=v, wall_s=wall, infeasible=int(np.isnan(v).sum()))


def best_so_far(values):
    v = np.where(np.isnan(values), -np.inf, values)
    return np.maximum.accumulate(v, axis=1)


def summary(values, duration, reference):
    b = best_so_far(values)
    q = np.percentile(b, [25, 50, 75], axis=0)
    fish_s = duration * np.arange(1, b.shape[1] + 1)
    hit = b >= 0.99 * reference  # within 1 % of the sweep optimum
    first = [float(fish_s[np.argmax(h)]) if h.any() else None for h in hit]
    return dict(fish_seconds=fish_s.tolist(), median_best_cm_s=(100 * q[1]).tolist(),
                q25_best_cm_s=(100 * q[0]).tolist(), q75_best_cm_s=(100 * q[2]).tolist(),
                final_best_cm_s=(100 * b[:, -1]).tolist(), fish_seconds_to_99pct=first,
                runs_reaching_99pct=int(sum(h.any() for h in hit)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", choices=("modulus", "sinusoid"), default="modulus")
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--evaluations", type=int, default=20, help="swims per run (each method)")
    ap.add_argument("--duration", type=float, default=2.0, help="s per swim")
    ap.add_argument("--lr", type=float, default=0.05, help="Adam step size, gene units")
    ap.add_argument("--ga-pop", type=int, default=4)
    ap.add_argument("--sweep", type=int, default=41)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/gradients")
    a = ap.parse_args(argv)
    if a.evaluations % a.ga_pop:
        ap.error(f"--evaluations ({a.evaluations}) must be a multiple of --ga-pop ({a.ga_pop})")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(a.seed)
    dims = 1 if a.problem == "modulus" else 2

    ref = sweep(a.problem, a.duration, a.sweep if dims == 1 else max(11, a.sweep // 2))
    print(f"sweep optimum {100 * ref['best_speed']:.3f} cm/s at genes {np.round(ref['best_genes'], 3)}")
    methods = {}
    r = adam(a.problem, a.duration, a.runs, a.evaluations, a.lr, rng)
    methods["adam"] = r
    print(f"adam: first call {r['wall_first_call_s']:.1f} s (compile), {a.evaluations} steps {r['wall_s']:.1f} s")
    methods["hill_climber"] = evolve(a.problem, a.duration, HillClimber(1, dims), a.evaluations, a.runs, a.seed + 1)
    ga = GA(a.ga_pop, dims, radius=1, tournament_size=2)
    methods["ga"] = evolve(a.problem, a.duration, ga, a.evaluations // a.ga_pop, a.runs, a.seed + 2)
    report = dict(problem=a.problem, duration_s=a.duration, runs=a.runs, evaluations_per_run=a.evaluations,
                  fish_seconds_per_run=a.evaluations * a.duration, adam_lr=a.lr, ga_population=a.ga_pop,
                  sweep_optimum_cm_s=100 * ref["best_speed"], sweep_optimum_genes=ref["best_genes"],
                  note=("Adam: one swim + its reverse-mode gradient per evaluation on the JAX path; "
                        "evolution: one swim per evaluation on the default backend; wall times are "
                        "not comparable per fish-second (different executions), fish-seconds are."),
                  methods={})
    for name, m in methods.items():
        s = summary(m["values"], a.duration, ref["best_speed"])
        s.update(wall_s=m["wall_s"], infeasible_evaluations=m["infeasible"])
        if "wall_first_call_s" in m:
            s.update(wall_first_call_s=m["wall_first_call_s"], final_genes=m["final_genes"])
        report["methods"][name] = s
        print(f"{name:13s} median best {s['median_best_cm_s'][-1]:.3f} cm/s after {s['fish_seconds'][-1]:g} "
              f"fish-s; {s['runs_reaching_99pct']}/{a.runs} runs within 1 % of the optimum; wall {m['wall_s']:.1f} s")
    (out / f"{a.problem}.json").write_text(json.dumps(report, indent=1))

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, s in report["methods"].items():
        x = s["fish_seconds"]
        ax.plot(x, s["median_best_cm_s"], label=name)
        ax.fill_between(x, s["q25_best_cm_s"], s["q75_best_cm_s"], alpha=0.2)
    ax.axhline(report["sweep_optimum_cm_s"], color="k", ls=":", label="sweep optimum")
    ax.set_xlabel("simulated fish-seconds per run")
    ax.set_ylabel("best speed so far (cm/s)")
    ax.set_title(f"{a.problem}: median (quartiles) of {a.runs} runs, {a.duration:g} s swims")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / f"{a.problem}.png", dpi=120)
    print(f"wrote {out / (a.problem + '.json')} and .png")


if __name__ == "__main__":
    main()
