"""Experiment 3.9: velocity and turning, two sinusoids sharing one spring (Fig. 3.14)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...units import to_deg
from .. import draw, figures, register
from ..common import pyplot
from . import (
    EVOLVED_GAIT_DT,
    GA_FULL,
    GA_QUICK,
    SIM_QUICK,
    SINUSOID_GENES,
    SPRING_GENES,
    TURNING_SINUSOID_GENES,
    evolve,
    join,
    plot_path,
    prototype,
    sinusoid,
)

DUAL_GENES = join(SINUSOID_GENES, TURNING_SINUSOID_GENES, SPRING_GENES, prefixes=["swim_", "turn_", ""])
DUAL_FULL = dict(GA_FULL, dt=EVOLVED_GAIT_DT, duration=20.0, window_start=5.0, segments=3)
DUAL_QUICK = dict(DUAL_FULL, **GA_QUICK, **SIM_QUICK)


def dual_design(segs: int):
    """Genes -> two swims of one fin: 'swim' (amplitude, frequency) and 'turn'
    (amplitude, frequency, bias), both with the shared spring."""
    return lambda p: {"swim": (prototype(p, segs), sinusoid(p, "swim_")),
                      "turn": (prototype(p, segs), sinusoid(p, "turn_"))}


def speed_times_turning(m, params=None):
    """Scalar fitness of the two behaviours: speed (m/s) x |angular velocity| (rad/s) --
    scale-free, and zero unless the fin does both (the chapter does not give its weighting)."""
    return m["swim"]["speed"] * np.abs(m["turn"]["angular_velocity"])


@register("3.9", "velocity and turning: two sinusoids, one spring (Fig. 3.14)", full=DUAL_FULL, quick=DUAL_QUICK,
          model=("fin", "servo_prototype_body", "chapter3_servo"), cost_rank=130)
def velocity_and_turning(cfg, out_dir: Path, key):
    """Genes: swim amplitude, frequency; turn amplitude, frequency, bias; shared spring.
    Each controller swims 20 s from rest (5 s start-up excluded); fitness = speed x turning
    rate. Of the runs' best designs, the one turning fastest is 'the turner' and the
    fastest swimmer 'the swimmer' (Fig. 3.14 (a), (b))."""
    segs = int(cfg["segments"])
    ev = evolve(cfg, out_dir, key, "dual", DUAL_GENES, dual_design(segs), speed_times_turning)
    m = ev.swim()
    v = np.asarray(m["swim"]["speed"]) * 100
    w = np.abs(np.asarray(m["turn"]["angular_velocity"]))
    radius = np.asarray(m["turn"]["turning_radius"]) * 100
    p = ev.params
    picks = {"turner": int(np.nanargmax(w)), "swimmer": int(np.nanargmax(v))}
    paths = {f"{name}_{swim}_{c}": np.asarray(m[swim]["record"][c][i]) for name, i in picks.items()
             for swim in ("turn", "swim") for c in ("x", "y")}
    files = draw("3.9", dict(**{f"best_{k}": x for k, x in p.items()}, fitness=ev.fitness, speed_cm_s=v,
                             angular_velocity_rad_s=w, turning_radius_cm=radius, **paths,
                             **{f"{name}_index": i for name, i in picks.items()}), cfg, out_dir)

    t, s = picks["turner"], picks["swimmer"]
    describe = lambda i: dict(spring_n_m=float(p["spring"][i]), speed_cm_s=float(v[i]), angular_velocity_rad_s=float(w[i]),
                              turning_radius_cm=float(radius[i]), swim_frequency_hz=float(p["swim_frequency"][i]),
                              swim_amplitude_deg=float(to_deg(p["swim_amplitude"][i])),
                              turn_frequency_hz=float(p["turn_frequency"][i]),
                              turn_bias_deg=float(to_deg(p["turn_bias"][i])))
    return dict(
        turner=describe(t), swimmer=describe(s),
        per_run={k: x.tolist() for k, x in p.items()} | {"speed_cm_s": v.tolist(), "turning_radius_cm": radius.tolist()},
        fitness="speed (m/s) x |angular velocity| (rad/s)",
        files=["summary.json", *files],
    )


@figures("3.9")
def dual_figures(data, cfg, out_dir: Path):
    """velocity_and_turning.png (Fig. 3.14): the turner's and the swimmer's two paths."""
    v, radius = data["speed_cm_s"], data["turning_radius_cm"]
    p = {k: data[f"best_{k}"] for k in ("spring", "swim_frequency")}
    picks = {name: int(data[f"{name}_index"]) for name in ("turner", "swimmer")}
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 8))
    for r, (name, i) in enumerate(picks.items()):
        plot_path(axes[r, 0], {c: data[f"{name}_turn_{c}"][None] for c in ("x", "y")}, 0, f"radius {radius[i]:.1f} cm")
        axes[r, 0].set_title(f"({'ab'[r]}) {name}: turning, s = {p['spring'][i]:.2g} N m"), axes[r, 0].legend(fontsize=7)
        plot_path(axes[r, 1], {c: data[f"{name}_swim_{c}"][None] for c in ("x", "y")}, 0, f"{v[i]:.2f} cm/s, {p['swim_frequency'][i]:.2f} Hz")
        axes[r, 1].set_title(f"({'ab'[r]}) {name}: velocity"), axes[r, 1].legend(fontsize=7)
    fig.suptitle(f"3.9 velocity and turning: {cfg['runs']} runs x pop {cfg['population']} x {cfg['generations']} gens")
    fig.tight_layout()
    fig.savefig(out_dir / "velocity_and_turning.png", dpi=120)
    plt.close(fig)
    return ["velocity_and_turning.png"]
