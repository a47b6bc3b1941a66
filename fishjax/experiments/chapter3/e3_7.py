"""Experiment 3.7: co-evolved control and spring, sinusoid vs Matsuoka (Fig. 3.12)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...design import evaluate_designs
from .. import draw, figures, register
from ..common import pyplot
from . import (
    EVOLVED_GAIT_DT,
    GA_FULL,
    GA_QUICK,
    PROTOTYPE_SPRING,
    SIM_QUICK,
    SPRING_GENES,
    controller_designs,
    evolve_controllers,
    plot_path,
    prototype,
    sim,
    sinusoid,
)

COEVOLVE_FULL = dict(GA_FULL, dt=EVOLVED_GAIT_DT, duration=15.0, window_start=5.0, segments=3, spring=PROTOTYPE_SPRING,
                     reference_frequency_hz=0.9, reference_amplitude_deg=30.0,
                     grid_amplitudes=10, grid_frequencies=40, grid_springs=40)
COEVOLVE_QUICK = dict(COEVOLVE_FULL, **GA_QUICK, **SIM_QUICK, grid_amplitudes=3, grid_frequencies=8, grid_springs=8)


def _grid(*counts):
    """Genomes on a regular grid of (0, 1] per gene: [prod(counts), len(counts)]."""
    axes = [np.linspace(0.0, 1.0, n + 1)[1:] for n in counts]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(counts)).astype(np.float32)


def single_factor_references(cfg, pad_to: int):
    """The evolve-one-factor baselines by grid search (what 3.5 and 3.6 evolve):
    control only, sinusoid (amplitude x frequency) at the fixed prototype spring; and
    morphology only, spring at the fixed 0.9 Hz, 30 degree sinusoid.
    Returns {name: (decoded params of the grid best, its speed m/s, metrics of the grid)}."""
    space, design = controller_designs(cfg, with_spring=False)["sinusoid"]
    segs = int(cfg["segments"])
    ctrl = sinusoid({}, amplitude=np.deg2rad(cfg["reference_amplitude_deg"]), frequency=cfg["reference_frequency_hz"])
    cases = {"control_only": (space, design, _grid(int(cfg["grid_amplitudes"]), int(cfg["grid_frequencies"]))),
             "morphology_only": (SPRING_GENES, lambda p: (prototype(p, segs), ctrl), _grid(int(cfg["grid_springs"])))}
    out = {}
    for name, (sp, des, g) in cases.items():
        m = evaluate_designs(sp, des, g, pad_to=pad_to, **sim(cfg))
        v = np.where(np.asarray(m["feasible"]), m["speed"], np.nan)
        k = int(np.nanargmax(v))
        out[name] = ({n: float(x[k]) for n, x in sp.decode(g).items()}, float(v[k]), m, k)
    return out


@register("3.7", "co-evolved control and spring: sinusoid vs MNO (Fig. 3.12)", full=COEVOLVE_FULL, quick=COEVOLVE_QUICK,
          model=("fin", "servo_prototype_body", "chapter3_servo"), cost_rank=110)
def coevolved(cfg, out_dir: Path, key):
    """Two GAs, each adding the spring gene s in [0, 1.8e-2] N m to the 3.6 controller
    genes (sinusoid amplitude, frequency; MNO a, b, c, tau, T); fitness = mean speed after
    the 5 s start-up of a 15 s swim. The evolve-one-factor baselines (3.5, 3.6) are
    re-measured here by grid search (the single-factor optima); 'co-evolution beats either
    alone' is judged by a one-sided Mann-Whitney test of the runs' best speeds against
    them (``fishjax.verdicts``)."""
    runs = evolve_controllers(cfg, out_dir, key, with_spring=True)
    sin, mno = runs["sinusoid"][0], runs["mno"][0]
    refs = single_factor_references(cfg, sin.batch)
    data = {f"{k}_{n}": v for k, (ev, _) in runs.items() for n, v in ev.params.items()}
    data.update({f"{k}_speed_cm_s": ev.fitness * 100 for k, (ev, _) in runs.items()})
    for name, (p, _, m, _) in refs.items():
        data[f"{name}_grid_speed_cm_s"] = np.asarray(m["speed"]) * 100
        data.update({f"{name}_best_{n}": x for n, x in p.items()})
    paths = [(f"co-evolved {kind} + spring ({ev.fitness[ev.best] * 100:.1f} cm/s)", m["record"], ev.best, "-")
             for kind, (ev, m) in runs.items()]
    paths += [(f"{name.replace('_', ' ')} ({v * 100:.1f} cm/s)", m["record"], k, "--") for name, (_, v, m, k) in refs.items()]
    data.update(path_labels=np.asarray([p[0] for p in paths]), path_styles=np.asarray([p[3] for p in paths]))
    data.update({f"path_{i}_{c}": np.asarray(rec[c][k]) for i, (_, rec, k, _) in enumerate(paths) for c in ("x", "y")})
    files = draw("3.7", data, cfg, out_dir)

    best = {k: float(np.nanmax(ev.fitness)) * 100 for k, (ev, _) in runs.items()}
    ctrl_only, morph_only = refs["control_only"][1] * 100, refs["morphology_only"][1] * 100
    return dict(
        best_speed_cm_s=best, control_only_cm_s=ctrl_only, morphology_only_cm_s=morph_only,
        control_only_best=refs["control_only"][0], morphology_only_best=refs["morphology_only"][0],
        sinusoid={k: v.tolist() for k, v in sin.params.items()} | {"speed_cm_s": (sin.fitness * 100).tolist()},
        mno={k: v.tolist() for k, v in mno.params.items()} | {"speed_cm_s": (mno.fitness * 100).tolist()},
        files=["summary.json", *files],
    )


@figures("3.7")
def coevolved_figures(data, cfg, out_dir: Path):
    """coevolved_paths.png (Fig. 3.12): the best designs' paths and each run's spring and speed."""
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.5))
    for i, (label, style) in enumerate(zip(data["path_labels"], data["path_styles"])):
        plot_path(a1, {c: data[f"path_{i}_{c}"][None] for c in ("x", "y")}, 0, str(label), ls=str(style))
    a1.set_title("paths of the best designs (Fig. 3.12)"), a1.legend(fontsize=7)
    a2.scatter(data["sinusoid_spring"], data["sinusoid_speed_cm_s"], label="sinusoid + spring (best per run)")
    a2.scatter(data["mno_spring"], data["mno_speed_cm_s"], marker="^", label="MNO + spring (best per run)")
    a2.plot([1.7e-2, 9.2e-3], [11.0, 8.3], "ks", mfc="none", ms=10, label="dissertation sinusoid, MNO")
    a2.set_xlabel("spring coefficient (N m)"), a2.set_ylabel("speed (cm/s)"), a2.legend(fontsize=7)
    fig.suptitle(f"3.7 co-evolved control and spring: {cfg['runs']} runs x pop {cfg['population']} x "
                 f"{cfg['generations']} gens, {cfg['duration']:g} s swims")
    fig.tight_layout()
    fig.savefig(out_dir / "coevolved_paths.png", dpi=120)
    plt.close(fig)
    return ["coevolved_paths.png"]
