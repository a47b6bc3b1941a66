"""Chapter-3 experiments: hill climber on Young's modulus (3.2) and the evolved spring
under fixed sinusoidal control (3.5, Table 3.1).

Population objectives go through :func:`speed_problem`: the search driver jit-compiles and
vmaps its generation step over replicates, so the simulator is called from a
``jax.pure_callback`` with ``vmap_method="expand_dims"``: the whole population x replicates
``[R, P, D]`` is decoded and swum in ONE batched :func:`fishjax.evaluate` call. Inside a
callback the batch runs on one host device (an all-device sharded call deadlocks in XLA's
CPU collectives when issued from a callback). NaN or infeasible swims -> NaN -> the worst.
"""
from __future__ import annotations

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import robots, units
from ..batch import evaluate
from ..control.signals import Sinusoid
from ..search import GA, HillClimber, Problem, run
from . import register

GPA = 1e9


def speed_problem(name, make_fish, frequency_hz, amplitude_deg, duration, window_start, lower, upper):
    """Maximise mean speed (m/s). ``make_fish(values [N]) -> Fish`` batch of N."""
    ctrl = Sinusoid(amplitude=units.deg(amplitude_deg), frequency=frequency_hz)

    def host(x):
        x = np.asarray(x, np.float32)
        flat = x.reshape(-1, x.shape[-1])[:, 0]
        m = evaluate(make_fish(jnp.asarray(flat)), ctrl, duration, window_start=window_start,
                     devices=[jax.devices()[0]])
        v = np.asarray(m["speed"], np.float32)
        v = np.where(np.asarray(m["feasible"], bool) & np.isfinite(v), v, np.nan).astype(np.float32)
        return v.reshape(x.shape[:-1])

    def fn(x):  # [P, 1] decoded
        return jax.pure_callback(host, jax.ShapeDtypeStruct(x.shape[:-1], jnp.float32), x,
                                 vmap_method="expand_dims")

    return Problem(name, 1, fn, lower=lower, upper=upper, maximize=True)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _ckpt(cfg, out_dir: Path, tag: str):
    return dict(checkpoint_path=str(out_dir / f"checkpoint_{tag}.npz"), checkpoint_every=cfg.get("checkpoint_every", 10),
                resume=bool(cfg.get("resume", False)), progress=bool(cfg.get("progress", True)))


# ----------------------------------------------------------------------------- 3.2

HC_FULL = dict(runs=100, evaluations=100, duration=10.0, window_start=0.0, e_max_gpa=5.0,
               step_variance_gpa2=0.1, frequency_hz=0.9, amplitude_deg=30.0, segments=3)
HC_QUICK = dict(HC_FULL, runs=4, evaluations=6, duration=3.0)


@register("3.2", "hill climber on Young's modulus (Fig. 3.5)", full=HC_FULL, quick=HC_QUICK)
def hill_climber_modulus(cfg, out_dir: Path, key):
    """Gene g in [0, 1] -> E = g * e_max (5 GPa). The dissertation's step 'variance 0.1' is
    read in GPa^2 (sd 0.316 GPa), i.e. sd sqrt(0.1)/5 = 0.063 in gene units (the
    HillClimber default); steps are clipped to [0, 1]. Fitness = mean speed over the whole
    swim (window_start 0: 'average velocity achieved over this evaluation period')."""
    runs, evals, e_max = int(cfg["runs"]), int(cfg["evaluations"]), float(cfg["e_max_gpa"])
    segs = int(cfg["segments"])
    prob = speed_problem("modulus", lambda e: robots.servo_prototype(segs, modulus=e), cfg["frequency_hz"],
                         cfg["amplitude_deg"], float(cfg["duration"]), float(cfg["window_start"]), 0.0, e_max * GPA)
    algo = HillClimber(1, 1)
    sigma = math.sqrt(float(cfg["step_variance_gpa2"])) / e_max
    res = run(algo, prob, key, evals, runs, params=algo.default_params(sigma=sigma), history="all",
              **_ckpt(cfg, out_dir, "hc"))
    final_e = np.asarray(res.state.population)[:, 0, 0] * e_max  # GPa
    final_v = -np.asarray(res.state.fitness)[:, 0] * 100  # cm/s (fitness minimised = -speed)
    cloud_e = res.history_genomes[..., 0].reshape(-1) * e_max
    cloud_v = res.history_objectives[..., 0].reshape(-1) * 100
    np.savez(out_dir / "data.npz", final_modulus_gpa=final_e, final_speed_cm_s=final_v,
             evaluated_modulus_gpa=res.history_genomes[..., 0, 0] * e_max,
             evaluated_speed_cm_s=res.history_objectives[..., 0, 0] * 100, best_cm_s=res.best[..., 0] * 100)

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(cloud_e, cloud_v, ".", ms=3, alpha=0.4, label="evaluated")
    ax.plot(final_e, final_v, "r*", ms=9, label="final (per run)")
    ax.plot(1.9, 1.4, "ks", mfc="none", ms=10, label="dissertation 1.9 GPa, 1.4 cm/s")
    ax.set_xlabel("Young's modulus (GPa)")
    ax.set_ylabel("mean speed (cm/s)")
    ax.set_title(f"3.2 hill climber: {runs} runs x {evals} evaluations, {cfg['duration']:g} s swims")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / "modulus_cloud.png", dpi=120)
    plt.close(fig)

    med_e, med_v = float(np.nanmedian(final_e)), float(np.nanmedian(final_v))
    return dict(
        median_final_modulus_gpa=med_e, median_final_speed_cm_s=med_v,
        final_modulus_gpa=final_e.tolist(), final_speed_cm_s=final_v.tolist(),
        dissertation=dict(modulus_gpa=1.9, speed_cm_s=1.4),
        mapping="E = gene * 5 GPa; step sd sqrt(0.1) GPa = sqrt(0.1)/5 gene units, clipped",
        rows=[dict(quantity="median final E (GPa)", fishjax=med_e, dissertation=1.9),
              dict(quantity="median final speed (cm/s)", fishjax=med_v, dissertation=1.4)],
        files=["summary.json", "data.npz", "modulus_cloud.png"],
    )


