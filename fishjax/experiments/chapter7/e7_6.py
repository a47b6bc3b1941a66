"""Experiment 7.6: damage at 60 s (section 7.3.3, Fig. 7.9).

The best 7.4 (volume) controller tracks the base reference restarted every 60 s for 120 s; at
60 s the fin changes from 8.0 x 2.6 cm, 3.0 GPa to 6.4 x 2.1 cm, 2.1 GPa. The same controller
with learning stopped at the damage (eta = 0) is the non-adaptive contrast. Recovery: the
MAE over the last 50 s after the damage (70-120 s) is at most 1.5 x that over 10-60 s.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import modes
from ...units import CM, GPA
from .. import draw, figures, register
from ..common import pyplot
from . import DAMAGED_FIN, MDA_FULL, MDA_QUICK, sibling, tracking


@register("7.6", "damage at 60 s: the volume controller recovers (Fig. 7.9)",
          full=dict(MDA_FULL, switch_time=60.0), quick=dict(MDA_QUICK, switch_time=10.0), requires=("7.4",),
          model=("fin", "chapter7_fish_body", "simulink_servo", "chapter7_loops", "mfac"), cost_rank=240)
def damage(cfg, out_dir: Path, key):
    mode = modes.Mode.load(sibling(out_dir, "7.4", cfg, "mode.json").with_suffix(""))
    t_sw = float(cfg["switch_time"])
    base = np.asarray(modes.CHAPTER7.base, float)
    hurt = base.copy()
    hurt[:3] = DAMAGED_FIN
    genes = np.asarray(mode.controller_genes, float)[None]
    task = tracking(cfg)
    kw = dict(fish_after_rows=hurt[None], switch_time=t_sw, duration=2 * t_sw, record_dt=0.05,
              reference=modes.repeated_reference if t_sw >= 60 else modes.scenario_reference)
    out = task.run(genes, base[None], **kw)
    frozen = task.run(genes, base[None], freeze_after_switch=True, **kw)
    recs = {name: {k: np.asarray(v)[0] for k, v in o["record"].items()} for name, o in
            (("adaptive", out), ("eta = 0 after damage", frozen))}
    err = errors(recs, t_sw)
    files = draw("7.6", {f"{RUNS[n]}_{k}": v for n, r in recs.items() for k, v in r.items()}, cfg, out_dir)
    return dict(mae_cm_s={("adaptive" if k == "adaptive" else "frozen"): [v[0] / CM, v[1] / CM] for k, v in err.items()},
                files=["summary.json", *files])


RUNS = {"adaptive": "adaptive", "eta = 0 after damage": "eta"}  # run -> prefix of its records in data.npz


def errors(recs, t_sw):
    """Per run, the mean |r - y| (m/s) before and after the damage at ``t_sw`` (s), each
    window after a settling time of ``t_sw / 6`` (10 s of 60)."""
    settle, err = t_sw / 6, {}
    for name, r in recs.items():
        e = np.abs(r["r"] - r["y"])
        err[name] = (float(np.mean(e[(r["t"] >= settle) & (r["t"] < t_sw)])),
                     float(np.mean(e[r["t"] >= t_sw + settle])))
    return err


@figures("7.6")
def damage_figures(data, cfg, out_dir: Path):
    """damage.png (Fig. 7.9): both runs tracking through the damage, and the fin."""
    t_sw = float(cfg["switch_time"])
    recs = {n: {k[len(p) + 1:]: v for k, v in data.items() if k.startswith(p + "_")} for n, p in RUNS.items()}
    err = errors(recs, t_sw)
    base = np.asarray(modes.CHAPTER7.base, float)
    hurt = base.copy()
    hurt[:3] = DAMAGED_FIN
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True, gridspec_kw=dict(height_ratios=[3, 3, 1.3]))
    for ax, (name, r) in zip(axes, recs.items()):
        ax.plot(r["t"], r["r"] / CM, "--", color="tab:orange", label="reference")
        ax.plot(r["t"], r["y"] / CM, color="tab:blue", label="speed")
        ax.axvline(t_sw, color="red", alpha=0.5)
        ax.set_ylabel("speed (cm/s)")
        ax.set_title(f"{name}: MAE {err[name][0] / CM:.2f} cm/s before, {err[name][1] / CM:.2f} after", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    t = recs["adaptive"]["t"]
    axes[2].step(t, np.where(t < t_sw, base[0], hurt[0]) / CM, label="length (cm)")
    axes[2].step(t, np.where(t < t_sw, base[1], hurt[1]) / CM, label="depth (cm)")
    axes[2].step(t, np.where(t < t_sw, base[2], hurt[2]) / GPA, label="modulus (GPa)")
    axes[2].legend(fontsize=7, ncol=3)
    axes[2].set_xlabel("time (s)")
    axes[2].grid(alpha=0.3)
    fig.suptitle("7.6 fin damage at the switch (Fig. 7.9)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out_dir / "damage.png", dpi=120)
    plt.close(fig)
    return ["damage.png"]
