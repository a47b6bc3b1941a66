"""Experiment 3.4: GA on Young's modulus and fin length at fixed area and thickness (Fig. 3.8)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import robots
from ...genes import GeneSpace
from ...physics import Fish, rectangular_fin, spring_coefficient
from ...units import CM, GPA
from .. import draw, figures, register
from ..common import pyplot
from . import FIXED_GAIT_DT, GA_FULL, GA_QUICK, SIM_QUICK, evolve, sinusoid

AREA = 8.0 * CM * 2.5 * CM  # m^2, the prototype fin's length x height face, held fixed
E_MAX = 10.0 * GPA  # Pa: ours (the chapter gives no range; its optimum is 7.55 GPa)
SHAPE_GENES = GeneSpace.create({"modulus": (0.0, E_MAX), "length": (4.0 * CM, 14.0 * CM)})
SHAPE_FULL = dict(GA_FULL, duration=10.0, window_start=0.0, dt=FIXED_GAIT_DT, frequency_hz=0.9, amplitude_deg=30.0, segments=3)
SHAPE_QUICK = dict(SHAPE_FULL, **GA_QUICK, **SIM_QUICK)


def fixed_area_fish(modulus, length, segments: int = 3) -> Fish:
    """Prototype body with a rectangular fin of ``length`` (m) and height AREA / length.
    Lengths below sqrt(3 AREA) = 7.7 cm break the length >= 3 x height rule of the
    elongated-body model; the dissertation allows them (4 cm), so the check is lifted."""
    fin = rectangular_fin(length, AREA / length, segments, modulus=modulus, min_aspect=0.0)
    return Fish(body=robots.servo_prototype_body(), fin=fin, servo=robots.chapter3_servo())


@register("3.4", "GA on Young's modulus and fin length, fixed area (Fig. 3.8)", full=SHAPE_FULL, quick=SHAPE_QUICK,
          model=("fin", "servo_prototype_body", "chapter3_servo"), cost_rank=90)
def ga_shape(cfg, out_dir: Path, key):
    """Genes -> E in [0, 10] GPa and length L in [4, 14] cm, height = 20 cm^2 / L,
    thickness fixed; GA with tournament 3, elitism and single-point crossover (the GA
    defaults); fixed sinusoid 30 degrees at 0.9 Hz; fitness = mean speed of a 10 s swim."""
    segs = int(cfg["segments"])
    ctrl = sinusoid({}, amplitude=np.deg2rad(cfg["amplitude_deg"]), frequency=cfg["frequency_hz"])
    ev = evolve(cfg, out_dir, key, "shape", SHAPE_GENES,
                lambda p: (fixed_area_fish(p["modulus"], p["length"], segs), ctrl), history="all")
    res = ev.result
    e, length = ev.params["modulus"], ev.params["length"]
    height = AREA / length
    stiff = np.asarray(spring_coefficient(e, length, height))
    v = ev.fitness * 100
    lo, hi = SHAPE_GENES.genes[1].lower, SHAPE_GENES.genes[1].upper
    cloud = res.history_genomes.reshape(-1, 2)
    cloud_e, cloud_l = cloud[:, 0] * E_MAX / GPA, (lo + cloud[:, 1] * (hi - lo)) / CM
    cloud_v = res.history_objectives[..., 0].reshape(-1) * 100
    files = draw("3.4", dict(best_modulus_gpa=e / GPA, best_length_cm=length / CM, best_height_cm=height / CM,
                             best_stiffness_n_m=stiff, best_speed_cm_s=v, evaluated_modulus_gpa=cloud_e,
                             evaluated_length_cm=cloud_l, evaluated_speed_cm_s=cloud_v), cfg, out_dir)

    b = ev.best
    med = lambda x: float(np.nanmedian(x))
    return dict(
        best=dict(modulus_gpa=float(e[b] / GPA), length_cm=float(length[b] / CM), height_cm=float(height[b] / CM),
                  stiffness_n_m=float(stiff[b]), speed_cm_s=float(v[b])),
        median_best=dict(modulus_gpa=med(e) / GPA, length_cm=med(length) / CM, height_cm=med(height) / CM,
                         stiffness_n_m=med(stiff), speed_cm_s=med(v)),
        files=["summary.json", *files],
    )


@figures("3.4")
def shape_figures(data, cfg, out_dir: Path):
    """shape_landscape.png (Fig. 3.8): every evaluated (E, length, speed) and each run's best."""
    cloud_e, cloud_l, cloud_v = data["evaluated_modulus_gpa"], data["evaluated_length_cm"], data["evaluated_speed_cm_s"]
    plt = pyplot()
    fig = plt.figure(figsize=(10, 4))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.scatter(cloud_e, cloud_l, cloud_v, c=cloud_v, s=2, cmap="viridis")
    ax.set_xlabel("E (GPa)"), ax.set_ylabel("length (cm)"), ax.set_zlabel("speed (cm/s)")
    ax.set_title("evaluated designs (Fig. 3.8)")
    a2 = fig.add_subplot(1, 2, 2)
    sc = a2.scatter(cloud_e, cloud_l, c=cloud_v, s=3, cmap="viridis")
    a2.plot(data["best_modulus_gpa"], data["best_length_cm"], "r*", ms=9, label="best (per run)")
    a2.plot(7.55, 14.0, "ks", mfc="none", ms=10, label="dissertation 7.55 GPa, 14 cm")
    a2.set_xlabel("Young's modulus (GPa)"), a2.set_ylabel("fin length (cm)"), a2.legend(fontsize=7)
    fig.colorbar(sc, ax=a2, label="mean speed (cm/s)")
    fig.suptitle(f"3.4 GA on E and length (area 20 cm^2): {cfg['runs']} runs x pop {cfg['population']} x "
                 f"{cfg['generations']} gens")
    fig.tight_layout()
    fig.savefig(out_dir / "shape_landscape.png", dpi=120)
    plt.close(fig)
    return ["shape_landscape.png"]