# ----------------------------------------------------------------------------- 3.5

TABLE_3_1 = {0.3: (3.58e-4, 0.92), 0.6: (7.80e-4, 2.37), 0.9: (1.38e-3, 3.02)}  # N m, cm/s
SPRING_FULL = dict(runs=30, population=125, generations=100, duration=15.0, window_start=5.0,
                   s_max=1.8e-2, frequencies=[0.3, 0.6, 0.9], amplitude_deg=30.0, segments=3)
SPRING_QUICK = dict(SPRING_FULL, runs=1, population=8, generations=3, duration=4.0, window_start=5.0 * 4.0 / 15.0)


@register("3.5", "fixed sinusoid, evolved spring coefficient (Table 3.1)", full=SPRING_FULL, quick=SPRING_QUICK)
def evolved_spring(cfg, out_dir: Path, key):
    """Gene g in [0, 1] -> spring coefficient s = g * 1.8e-2 N m (every joint of the
    3-segment fin); GA (fishjax.search.GA defaults: tournament 3, elitism 1, crossover
    0.75, mutation sd 0.1). Fitness = mean speed over the swim after ``window_start``."""
    runs, pop, gens, segs = int(cfg["runs"]), int(cfg["population"]), int(cfg["generations"]), int(cfg["segments"])
    s_max = float(cfg["s_max"])
    algo = GA(pop, 1)
    table, data = [], {}
    for i, f in enumerate(cfg["frequencies"]):
        f = float(f)
        prob = speed_problem(f"spring@{f:g}Hz", lambda s: robots.servo_prototype(segs, stiffness=s), f,
                             cfg["amplitude_deg"], float(cfg["duration"]), float(cfg["window_start"]), 0.0, s_max)
        res = run(algo, prob, jax.random.fold_in(key, i), gens, runs, **_ckpt(cfg, out_dir, f"{f:g}Hz"))
        best_s = np.asarray(res.state.best_genome)[:, 0] * s_max
        best_v = -np.asarray(res.state.best_fitness) * 100
        data[f"best_spring_{f:g}Hz"], data[f"best_speed_{f:g}Hz"] = best_s, best_v
        data[f"best_per_gen_{f:g}Hz"] = res.best[..., 0] * 100
        ref = TABLE_3_1.get(round(f, 2), (float("nan"), float("nan")))
        table.append(dict(frequency_hz=f, best_spring_n_m=float(np.nanmedian(best_s)),
                          best_speed_cm_s=float(np.nanmedian(best_v)),
                          dissertation_spring_n_m=ref[0], dissertation_speed_cm_s=ref[1]))
    np.savez(out_dir / "data.npz", frequencies=np.asarray(cfg["frequencies"], float), **data)

    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    fr = [r["frequency_hz"] for r in table]
    a1.plot(fr, [r["best_spring_n_m"] for r in table], "o-", label="fishjax (median best)")
    a1.plot(fr, [r["dissertation_spring_n_m"] for r in table], "ks--", mfc="none", label="Table 3.1")
    a1.set_xlabel("frequency (Hz)"), a1.set_ylabel("spring coefficient (N m)"), a1.legend(fontsize=7)
    a2.plot(fr, [r["best_speed_cm_s"] for r in table], "o-", label="fishjax")
    a2.plot(fr, [r["dissertation_speed_cm_s"] for r in table], "ks--", mfc="none", label="Table 3.1")
    a2.set_xlabel("frequency (Hz)"), a2.set_ylabel("best speed (cm/s)"), a2.legend(fontsize=7)
    fig.suptitle(f"3.5 evolved spring: GA {pop} x {gens}, {runs} runs, {cfg['duration']:g} s swims")
    fig.tight_layout()
    fig.savefig(out_dir / "spring_table.png", dpi=120)
    plt.close(fig)

    rows = []
    for r in table:
        rows.append(dict(quantity=f"{r['frequency_hz']:g} Hz best spring (N m)", fishjax=r["best_spring_n_m"],
                         dissertation=r["dissertation_spring_n_m"]))
        rows.append(dict(quantity=f"{r['frequency_hz']:g} Hz best speed (cm/s)", fishjax=r["best_speed_cm_s"],
                         dissertation=r["dissertation_speed_cm_s"]))
    return dict(table=table, rows=rows, mapping="s = gene * 1.8e-2 N m",
                files=["summary.json", "data.npz", "spring_table.png"])
