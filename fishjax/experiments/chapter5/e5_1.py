"""Experiment 5.1: NSGA-II on the small electromagnetic fish, speed vs electrical power
(Table 5.1, Figs 5.6 and 5.7a). Shared chapter-5 pieces live here and are imported by
``e5_2`` (clusters, variances) and ``e5_3`` (Table 5.2 designs, sweeps).

Genome (Table 5.1, ``TABLE_5_1``): frequency, PWR, fin length, fin height, spring
coefficient. Objectives: maximise mean speed over the last 5 s of a 10 s swim; minimise
mean electrical power P_max x PWR (eq. 5.3). Constraint: length - 3 height >= 0 (eq. 5.2),
passed to the search as ``(3 height - length) / 1 cm <= 0``.
"""
from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ... import robots
from ...control.signals import PWRSquareWave
from ...design import evaluate_designs
from ...genes import GeneSpace
from ...physics import ElectromagneticActuator
from ...search import NSGA2, Problem, run
from ...search.nsga2 import rank_and_crowd
from ...search.operators import lex_order, sanitize, violation
from ...units import CM
from .. import draw, figures, note_source, register
from ..common import checkpoint, pyplot

# Table 5.1 in SI units. The spring gene is log-scaled: the range spans 3.3 decades, the
# joint's natural frequency goes as sqrt(spring), and on a linear scale 99 % of the gene
# would give fins that are rigid at <= 5 Hz, leaving the flexible regime (where the
# dissertation's optimum lies, 48-100 uN m/rad) a 0.05 % sliver at the lower bound.
TABLE_5_1 = GeneSpace.create({
    "frequency": (0.1, 5.0),  # Hz
    "pwr": (0.1, 1.0),  # -
    "length": (1.0 * CM, 4.0 * CM),  # m
    "height": (0.3 * CM, 1.3 * CM),  # m
    "spring": (5e-5, 1e-1, {"scale": "log"}),  # N m/rad
})
P_MAX = ElectromagneticActuator().max_power  # W (eq. 5.3; docs/chapter5.md)
GEN_UNITS = dict(frequency="Hz", pwr="-", length="cm", height="cm", spring="N m/rad")

NSGA_FULL = dict(runs=25, population=64, generations=100, duration=10.0, window_start=5.0, dt=1e-3,
                 record_dt=0.05, segments=3, chunk=None, checkpoint_every=5)
NSGA_QUICK = dict(NSGA_FULL, runs=2, population=8, generations=3, duration=3.0, window_start=1.5, dt=1e-3,
                  record_dt=2e-3, chunk=16)


def design(params, segments=3):
    """Decoded Table 5.1 genes -> (electromagnetic fish, PWR square wave), a batch."""
    fish = robots.electromagnetic_fish(params["length"], params["height"], params["spring"], segments,
                                       min_aspect=0)  # length >= 3 height is the search's constraint
    return fish, PWRSquareWave(params["frequency"], params["pwr"])


def swim(genomes, cfg):
    """Metrics (with ``record``) of the designs ``genomes [N, 5]`` under the settings of ``cfg``."""
    return evaluate_designs(TABLE_5_1, lambda p: design(p, int(cfg["segments"])), genomes,
                            duration=float(cfg["duration"]), window_start=float(cfg["window_start"]),
                            max_dt=float(cfg["dt"]), record_dt=float(cfg["record_dt"]), pad_to=cfg.get("chunk"))


def chapter5_problem(cfg) -> Problem:
    """Table 5.1 problem: objectives (speed m/s, maximised; power W, minimised), one constraint."""

    def host(x):
        x = np.asarray(x, np.float32)
        m = swim(x.reshape(-1, x.shape[-1]), cfg)
        v = np.where(np.asarray(m["feasible"], bool), np.asarray(m["speed"], np.float32), np.nan)
        return v.astype(np.float32).reshape(x.shape[:-1])

    def fn(x):  # [P, 5] genes in [0, 1]
        p = TABLE_5_1.decode(x)
        speed = jax.pure_callback(host, jax.ShapeDtypeStruct(x.shape[:-1], jnp.float32), x,
                                  vmap_method="expand_dims")
        power = P_MAX * p["pwr"]
        g = (3.0 * p["height"] - p["length"]) / CM
        return jnp.stack([speed, power], -1), g[..., None]

    return Problem("em_fish_speed_power", TABLE_5_1.size, fn, num_objectives=2, num_constraints=1,
                   maximize=(True, False), space=TABLE_5_1)


