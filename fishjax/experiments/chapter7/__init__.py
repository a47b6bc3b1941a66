"""Shared pieces of the chapter-7 experiments (mode discovery, dissertation sections 7.1-7.3).

Robot: ``robots.chapter7_fish`` (the chapter-6 body, C_D fitted to section 7.1's 22 cm/s,
3-segment fin, RK4 at 2 ms); controller: chapter-7 MFAC (``decode_ch7``, Table 7.1) driving
the NCO at 20 deg; scenarios: ``modes.CHAPTER7`` (Table 7.3). MAE in % = 100 x MAE / 20 cm/s.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import modes
from ...units import CM, GPA
from ..common import identity

#: Boundary-selection steps (section 7.3.1): 1 mm for length and depth, 0.5 MPa for the modulus.
BOUNDARY_STEPS = {"length": 1e-3, "depth": 1e-3, "modulus": 0.5e6}
#: Table 7.2 (cm, cm, GPa).
TABLE_7_2 = {"base": (8.0, 2.6, 3.0), "length_min": (6.0, 2.0, 3.0), "length_max": (8.4, 2.6, 3.0),
             "depth_min": (8.0, 1.0, 3.0), "depth_max": (8.0, 2.7, 3.0), "modulus_min": (8.0, 2.6, 2.5)}
#: Table 7.4 MAE (%): (boundary, volume).
TABLE_7_4 = {"base": (2.76, 2.60), "length_min": (9.30, 7.63), "length_max": (2.74, 2.73),
             "depth_min": (6.23, 4.87), "depth_max": (3.12, 2.92), "modulus_min": (2.98, 2.93),
             "rand_boundary": (4.70, 4.54), "rand_volume": (3.19, 3.14)}
#: Fig. 7.9 damage: base fin -> 6.4 x 2.1 cm, 2.1 GPa at 60 s.
DAMAGED_FIN = (6.4 * CM, 2.1 * CM, 2.1 * GPA)

MDA_FULL = dict(runs=40, population=90, iterations=10, generations=10, duration=60.0, dt=2e-3, weight_seed=0,
                candidates=25, max_scenarios=5, length_step=1e-3, depth_step=1e-3, modulus_step=0.5e6)
MDA_QUICK = dict(MDA_FULL, runs=2, population=5, iterations=3, generations=1, duration=6.0, candidates=6,
                 length_step=4e-3, depth_step=2e-3, modulus_step=0.1e9, feasibility_duration=6.0,
                 feasibility_window=2.0)


def feasibility_settings(cfg) -> dict:
    """The feasibility test's swim (15 s, the last 5 s; quick settings shorten it)."""
    return dict(duration=float(cfg.get("feasibility_duration", 15.0)), window=float(cfg.get("feasibility_window", 5.0)))


def feasible_fn(cfg):
    """rows -> feasible (the section 7.2.2 test on the rows' fins)."""
    kw = feasibility_settings(cfg)
    return lambda rows: modes.scenario_feasibility(modes.CHAPTER7, rows, **kw)["feasible"]


def tracking(cfg) -> modes.Chapter7Tracking:
    return modes.Chapter7Tracking(weight_seed=int(cfg["weight_seed"]), duration=float(cfg["duration"]),
                                  dt=float(cfg["dt"]))


def boundary(cfg) -> dict:
    """Section 7.3.1's one-at-a-time limits and scenarios (``modes.boundary_scenarios``) at
    ``cfg``'s steps (full: ``BOUNDARY_STEPS``)."""
    steps = {n: float(cfg[f"{n}_step"]) for n in modes.FIN}
    return modes.boundary_scenarios(modes.CHAPTER7, feasible_fn(cfg), steps)


def run_discovery(cfg, out_dir: Path, key, selection, max_scenarios=None) -> modes.Discovery:
    """The Mode Discovery Algorithm with ``cfg``'s sizes, checkpointed in ``out_dir``."""
    return modes.discover(key, space=modes.CHAPTER7, selection=selection, cost=tracking(cfg),
                          feasible=feasible_fn(cfg), population=int(cfg["population"]),
                          iterations=int(cfg["iterations"]), generations=int(cfg["generations"]),
                          runs=int(cfg["runs"]), max_scenarios=max_scenarios,
                          checkpoint=str(out_dir / f"checkpoint_{selection.name}.npz"), identity=identity(cfg),
                          progress=bool(cfg.get("progress", True)))


