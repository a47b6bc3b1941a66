"""Experiment 3.2: 100 hill climbers on the fin's Young's modulus (Fig. 3.5)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ... import robots, validate
from ...search import HillClimber, run
from ...units import GPA
from .. import draw, figures, register
from ..common import checkpoint, plot_speed_vs_modulus, setting, speed_problem

HC_FULL = dict(runs=100, evaluations=100, duration=10.0, window_start=0.0, e_max_gpa=5.0,
               step_variance_gpa2=0.1, frequency_hz=0.9, amplitude_deg=30.0, segments=3)
HC_QUICK = dict(HC_FULL, runs=4, evaluations=6, duration=3.0)


@register("3.2", "hill climber on Young's modulus (Fig. 3.5)", full=HC_FULL, quick=HC_QUICK,
          model=("fin", "servo_prototype_body", "chapter3_servo"), cost_rank=50)
def hill_climber_modulus(cfg, out_dir: Path, key):
    """Gene g in [0, 1] -> E = g * e_max (5 GPa). The dissertation's step 'variance 0.1' is
    read in GPa^2 (sd 0.316 GPa), i.e. sd sqrt(0.1)/5 = 0.063 in gene units (the
    HillClimber default); steps are clipped to [0, 1]. Fitness = mean speed over the whole
    swim (window_start 0: 'average velocity achieved over this evaluation period')."""
    runs, evals, e_max = int(cfg["runs"]), int(cfg["evaluations"]), setting(cfg, "e_max_gpa", validate.positive("GPa"))
    segs = int(cfg["segments"])
    prob = speed_problem("modulus", lambda e: robots.servo_prototype(segs, modulus=e), cfg["frequency_hz"],
                         cfg["amplitude_deg"], float(cfg["duration"]), float(cfg["window_start"]), 0.0, e_max * GPA)
    algo = HillClimber(1, 1)
    sigma = math.sqrt(float(cfg["step_variance_gpa2"])) / e_max
    res = run(algo, prob, key, evals, runs, params=algo.default_params(sigma=sigma), history="all",
              **checkpoint(cfg, out_dir, "hc"))
    final_e = np.asarray(res.state.population)[:, 0, 0] * e_max  # GPa
    final_v = -np.asarray(res.state.fitness)[:, 0] * 100  # cm/s (fitness minimised = -speed)
    files = draw("3.2", dict(final_modulus_gpa=final_e, final_speed_cm_s=final_v,
                             evaluated_modulus_gpa=res.history_genomes[..., 0, 0] * e_max,
                             evaluated_speed_cm_s=res.history_objectives[..., 0, 0] * 100,
                             best_cm_s=res.best[..., 0] * 100), cfg, out_dir)

    med_e, med_v = float(np.nanmedian(final_e)), float(np.nanmedian(final_v))
    return dict(
        median_final_modulus_gpa=med_e, median_final_speed_cm_s=med_v,
        final_modulus_gpa=final_e.tolist(), final_speed_cm_s=final_v.tolist(),
        dissertation=dict(modulus_gpa=1.9, speed_cm_s=1.4),
        mapping="E = gene * 5 GPa; step sd sqrt(0.1) GPa = sqrt(0.1)/5 gene units, clipped",
        files=["summary.json", *files],
    )


@figures("3.2")
def hill_climber_figures(data, cfg, out_dir: Path):
    """modulus_cloud.png: every evaluated (E, speed) and each run's final design."""
    plot_speed_vs_modulus(
        out_dir / "modulus_cloud.png",
        [(data["evaluated_modulus_gpa"].reshape(-1), data["evaluated_speed_cm_s"].reshape(-1), ".",
          dict(ms=3, alpha=0.4, label="evaluated")),
         (data["final_modulus_gpa"], data["final_speed_cm_s"], "r*", dict(ms=9, label="final (per run)"))],
        (1.9, 1.4, "dissertation 1.9 GPa, 1.4 cm/s"),
        f"3.2 hill climber: {cfg['runs']} runs x {cfg['evaluations']} evaluations, {cfg['duration']:g} s swims")
    return ["modulus_cloud.png"]