def run_nsga(cfg, out_dir: Path, key):
    """The 5.1 NSGA-II runs (ch. 5.1.7 settings). Returns a dict of arrays (see ``data.npz``)."""
    runs, pop, gens = int(cfg["runs"]), int(cfg["population"]), int(cfg["generations"])
    algo = NSGA2(pop, TABLE_5_1.size, 2)
    res = run(algo, chapter5_problem(cfg), key, gens, runs, params=algo.chapter5_params(), history="all",
              **checkpoint(cfg, out_dir, "nsga2"))
    st = res.state
    return dict(
        genes=np.asarray(res.history_genomes),  # [G, R, P, 5] every evaluated genome
        objectives=np.asarray(res.history_objectives),  # [G, R, P, 2] (speed m/s, power W)
        constraints=np.asarray(res.history_constraints),  # [G, R, P, 1]
        final_genes=np.asarray(st.population),  # [R, P, 5]
        final_objectives=np.asarray(st.fitness) * np.array([-1.0, 1.0], np.float32),  # problem sense
        final_cv=np.asarray(st.cv), final_rank=np.asarray(st.rank),
    )


def load_or_run(cfg, out_dir: Path, key, quick: bool):
    """5.1's arrays for 5.2 / 5.3: ``cfg['source']`` if given, else a sibling ``5.1`` (or, for a
    quick run, ``5.1-quick``) directory holding a 5.1 ``data.npz``; a full run accepts only a
    full 5.1. Otherwise run 5.1's NSGA-II here (with 5.1's settings of this mode).
    Returns (data dict, description of the source)."""
    cands = [Path(cfg["source"])] if cfg.get("source") else [out_dir.parent / "5.1", out_dir.parent / "5.1-quick"]
    for d in cands:
        try:
            s = json.loads((d / "summary.json").read_text())
            if s.get("id") == "5.1" and (quick or s.get("mode") == "full"):
                with np.load(d / "data.npz") as z:
                    data = {k: z[k] for k in z.files}
                note_source("5.1", d)
                return data, f"{d.name} ({s.get('mode')})"
        except (OSError, ValueError, KeyError):
            continue
    sub = dict(NSGA_QUICK if quick else NSGA_FULL, progress=cfg.get("progress", True), resume=cfg.get("resume", False))
    return run_nsga(sub, out_dir, key), f"own NSGA-II ({'quick' if quick else 'full'} 5.1 settings)"


def replicate_fronts(data):
    """Per replicate, the feasible first-front members of the final population:
    (genes [K, 5], speed m/s [K], power W [K], replicate index [K])."""
    ok = (data["final_rank"] == 0) & (data["final_cv"] <= 0) & np.isfinite(data["final_objectives"][..., 0])
    r_idx = np.broadcast_to(np.arange(ok.shape[0])[:, None], ok.shape)
    f = data["final_objectives"][ok]
    return data["final_genes"][ok], f[:, 0], f[:, 1], r_idx[ok]


def clusters(speed, power, energy_power=0.060, local_tol=0.15):
    """Label pooled per-replicate Pareto points: 'local' when slower by more than ``local_tol``
    than the pooled front's best speed at no more power, else 'energy' below ``energy_power``
    (W; the dissertation's 60 mW) and 'speed' above. Returns an array of labels."""
    speed, power = np.asarray(speed, float), np.asarray(power, float)
    best_below = np.array([np.max(speed[power <= p + 1e-12]) for p in power]) if len(speed) else np.zeros(0)
    local = speed < (1.0 - local_tol) * best_below
    return np.where(local, "local", np.where(power < energy_power, "energy", "speed"))


_rank_and_crowd = jax.jit(rank_and_crowd, static_argnums=2)


def populations(data, replicate, generations):
    """Rebuild NSGA-II's population (genes, objectives) after each of ``generations`` for one
    replicate from the evaluated offspring, by the same survival as ``NSGA2.tell``."""
    genes, obj, con = data["genes"][:, replicate], data["objectives"][:, replicate], data["constraints"][:, replicate]
    p = genes.shape[1]
    sign = np.array([-1.0, 1.0], np.float32)  # speed maximised, power minimised
    pop_x, pop_f, pop_cv, out = None, None, None, {}
    for g in range(max(generations) + 1):
        x, f, cv = genes[g], np.asarray(sanitize(obj[g] * sign)), np.asarray(violation(con[g], p))
        if g > 0:
            x, f, cv = np.concatenate([pop_x, x]), np.concatenate([pop_f, f]), np.concatenate([pop_cv, cv])
        rank, crowd = _rank_and_crowd(jnp.asarray(f), jnp.asarray(cv), p)
        keep = np.asarray(lex_order(rank, -crowd))[:p]
        pop_x, pop_f, pop_cv = x[keep], f[keep], cv[keep]
        if g in generations:
            out[g] = (pop_x, pop_f * sign, pop_cv)
    return out


