"""Experiment 3.8: evolved turning, sinusoid with bias and spring (Fig. 3.13)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...units import to_deg
from .. import draw, figures, register
from ..common import pyplot, turning_rate
from . import (
    EVOLVED_GAIT_DT,
    GA_FULL,
    GA_QUICK,
    SIM_QUICK,
    SPRING_GENES,
    TURNING_SINUSOID_GENES,
    evolve,
    join,
    plot_path,
    prototype,
    sinusoid,
)

TURN_GENES = join(TURNING_SINUSOID_GENES, SPRING_GENES)
TURN_FULL = dict(GA_FULL, dt=EVOLVED_GAIT_DT, duration=30.0, window_start=5.0, segments=3)
TURN_QUICK = dict(TURN_FULL, **GA_QUICK, **SIM_QUICK)


@register("3.8", "evolved turning: sinusoid with bias + spring (Fig. 3.13)", full=TURN_FULL, quick=TURN_QUICK,
          model=("fin", "servo_prototype_body", "chapter3_servo"), cost_rank=120)
def turning(cfg, out_dir: Path, key):
    """Genes: amplitude, frequency, bias (eq. 3.4) and spring; fitness = |mean angular
    velocity| over a 30 s swim after the 5 s start-up (as the velocity experiments).
    The turning radius is the circle fitted to the path in the window."""
    segs = int(cfg["segments"])
    ev = evolve(cfg, out_dir, key, "turning", TURN_GENES, lambda p: (prototype(p, segs), sinusoid(p)), turning_rate)
    m = ev.swim()
    b, rec = ev.best, m["record"]
    radius = np.asarray(m["turning_radius"]) * 100  # cm
    p = ev.params
    files = draw("3.8", dict(**{f"best_{k}": v for k, v in p.items()}, angular_velocity_rad_s=ev.fitness,
                             reswim_angular_velocity_rad_s=np.abs(np.asarray(m["angular_velocity"])),
                             turning_radius_cm=radius, path_speed_cm_s=np.asarray(m["path_speed"]) * 100,
                             best_x_cm=rec["x"][b] * 100, best_y_cm=rec["y"][b] * 100, best_t_s=rec["t"][b],
                             best_command_rad=rec["command"][b], best_hinge_rad=rec["hinge"][b], best=b), cfg, out_dir)

    return dict(
        best=dict(angular_velocity_rad_s=float(ev.fitness[b]), turning_radius_cm=float(radius[b]),
                  amplitude_deg=float(to_deg(p["amplitude"][b])), frequency_hz=float(p["frequency"][b]),
                  bias_deg=float(to_deg(p["bias"][b])), spring_n_m=float(p["spring"][b])),
        per_run={k: v.tolist() for k, v in p.items()} | {"turning_radius_cm": radius.tolist(),
                                                         "angular_velocity_rad_s": ev.fitness.tolist()},
        files=["summary.json", *files],
    )


@figures("3.8")
def turning_figures(data, cfg, out_dir: Path):
    """turning.png (Fig. 3.13): the best turner's path, its command and servo angle."""
    b, radius = int(data["best"]), data["turning_radius_cm"]
    p = {k[len("best_"):]: data[k] for k in ("best_frequency", "best_spring")}
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    plot_path(a1, dict(x=data["best_x_cm"][None] / 100, y=data["best_y_cm"][None] / 100), 0, f"radius {radius[b]:.1f} cm, {p['frequency'][b]:.2f} Hz, s = {p['spring'][b]:.2g} N m")
    a1.set_title("(a) path of the best turner"), a1.legend(fontsize=7)
    t = data["best_t_s"]
    a2.plot(t, to_deg(data["best_command_rad"]), "r--", lw=0.8, label="command")
    a2.plot(t, to_deg(data["best_hinge_rad"]), "b-", lw=1, label="hinge")
    a2.axhline(55, color="k", lw=0.5), a2.axhline(-55, color="k", lw=0.5)
    a2.set_xlim(t[-1] - 3.0, t[-1]), a2.set_xlabel("time (s)"), a2.set_ylabel("angle (deg)")
    a2.set_title("(b) control signal and servo angle (last 3 s)"), a2.legend(fontsize=7)
    fig.suptitle(f"3.8 evolved turning: {cfg['runs']} runs x pop {cfg['population']} x {cfg['generations']} gens, "
                 f"{cfg['duration']:g} s swims")
    fig.tight_layout()
    fig.savefig(out_dir / "turning.png", dpi=120)
    plt.close(fig)
    return ["turning.png"]
