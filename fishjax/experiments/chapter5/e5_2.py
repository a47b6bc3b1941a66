"""Experiment 5.2: the Pareto-optimal clusters of 5.1 and where their variance lives
(Figs 5.7b-d, 5.8, 5.9; Brown-Forsythe test).

Reads 5.1's ``data.npz`` from ``cfg['source']`` or a sibling ``5.1`` / ``5.1-quick``
directory (a full run accepts only a full 5.1), else runs 5.1's NSGA-II itself
(``e5_1.load_or_run``). Pareto-optimal = feasible first front of each replicate's final
population, pooled. Clusters by ``e5_1.clusters``. Variances are compared on the genes
normalised to [0, 1] (the spring gene on its log scale, as evolved).
"""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from scipy import stats

from .. import draw, figures, register
from ..common import pyplot
from .e5_1 import TABLE_5_1, clusters, load_or_run, replicate_fronts

CLUSTER_FULL = dict(source=None, alpha=0.05, quick=False)  # Bonferroni: 0.05 / 10 pairs = 0.005
CLUSTER_QUICK = dict(CLUSTER_FULL, quick=True)
CONTROL, MORPHOLOGY = ("frequency", "pwr"), ("length", "height", "spring")


def brown_forsythe(genes01, names, alpha):
    """Pairwise Brown-Forsythe (Levene, median-centred) tests on the normalised genes with a
    Bonferroni-corrected level alpha / pairs. Returns a list of dicts."""
    pairs = list(itertools.combinations(range(len(names)), 2))
    level = alpha / len(pairs)
    out = []
    for i, j in pairs:
        a, b = genes01[:, i], genes01[:, j]
        p = float(stats.levene(a, b, center="median").pvalue) if len(a) > 1 else float("nan")
        out.append(dict(a=names[i], b=names[j], var_a=float(np.var(a)), var_b=float(np.var(b)), p=p,
                        significant=bool(p < level), level=level))
    return out


@register("5.2", "Pareto clusters, morphology converges, control carries the variance (Figs 5.7-5.9)",
          full=CLUSTER_FULL, quick=CLUSTER_QUICK, requires=("5.1",), model=("fin", "electromagnetic_fish"), cost_rank=0)
def clusters_and_variance(cfg, out_dir: Path, key):
    data, source = load_or_run(cfg, out_dir, key, bool(cfg["quick"]))
    genes01, speed, power, rep = replicate_fronts(data)
    lab = clusters(speed, power)
    phys = TABLE_5_1.decode(genes01)
    phys = {k: np.asarray(v) for k, v in phys.items()}
    names = TABLE_5_1.names
    files = draw("5.2", dict(genes01=genes01, speed=speed, power=power, replicate=rep, cluster=lab,
                             gene_names=np.array(names), **{f"pareto_{k}": v for k, v in phys.items()}), cfg, out_dir)

    def med(name, sel):
        return float(np.median(phys[name][sel])) if np.any(sel) else float("nan")

    table = {c: dict(n=int(np.sum(lab == c)), **{f"median_{k}": med(k, lab == c) for k in names},
                     median_speed_cm_s=float(np.median(speed[lab == c]) * 100) if np.any(lab == c) else float("nan"),
                     median_power_mw=float(np.median(power[lab == c]) * 1e3) if np.any(lab == c) else float("nan"))
             for c in ("energy", "speed", "local")}
    tests = brown_forsythe(genes01, names, float(cfg["alpha"]))
    not_local = lab != "local"
    active_ms = 1e3 * phys["pwr"] / (2.0 * phys["frequency"])  # one pulse, ms
    act_med = float(np.median(active_ms[not_local])) if np.any(not_local) else float("nan")
    act_sd = float(np.std(active_ms[not_local])) if np.any(not_local) else float("nan")

    return dict(source=source, median_length_cm=med("length", not_local) * 100,
                median_height_cm=med("height", not_local) * 100, median_spring_un_m=med("spring", not_local) * 1e6,
                clusters=table, brown_forsythe=tests, activation_ms=dict(median=act_med,
                sd=act_sd), files=["summary.json", *files])


@figures("5.2")
def cluster_figures(data, cfg, out_dir: Path):
    """fig5_7_clusters.png, fig5_8_genes.png (the scaled genes) and fig5_9_control.png
    (PWR and frequency by cluster)."""
    genes01, speed, power, lab = data["genes01"], data["speed"], data["power"], data["cluster"]
    names = [str(n) for n in data["gene_names"]]
    phys = {n: data[f"pareto_{n}"] for n in names}
    plt = pyplot()
    # Fig 5.7b-d: each cluster on its own axes
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.6))
    for ax, (c, color) in zip(axes, (("energy", "tab:green"), ("speed", "tab:red"), ("local", "tab:blue"))):
        s = lab == c
        ax.plot(power[s] * 1e3, speed[s] * 100, "o", ms=4, color=color)
        ax.set_title(f"{c} cluster ({s.sum()})"), ax.set_xlabel("mean power (mW)"), ax.grid(alpha=0.3)
    axes[0].set_ylabel("speed (cm/s)")
    fig.suptitle("Fig 5.7b-d: Pareto-optimal individuals by cluster")
    fig.tight_layout()
    fig.savefig(out_dir / "fig5_7_clusters.png", dpi=110)
    plt.close(fig)
    # Fig 5.8: normalised genes of all Pareto-optimal individuals
    fig, axes = plt.subplots(2, len(names), figsize=(12, 5), sharey="row")
    for i, n in enumerate(names):
        axes[0, i].boxplot(genes01[:, i], widths=0.6)
        axes[0, i].set_title(n + (" (log)" if TABLE_5_1.genes[i].scale == "log" else ""))
        axes[0, i].set_ylim(-0.05, 1.05)
        axes[1, i].hist(genes01[:, i], bins=20, range=(0, 1), density=True)
        axes[1, i].set_xlabel("scaled value")
    fig.suptitle(f"Fig 5.8: genes of {len(genes01)} Pareto-optimal individuals, scaled to [0, 1]")
    fig.tight_layout()
    fig.savefig(out_dir / "fig5_8_genes.png", dpi=110)
    plt.close(fig)
    # Fig 5.9: PWR and frequency by cluster
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.6))
    order = [c for c in ("energy", "speed", "local") if np.any(lab == c)]
    for ax, n in zip(axes, ("pwr", "frequency")):
        if order:
            ax.boxplot([phys[n][lab == c] for c in order], tick_labels=order)
        ax.set_ylabel("PWR (-)" if n == "pwr" else "frequency (Hz)"), ax.grid(alpha=0.3)
    fig.suptitle("Fig 5.9: control parameters by cluster")
    fig.tight_layout()
    fig.savefig(out_dir / "fig5_9_control.png", dpi=110)
    plt.close(fig)
    return ["fig5_7_clusters.png", "fig5_8_genes.png", "fig5_9_control.png"]
