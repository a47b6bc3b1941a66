"""Experiment 6.2: MFAC evolved on a single evaluation (default fin, 60 s) overfits: it
tracks its 60 s but degrades when the reference repeats to 120 s (Fig. 6.6)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...units import CM
from .. import draw, figures, register
from ..common import pyplot
from .speed_control import (
    DE_FULL,
    DE_QUICK,
    TABLE_6_2,
    describe,
    evolve,
    initial_state,
    mae_halves,
    plot_tracking,
    run_controllers,
    save_controller,
)


@register("6.2", "single-evaluation DE of MFAC parameters; the 120 s repetition test (Fig. 6.6)",
          full=DE_FULL, quick=DE_QUICK, model=("fin", "mfac_fish_body", "simulink_servo", "mfac"), cost_rank=70)
def single_evaluation(cfg, out_dir: Path, key):
    """DE/best/2/bin (F 0.8, CR 0.7) on Table 6.1 genes; fitness = MAE [cm/s] over the 60 s
    chapter-6 reference on the default fin. The best of each run is then tested on the
    reference repeated to 2 x duration (MAE of each half) and on the Table 6.2 fins."""
    ev = evolve(cfg, out_dir, key, [(100, 100)], "single")
    duration = float(cfg["duration"])
    kw = dict(dt=float(cfg["dt"]), segments=int(cfg["segments"]))
    params = ev["params"]
    state = initial_state(ev["weight_key"], params)
    rep = run_controllers(params, state, [(100, 100)], "ch6_repeated", 2 * duration, **kw)
    halves = np.asarray([mae_halves({k: v[i, 0] for k, v in rep["record"].items()}, duration)
                         for i in range(len(ev["fitness"]))]) / CM
    nine = run_controllers(params, state, TABLE_6_2, "ch6", duration, **kw)["mae"] / CM
    b = ev["best"]
    save_controller(out_dir / "controller.json", ev["genes"][b], ev["weight_key"], source="6.2",
                    fitness_cm_s=ev["fitness"][b], **describe(params, b))
    files = draw("6.2", dict(genes=ev["genes"], fitness_cm_s=ev["fitness"], best_per_gen=ev["best_per_gen"],
                             mae_halves_cm_s=halves, table_6_2_mae_cm_s=nine, best=b,
                             **{f"best_record_{k}": v[b, 0] for k, v in rep["record"].items()}), cfg, out_dir)

    return dict(
        best=describe(params, b), fitness_cm_s=ev["fitness"].tolist(), mae_halves_cm_s=halves.tolist(),
        table_6_2_mae_cm_s=nine[b].tolist(),
        files=["summary.json", "controller.json", *files],
    )



@figures("6.2")
def single_evaluation_figures(data, cfg, out_dir: Path):
    """repeated_reference.png (the best controller on the reference repeated) and
    convergence.png."""
    b, halves, duration = int(data["best"]), data["mae_halves_cm_s"], float(cfg["duration"])
    ev = dict(best_per_gen=data["best_per_gen"], fitness=data["fitness_cm_s"])
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True, gridspec_kw=dict(height_ratios=[3, 1]))
    plot_tracking(axes, {k[len("best_record_"):]: v for k, v in data.items() if k.startswith("best_record_")},
                  f"6.2 best single-evaluation MFAC, reference repeated: MAE {halves[b, 0]:.2f} then "
                  f"{halves[b, 1]:.2f} cm/s")
    axes[0].axvline(duration, color="k", ls=":", lw=1)
    fig.tight_layout()
    fig.savefig(out_dir / "repeated_reference.png", dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(ev["best_per_gen"], lw=0.8)
    ax.set_xlabel("generation"), ax.set_ylabel("best MAE (cm/s)"), ax.set_yscale("log")
    ax.set_title(f"6.2 DE convergence, {len(ev['fitness'])} runs", fontsize=9)
    fig.tight_layout()
    fig.savefig(out_dir / "convergence.png", dpi=120)
    plt.close(fig)
    return ["repeated_reference.png", "convergence.png"]