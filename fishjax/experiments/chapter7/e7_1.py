"""Experiment 7.1: evolving the base morphology (section 7.1, Fig. 7.2).

DE/best/2/bin (F 0.8, CR 0.7) on fin length (2-20 cm), depth (0.5-4 cm) and Young's modulus
(0.1-3.0 GPa, Table 7.3) and the sinusoid's amplitude (0-55 deg, the servo limit) and
frequency (0.1-3.5 Hz, the MFAC's range); fitness = mean speed over the last 5 s of a 15 s
swim (the feasibility test's measure) on ``robots.chapter7_fish``; constraint length >= 3 x
depth. The dissertation gives no population size for 7.1: 90, the chapter's DE size.
"""
from __future__ import annotations

import functools
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ...modes import open_loop_speed
from ...search import DE, Problem, run
from ...units import CM, GPA
from .. import draw, figures, register
from ..common import checkpoint, pyplot

LOWER = (2.0 * CM, 0.5 * CM, 0.1 * GPA, 0.0, 0.1)
UPPER = (20.0 * CM, 4.0 * CM, 3.0 * GPA, math.radians(55.0), 3.5)
NAMES = ("length (cm)", "depth (cm)", "modulus (GPa)", "amplitude (deg)", "frequency (Hz)")
SHOW = np.asarray([1 / CM, 1 / CM, 1 / GPA, 180 / math.pi, 1.0])


def speeds(x, dt=2e-3):
    """Mean speed [P] m/s over the last 5 s of 15 s swims of designs x [P, 5] (SI); NaN if diverged."""
    x = np.asarray(x, float)
    return open_loop_speed(*(x[:, j] for j in range(5)), dt=dt)


@functools.lru_cache(maxsize=4)
def problem(dt: float) -> Problem:
    def host(x):
        x = np.asarray(x, float)
        flat = x.reshape(-1, 5)
        ok = flat[:, 0] >= 3.0 * flat[:, 1]
        v = np.full(len(flat), np.nan)
        if ok.any():
            v[ok] = speeds(flat[ok], dt)
        g = (3.0 * flat[:, 1] - flat[:, 0]) / CM  # <= 0: length >= 3 x depth
        return v.astype(np.float32).reshape(x.shape[:-1]), g.astype(np.float32).reshape(x.shape[:-1] + (1,))

    def fn(x):
        shapes = (jax.ShapeDtypeStruct(x.shape[:-1], jnp.float32), jax.ShapeDtypeStruct(x.shape[:-1] + (1,), jnp.float32))
        return jax.pure_callback(host, shapes, x, vmap_method="expand_dims")

    return Problem("ch7-base-morphology", 5, fn, num_constraints=1, lower=LOWER, upper=UPPER, maximize=True)


@register("7.1", "evolving the base morphology: DE on fin and sinusoid for speed (Fig. 7.2)",
          full=dict(runs=30, population=90, generations=30, dt=2e-3, checkpoint_every=5),
          quick=dict(runs=2, population=6, generations=2, dt=2e-3, checkpoint_every=5),
          model=("fin", "chapter7_fish_body", "simulink_servo", "chapter7_loops"), cost_rank=170)
def base_morphology(cfg, out_dir: Path, key):
    prob = problem(float(cfg["dt"]))
    algo = DE(int(cfg["population"]), 5)
    res = run(algo, prob, key, int(cfg["generations"]), int(cfg["runs"]), **checkpoint(cfg, out_dir, "base"))
    genes = np.asarray(res.state.best_genome, float)
    best = np.asarray(prob.decode(jnp.asarray(genes)), float)  # [R, 5] SI
    speed_cm = -np.asarray(res.state.best_fitness, float) / CM
    traj = np.asarray(res.best[..., 0], float) / CM  # [G, R] best speed per generation (maximised sense)
    files = draw("7.1", dict(best_designs=best, best_speed_cm_s=speed_cm, best_per_generation_cm_s=traj), cfg, out_dir)
    m = traj.mean(axis=1)
    med = np.median(best, axis=0) * SHOW
    return dict(best_speed_cm_s=speed_cm.tolist(), mean_best_per_generation_cm_s=m.tolist(),
                median_design=dict(zip(("length_cm", "depth_cm", "modulus_gpa", "amplitude_deg", "frequency_hz"),
                                       med.tolist())),
                files=["summary.json", *files])


@figures("7.1")
def base_morphology_figures(data, cfg, out_dir: Path):
    """base_morphology.png: convergence (mean of runs, 95 % CI) and the evolved designs."""
    traj, best = data["best_per_generation_cm_s"], data["best_designs"]
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    g = np.arange(1, len(traj) + 1)
    m = traj.mean(axis=1)
    axes[0].plot(g, m)
    if traj.shape[1] > 1:
        se = traj.std(axis=1) / np.sqrt(traj.shape[1])
        axes[0].fill_between(g, m - 1.96 * se, m + 1.96 * se, alpha=0.3)
    axes[0].set_xlabel("generation")
    axes[0].set_ylabel("best speed (cm/s)")
    axes[0].grid(alpha=0.3)
    norm = (best - np.asarray(LOWER)) / (np.asarray(UPPER) - np.asarray(LOWER))
    axes[1].boxplot(norm)
    axes[1].set_xticks(np.arange(1, 6), [n.split(" (")[0] for n in NAMES], fontsize=8)
    axes[1].set_ylabel("evolved value (fraction of its range)")
    fig.suptitle(f"7.1 base morphology: {cfg['runs']} DE runs (Fig. 7.2)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out_dir / "base_morphology.png", dpi=120)
    plt.close(fig)
    return ["base_morphology.png"]
