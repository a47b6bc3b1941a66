"""Experiment 7.4: volume scenario selection (section 7.3.3, Fig. 7.8).

Each iteration of the Mode Discovery Algorithm draws 25 random scenarios of Table 7.3 (fin and
reference), keeps the feasible ones and adds the one the current best controller tracks worst;
each fitness evaluation uses at most 5 scenarios of S (a random subset per iteration). Every
tested scenario of every run defines the mode (``mode.*``); compared with the 7.3 sweep when
its results are present.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import modes
from .. import draw, figures, register
from . import MDA_FULL, MDA_QUICK, plot_convergence, plot_projections, run_discovery, save_discovery, sibling


def agreement(mode: modes.Mode, fins, feasible) -> dict:
    """How well ``mode.contains`` reproduces the sweep's labels: accuracy, balanced accuracy,
    recall of the feasible fins and precision."""
    pred = mode.contains(fins)
    ok = np.asarray(feasible, bool)
    tp, tn = np.sum(pred & ok), np.sum(~pred & ~ok)
    recall = tp / max(1, ok.sum())
    specificity = tn / max(1, (~ok).sum())
    return dict(accuracy=float(np.mean(pred == ok)), balanced_accuracy=float(0.5 * (recall + specificity)),
                recall=float(recall), precision=float(tp / max(1, pred.sum())))


@register("7.4", "volume selection: mode discovery with random scenarios, compared with the sweep (Fig. 7.8)",
          full=MDA_FULL, quick=MDA_QUICK, requires=("7.3",),
          model=("fin", "chapter7_fish_body", "simulink_servo", "chapter7_loops", "mfac"), cost_rank=220)
def volume_selection(cfg, out_dir: Path, key):
    run = run_discovery(cfg, out_dir, key, modes.VolumeSelection(int(cfg["candidates"])),
                        max_scenarios=int(cfg["max_scenarios"]))
    mode, data = save_discovery(out_dir, run, cfg)
    files = draw("7.4", data, cfg, out_dir)
    tested, ok = data["tested"], data["tested_feasible"]
    with np.load(sibling(out_dir, "7.3", cfg, "sweep.npz")) as z:
        a = agreement(mode, z["fins"], z["feasible"])
    return dict(agreement_with_sweep=a, n_tested=int(len(tested)), n_feasible=int(ok.sum()),
                best_cost_pct=(100 * run.best_cost / modes.FULL_SCALE).tolist(),
                files=["summary.json", "mode.npz", "mode.json", *files])


@figures("7.4")
def volume_figures(data, cfg, out_dir: Path):
    """convergence.png and volume.png (every tested scenario's fin, Fig. 7.8)."""
    tested, ok = data["tested"], np.asarray(data["tested_feasible"], bool)
    plot_convergence(out_dir / "convergence.png", data["best_per_generation"],
                     f"7.4 volume selection: {cfg['runs']} runs x {cfg['population']}")
    plot_projections(out_dir / "volume.png", tested[:, :3], ok,
                     f"7.4 volume selection: {len(tested)} tested scenarios, {int(ok.sum())} feasible (Fig. 7.8)",
                     sizes=(4, 6))
    return ["convergence.png", "volume.png"]
