"""Gradient self-model vs the EEA's estimation phase, same data, same simulation budget.

The softened chapter-7 fin (8.0 x 2.6 cm, 1.5 GPa) swims ``E`` random gaits on the C kernel
(the recorded experiments, ``modes.selfmodel.FIN``). Two estimators of its fin:

- gradient: Adam on the observation error through the pure-JAX swim
  (``selfmodel.gradient_fit``), ``starts`` random starts x ``steps``;
- EEA estimation: the model GA of ``fishjax.search.EEA`` (tournament 2, crossover 0.75) on
  the same experiments, for as many generations as the gradient's budget buys (a gradient
  step counted as 3 forward swims).

Each is scored on ``E`` held-out gaits (mean observation error). Writes
``results/gradient_self_model/summary.json``. ``python scripts/gradient_self_model.py``
(~5 min idle; defaults small).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import fishjax  # noqa: F401  (before jax)

# isort: split
import jax
import jax.numpy as jnp
import numpy as np

from fishjax.modes import selfmodel as sm
from fishjax.search.eea import observation_error
from fishjax.units import CM, GPA


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--experiments", type=int, default=4)
    ap.add_argument("--starts", type=int, default=6)
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--population", type=int, default=10)
    ap.add_argument("--out", default="results/gradient_self_model")
    args = ap.parse_args(argv)
    E = args.experiments
    target = sm.FinModel(8.0 * CM, 2.6 * CM, 1.5 * GPA)
    tg = sm.FIN.encode_model(target)
    rng = np.random.default_rng(0)
    acts, held = (jnp.asarray(rng.random((E, 2)), jnp.float32) for _ in range(2))
    sim = lambda g, a: sm.FIN.simulate(np.asarray(g), np.asarray(a), np.zeros((len(a), 0)), np.zeros(len(a)),
                                       duration=6.0, dt=2e-3, n_samples=6)
    observed, observed_held = sim(np.repeat(tg[None], E, 0), acts), sim(np.repeat(tg[None], E, 0), held)
    held_error = lambda g: float(jnp.mean(observation_error(sim(np.repeat(np.asarray(g)[None], E, 0), held),
                                                            observed_held, sm.OBSERVATION_SCALE)))

    t0 = time.perf_counter()
    fit = sm.gradient_fit(acts, observed, starts=args.starts, steps=args.steps, learning_rate=0.1)
    t_grad = time.perf_counter() - t0
    budget = 3 * fit["fish_seconds"]  # forward-swim equivalents
    generations = max(1, int(round(budget / (args.population * E * 6.0))))

    ee = sm.fin_eea(model_population=args.population, model_generations=generations, max_experiments=E)
    st = ee.init(jax.random.key(1), target)
    st = st.replace(round=jnp.asarray(E, jnp.int32), actions=acts, observed=jnp.asarray(observed))
    t0 = time.perf_counter()
    st = ee.estimate(jax.random.key(2), st)
    t_eea = time.perf_counter() - t0
    eea_best = np.asarray(st.models.population[int(jnp.argmin(st.models.fitness))])

    rows = {}
    for name, genes, secs, wall in (("gradient (Adam)", fit["best"], budget, t_grad),
                                    ("EEA estimation (GA)", eea_best, generations * args.population * E * 6.0, t_eea)):
        fin = sm.FIN.decode_model(jnp.asarray(genes)).row()
        rows[name] = dict(fin_cm_cm_gpa=[fin[0] / CM, fin[1] / CM, fin[2] / GPA],
                          relative_error=(np.abs(fin - target.row()) / target.row()).tolist(),
                          held_out_error=held_error(genes), simulated_fish_seconds=secs, wall_s=wall)
        print(f"{name:22s} fin {fin[0] / CM:.2f} x {fin[1] / CM:.2f} cm, {fin[2] / GPA:.2f} GPa; held-out error "
              f"{rows[name]['held_out_error']:.4f}; {secs:.0f} fish-s; {wall:.0f} s wall")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = dict(target_cm_cm_gpa=[8.0, 2.6, 1.5], experiments=E, starts=args.starts, steps=args.steps,
                   eea_population=args.population, eea_generations=generations, results=rows,
                   gradient_loss_per_step=fit["loss"].tolist())
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    print(f"wrote {out / 'summary.json'}")


if __name__ == "__main__":
    main()