@register("5.1", "NSGA-II, speed vs electrical power, electromagnetic fish (Figs 5.6, 5.7)",
          full=NSGA_FULL, quick=NSGA_QUICK, model=("fin", "electromagnetic_fish"), cost_rank=60)
def nsga_em_fish(cfg, out_dir: Path, key):
    """Table 5.1 genes, eq. 5.2 constraint, objectives speed and P_max x PWR; NSGA-II
    (crossover 0.9, mutation 0.2 per variable, SBX and polynomial-mutation indices 20)."""
    data = run_nsga(cfg, out_dir, key)
    files = draw("5.1", dict(gene_names=np.array(TABLE_5_1.names), **data), cfg, out_dir)
    gf, sp, pw, rep = replicate_fronts(data)
    lab = clusters(sp, pw)

    top = float(np.max(sp)) * 100 if len(sp) else float("nan")
    low_power = float(np.min(pw)) * 1e3 if len(pw) else float("nan")
    feasible_fraction = float(np.mean(data["final_cv"] <= 0))
    return dict(fastest_speed_cm_s=top, lowest_power_mw=low_power, feasible_fraction=feasible_fraction,
                pareto_points=int(len(sp)), cluster_counts={k: int(np.sum(lab == k)) for k in
                                                                       ("energy", "speed", "local")},
                p_max_w=P_MAX, genes={g.name: [g.lower, g.upper, g.scale] for g in TABLE_5_1.genes},
                files=["summary.json", *files])


@figures("5.1")
def nsga_em_figures(data, cfg, out_dir: Path):
    """fig5_6_history.png (replicate 0's population through the run, rebuilt from its
    offspring) and fig5_7_all_runs.png (every feasible individual, the clusters)."""
    G, R = data["genes"].shape[:2]
    _, sp, pw, _ = replicate_fronts(data)
    lab = clusters(sp, pw)
    plt = pyplot()
    # Fig 5.6: one replicate's population through the run
    gens = sorted({int(round(f * (G - 1))) for f in (0.0, 0.02, 0.05, 0.1, 0.5, 1.0)})
    pops = populations(data, 0, gens)
    fig, axes = plt.subplots(2, 3, figsize=(11, 6.5), sharex=True, sharey=True)
    for ax, g in zip(axes.ravel(), gens):
        _, f, cv = pops[g]
        ok = cv <= 0
        ax.plot(f[ok, 1] * 1e3, f[ok, 0] * 100, "o", ms=3, alpha=0.7)
        ax.plot(f[~ok, 1] * 1e3, f[~ok, 0] * 100, "x", ms=3, color="0.6", label="infeasible")
        ax.set_title(f"generation {g}")
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(gens):]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("mean power (mW)")
    for ax in axes[:, 0]:
        ax.set_ylabel("speed (cm/s)")
    fig.suptitle("Fig 5.6: population of replicate 0 (feasible o, infeasible x)")
    fig.tight_layout()
    fig.savefig(out_dir / "fig5_6_history.png", dpi=110)
    plt.close(fig)

    # Fig 5.7a: every feasible evaluated individual of every run, per-replicate fronts in colour
    obj, con = data["objectives"].reshape(-1, 2), data["constraints"].reshape(-1)
    feas = (con <= 0) & np.isfinite(obj[:, 0])
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.plot(obj[feas, 1] * 1e3, obj[feas, 0] * 100, ".", ms=2, color="0.8", label="dominated / evaluated")
    for name, color in (("energy", "tab:green"), ("speed", "tab:red"), ("local", "tab:blue")):
        s = lab == name
        ax.plot(pw[s] * 1e3, sp[s] * 100, "o", ms=4, color=color, label=f"{name} cluster ({s.sum()})")
    ax.set_xlabel("mean power (mW)"), ax.set_ylabel("speed (cm/s)")
    ax.set_title(f"Fig 5.7a: all {R} runs, feasible individuals")
    ax.legend(fontsize=7), ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_dir / "fig5_7_all_runs.png", dpi=110)
    plt.close(fig)
    return ["fig5_6_history.png", "fig5_7_all_runs.png"]
