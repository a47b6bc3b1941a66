"""Experiment 3.3: GA on the fin's Young's modulus (Fig. 3.5, evolutionary runs)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import robots
from ...genes import GeneSpace
from ...units import GPA
from .. import draw, figures, register
from ..common import plot_speed_vs_modulus
from . import FIXED_GAIT_DT, GA_FULL, GA_QUICK, SIM_QUICK, evolve, sinusoid

E_MAX = 5.0 * GPA  # Pa, the range of section 3.2.1
MODULUS_GENES = GeneSpace.create({"modulus": (0.0, E_MAX)})
GA_E_FULL = dict(GA_FULL, duration=10.0, window_start=0.0, dt=FIXED_GAIT_DT, frequency_hz=0.9, amplitude_deg=30.0, segments=3)
GA_E_QUICK = dict(GA_E_FULL, **GA_QUICK, **SIM_QUICK)


@register("3.3", "GA on Young's modulus (Fig. 3.5)", full=GA_E_FULL, quick=GA_E_QUICK,
          model=("fin", "servo_prototype_body", "chapter3_servo"), cost_rank=80)
def ga_modulus(cfg, out_dir: Path, key):
    """Gene g -> E = g * 5 GPa (eq. 3.3 -> spring); fixed sinusoid 30 degrees at 0.9 Hz;
    fitness = mean speed over the whole 10 s swim (as the hill climber of 3.2)."""
    segs = int(cfg["segments"])
    ctrl = sinusoid({}, amplitude=np.deg2rad(cfg["amplitude_deg"]), frequency=cfg["frequency_hz"])
    ev = evolve(cfg, out_dir, key, "modulus", MODULUS_GENES,
                lambda p: (robots.servo_prototype(segs, modulus=p["modulus"]), ctrl), history="all")
    res = ev.result
    best_e, best_v = ev.params["modulus"] / GPA, ev.fitness * 100
    cloud_e = res.history_genomes[..., 0].reshape(-1) * E_MAX / GPA
    cloud_v = res.history_objectives[..., 0].reshape(-1) * 100
    files = draw("3.3", dict(best_modulus_gpa=best_e, best_speed_cm_s=best_v, evaluated_modulus_gpa=cloud_e,
                             evaluated_speed_cm_s=cloud_v, best_per_gen_cm_s=res.best[..., 0] * 100), cfg, out_dir)

    med_e, med_v = float(np.nanmedian(best_e)), float(np.nanmedian(best_v))
    spread = float(np.nanmax(best_e) - np.nanmin(best_e))
    return dict(
        median_best_modulus_gpa=med_e, median_best_speed_cm_s=med_v, best_modulus_spread_gpa=spread,
        best_modulus_gpa=best_e.tolist(), best_speed_cm_s=best_v.tolist(),
        mapping="E = gene * 5 GPa", dissertation=dict(modulus_gpa=1.9, speed_cm_s=1.4),
        files=["summary.json", *files],
    )


@figures("3.3")
def ga_modulus_figures(data, cfg, out_dir: Path):
    """modulus_ga.png: every evaluated (E, speed) and each run's best (Fig. 3.5)."""
    plot_speed_vs_modulus(
        out_dir / "modulus_ga.png",
        [(data["evaluated_modulus_gpa"], data["evaluated_speed_cm_s"], ".", dict(ms=2, alpha=0.3, label="evaluated")),
         (data["best_modulus_gpa"], data["best_speed_cm_s"], "r*", dict(ms=9, label="best (per run)"))],
        (1.9, 1.4, "dissertation 1.9 GPa, 1.4 cm/s"),
        f"3.3 GA: {cfg['runs']} runs x pop {cfg['population']} x {cfg['generations']} gens, {cfg['duration']:g} s swims")
    return ["modulus_ga.png"]