def save_discovery(out_dir: Path, run: modes.Discovery, cfg, tested=None, tested_feasible=None):
    """The mode (all runs' tested scenarios and ``tested`` rows, the best run's controller) as
    ``mode.npz`` + ``mode.json``; returns it and the run's arrays for data.npz (best genes /
    costs per run, convergence, every run's scenario set and tested scenarios)."""
    counts = lambda xs: np.asarray([len(x) for x in xs])
    data = dict(best_genes=run.best_genes, best_cost=run.best_cost, best_per_generation=run.best_per_generation,
                scenario_sets=np.concatenate(run.scenario_sets), scenario_set_sizes=counts(run.scenario_sets),
                tested=np.concatenate(run.tested), tested_feasible=np.concatenate(run.tested_feasible),
                tested_sizes=counts(run.tested))
    mode = run.mode(modes.CHAPTER7, int(cfg["weight_seed"]), tested, tested_feasible)
    mode.save(out_dir / "mode")
    return mode, data


def sibling(out_dir: Path, source_id: str, cfg, name: str) -> Path:
    """``name`` in the results directory of experiment ``source_id`` next to ``out_dir``;
    raises FileNotFoundError saying which experiment to run first."""
    from .. import note_source

    suffix = "-quick" if cfg.get("quick_mode") else ""
    p = Path(cfg.get(f"from_{source_id.replace('.', '_')}") or Path(out_dir).parent / f"{source_id}{suffix}") / name
    if p.exists():
        note_source(source_id, p.parent)
    else:
        raise FileNotFoundError(f"{p} not found: run experiment {source_id} first (same --quick / --out), or "
                                f"pass --set from_{source_id.replace('.', '_')}=DIR")
    return p


def plot_convergence(path, best_per_generation, title):
    from ..common import pyplot

    plt = pyplot()
    h = 100 * np.asarray(best_per_generation) / modes.FULL_SCALE
    g = np.arange(1, len(h) + 1)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    m = np.nanmean(h, axis=1)
    ax.plot(g, m, label="mean of runs")
    if h.shape[1] > 1:
        se = np.nanstd(h, axis=1) / np.sqrt(h.shape[1])
        ax.fill_between(g, m - 1.96 * se, m + 1.96 * se, alpha=0.3, label="95 % CI")
    ax.set_xlabel("generation")
    ax.set_ylabel("best fitness: mean MAE (% of 20 cm/s)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_projections(path, fins, feasible, title, box=None, sizes=(2, 2)):
    """Fig. 7.7 / 7.8: length-depth, length-modulus, depth-modulus; feasible blue, infeasible
    gray; ``box`` {name: (lo, hi)} drawn red; the length = 3 x depth line in (a)."""
    from ..common import pyplot

    plt = pyplot()
    x = np.asarray(fins, float) * np.asarray([1 / CM, 1 / CM, 1 / GPA])
    ok = np.asarray(feasible, bool)
    pairs = ((0, 1), (0, 2), (1, 2))
    label = ("length (cm)", "depth (cm)", "Young's modulus (GPa)")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for ax, (i, j) in zip(axes, pairs):
        ax.scatter(x[~ok, i], x[~ok, j], s=sizes[0], c="0.75", lw=0, label="infeasible")
        ax.scatter(x[ok, i], x[ok, j], s=sizes[1], c="tab:blue", lw=0, label="feasible")
        if box is not None:
            scale = (1 / CM, 1 / CM, 1 / GPA)
            (a0, a1), (b0, b1) = (np.asarray(box[modes.FIN[k]]) * scale[k] for k in (i, j))
            ax.add_patch(plt.Rectangle((a0, b0), a1 - a0, b1 - b0, fill=False, ec="red", lw=1.5))
        if (i, j) == (0, 1):
            ll = np.linspace(2.0, 12.0, 2)
            ax.plot(ll, ll / 3.0, "k-", lw=1, label="length = 3 x depth")
        ax.set_xlabel(label[i])
        ax.set_ylabel(label[j])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, markerscale=4)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
