"""Experiment 3.5: fixed sinusoid, GA on the spring coefficient (Table 3.1)."""
from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from ... import robots, validate
from ...search import GA, run
from ...verdicts import TABLE_3_1  # Hz: (N m, cm/s)
from .. import draw, figures, register
from ..common import checkpoint, pyplot, setting, speed_problem
from . import FIXED_GAIT_DT

SPRING_FULL = dict(runs=30, population=125, generations=100, duration=15.0, window_start=5.0, dt=FIXED_GAIT_DT,
                   s_max=1.8e-2, frequencies=[0.3, 0.6, 0.9], amplitude_deg=30.0, segments=3)
SPRING_QUICK = dict(SPRING_FULL, runs=1, population=8, generations=3, duration=4.0, window_start=5.0 * 4.0 / 15.0)


@register("3.5", "fixed sinusoid, evolved spring coefficient (Table 3.1)", full=SPRING_FULL, quick=SPRING_QUICK,
          model=("fin", "servo_prototype_body", "chapter3_servo"), cost_rank=140)
def evolved_spring(cfg, out_dir: Path, key):
    """Gene g in [0, 1] -> spring coefficient s = g * 1.8e-2 N m (every joint of the
    3-segment fin); GA (fishjax.search.GA defaults: tournament 3, elitism 1, crossover
    0.75, mutation sd 0.1). Fitness = mean speed over the swim after ``window_start``."""
    runs, pop, gens, segs = int(cfg["runs"]), int(cfg["population"]), int(cfg["generations"]), int(cfg["segments"])
    s_max = setting(cfg, "s_max", validate.positive("N m/rad"))
    algo = GA(pop, 1)
    table, data = [], {}
    for i, f in enumerate(cfg["frequencies"]):
        f = float(f)
        prob = speed_problem(f"spring@{f:g}Hz", lambda s: robots.servo_prototype(segs, stiffness=s), f,
                             cfg["amplitude_deg"], float(cfg["duration"]), float(cfg["window_start"]), 0.0, s_max,
                             dt=float(cfg["dt"]))
        res = run(algo, prob, jax.random.fold_in(key, i), gens, runs, **checkpoint(cfg, out_dir, f"{f:g}Hz"))
        best_s = np.asarray(res.state.best_genome)[:, 0] * s_max
        best_v = -np.asarray(res.state.best_fitness) * 100
        data[f"best_spring_{f:g}Hz"], data[f"best_speed_{f:g}Hz"] = best_s, best_v
        data[f"best_per_gen_{f:g}Hz"] = res.best[..., 0] * 100
        ref = TABLE_3_1.get(round(f, 2), (float("nan"), float("nan")))
        table.append(dict(frequency_hz=f, best_spring_n_m=float(np.nanmedian(best_s)),
                          best_speed_cm_s=float(np.nanmedian(best_v)),
                          dissertation_spring_n_m=ref[0], dissertation_speed_cm_s=ref[1]))
    files = draw("3.5", dict(frequencies=np.asarray(cfg["frequencies"], float), **data), cfg, out_dir)

    per_run = {f"{float(f):g}Hz": dict(spring_n_m=data[f"best_spring_{float(f):g}Hz"].tolist(),
                                       speed_cm_s=data[f"best_speed_{float(f):g}Hz"].tolist()) for f in cfg["frequencies"]}
    return dict(table=table, per_run=per_run, mapping="s = gene * 1.8e-2 N m",
                files=["summary.json", *files])


@figures("3.5")
def spring_figures(data, cfg, out_dir: Path):
    """spring_table.png: the median best spring and speed per frequency beside Table 3.1."""
    table = []
    for f in data["frequencies"]:
        ref = TABLE_3_1.get(round(float(f), 2), (float("nan"), float("nan")))
        table.append(dict(frequency_hz=float(f), best_spring_n_m=float(np.nanmedian(data[f"best_spring_{f:g}Hz"])),
                          best_speed_cm_s=float(np.nanmedian(data[f"best_speed_{f:g}Hz"])),
                          dissertation_spring_n_m=ref[0], dissertation_speed_cm_s=ref[1]))
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    fr = [r["frequency_hz"] for r in table]
    a1.plot(fr, [r["best_spring_n_m"] for r in table], "o-", label="fishjax (median best)")
    a1.plot(fr, [r["dissertation_spring_n_m"] for r in table], "ks--", mfc="none", label="Table 3.1")
    a1.set_xlabel("frequency (Hz)"), a1.set_ylabel("spring coefficient (N m)"), a1.legend(fontsize=7)
    a2.plot(fr, [r["best_speed_cm_s"] for r in table], "o-", label="fishjax")
    a2.plot(fr, [r["dissertation_speed_cm_s"] for r in table], "ks--", mfc="none", label="Table 3.1")
    a2.set_xlabel("frequency (Hz)"), a2.set_ylabel("best speed (cm/s)"), a2.legend(fontsize=7)
    fig.suptitle(f"3.5 evolved spring: GA {cfg['population']} x {cfg['generations']}, {cfg['runs']} runs, {cfg['duration']:g} s swims")
    fig.tight_layout()
    fig.savefig(out_dir / "spring_table.png", dpi=120)
    plt.close(fig)
    return ["spring_table.png"]
