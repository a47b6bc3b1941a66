"""Experiment 5.3: the Table 5.2 designs, their simulated speeds (Table 5.3's simulation
column) and control / morphology sweeps (Figs 5.10, 5.11).

The designs are the dissertation's own (Table 5.2), and our own evolved fastest design (5.1's
fastest Pareto member, read from a sibling 5.1 as 5.2 does, else 5.1's NSGA-II run here): its
morphology sweeps test section 5.3's "any change in morphology results in a speed reduction"
for the best speed individual, which the Table 5.2 design is in the dissertation's model but
not in ours. Every swim uses 5.1's settings (``e5_1.swim``: 10 s, speed over the last 5 s); a design goes
through the Table 5.1 genes, so values outside Table 5.1 are clipped to it (only the
Dominated spring, 48 -> 50 uN m/rad). Sweeps span the Table 5.1 range of one parameter
with the others fixed; points that break length >= 3 height are swum but marked.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...units import CM
from .. import draw, figures, register
from ..common import pyplot
from .e5_1 import NSGA_FULL, NSGA_QUICK, P_MAX, TABLE_5_1, load_or_run, replicate_fronts, swim

# Table 5.2: frequency Hz, PWR, length m, height m, spring N m/rad; Table 5.3 simulation speed cm/s
TABLE_5_2 = {
    "best_speed": (dict(frequency=3.8, pwr=0.50, length=3.8 * CM, height=1.0 * CM, spring=50e-6), 8.6),
    "best_energy": (dict(frequency=1.1, pwr=0.12, length=3.0 * CM, height=1.0 * CM, spring=94e-6), 2.2),
    "dominated": (dict(frequency=3.0, pwr=0.64, length=3.9 * CM, height=1.3 * CM, spring=48e-6), 3.2),
    "hand_chosen": (dict(frequency=1.0, pwr=1.00, length=3.3 * CM, height=1.1 * CM, spring=100e-6), 2.7),
}
SWEEP_FULL = dict({k: NSGA_FULL[k] for k in ("duration", "window_start", "dt", "record_dt", "segments", "chunk")},
                  points=25)
SWEEP_QUICK = dict({k: NSGA_QUICK[k] for k in ("duration", "window_start", "dt", "record_dt", "segments", "chunk")},
                   points=3)


def sweep_genomes(base: dict, points: int):
    """Genomes [1 + 5 * points, 5]: the base design, then each gene swept over [0, 1] (its
    Table 5.1 range, log for the spring) with the others at the base."""
    g0 = np.clip(np.asarray(TABLE_5_1.encode({k: np.asarray(v) for k, v in base.items()})), 0.0, 1.0)
    grid = np.linspace(0.0, 1.0, points)
    out = [g0]
    for i in range(TABLE_5_1.size):
        g = np.repeat(g0[None], points, 0)
        g[:, i] = grid
        out.append(g)
    return np.concatenate([g0[None]] + out[1:]).astype(np.float32)


def evolved_fastest(cfg, out_dir: Path, key) -> tuple[dict, str]:
    """Our evolved fastest design, 5.1's fastest member of the pooled per-replicate feasible
    first fronts, in physical values; and where 5.1's output came from (``e5_1.load_or_run``)."""
    data, source = load_or_run(cfg, out_dir, key, bool(cfg.get("quick_mode")))
    genes01, speed, _, _ = replicate_fronts(data)
    best = np.asarray(genes01)[int(np.nanargmax(np.asarray(speed)))][None]
    return {g: float(np.asarray(v)[0]) for g, v in TABLE_5_1.decode(best).items()}, source


@register("5.3", "Table 5.2 designs: control and morphology sweeps (Figs 5.10, 5.11)", full=SWEEP_FULL,
          quick=SWEEP_QUICK, requires=("5.1",), model=("fin", "electromagnetic_fish"), cost_rank=20)
def designs_and_sweeps(cfg, out_dir: Path, key):
    k = int(cfg["points"])
    designs = {n: d for n, (d, _) in TABLE_5_2.items()}
    designs["evolved_fastest"], source = evolved_fastest(cfg, out_dir, key)
    names = list(designs)
    genomes = np.concatenate([sweep_genomes(designs[n], k) for n in names])
    m = swim(genomes, cfg)
    speed = np.where(m["feasible"], np.asarray(m["speed"]), np.nan).reshape(len(names), 1 + 5 * k) * 100  # cm/s
    params = {g: np.asarray(v).reshape(len(names), 1 + 5 * k) for g, v in TABLE_5_1.decode(genomes).items()}
    valid = params["length"] >= 3.0 * params["height"] - 1e-12
    base = speed[:, 0]
    sweeps = one_at_a_time(names, speed, params, valid, k)
    files = draw("5.3", dict(designs=np.array(names), base_speed_cm_s=base, speed_cm_s=speed, valid=valid,
                             **{f"param_{g}": v for g, v in params.items()}), cfg, out_dir)

    bs = sweeps["best_speed"]
    pwr, v_pwr = bs["pwr"]["values"], bs["pwr"]["speed_cm_s"]
    v_at = lambda x: float(np.interp(x, pwr, v_pwr))
    slope_hi = (v_at(1.0) - v_at(0.5)) / 0.5  # cm/s per unit PWR above 0.5
    slope_lo = (v_at(0.5) - v_at(0.1)) / 0.4
    slope_ratio = slope_hi / slope_lo if slope_lo > 0 else float("nan")
    ctrl_speeds = np.concatenate([bs["frequency"]["speed_cm_s"], v_pwr])
    # a design is a morphological optimum when no valid point of its length, height and spring
    # sweeps swims more than 2 % faster than it
    slows = lambda n: {g: bool(np.nanmax(np.where(sweeps[n][g]["valid"], sweeps[n][g]["speed_cm_s"], np.nan))
                               <= base[names.index(n)] * 1.02) for g in ("length", "height", "spring")}
    spread = {n: float(np.nanmax([np.nanmax(sweeps[n][g]["speed_cm_s"]) - np.nanmin(sweeps[n][g]["speed_cm_s"])
                                  for g in ("length", "height", "spring")])) for n in names}

    return dict(base_speed_cm_s=dict(zip(names, base.tolist())), pwr_slope_ratio=slope_ratio,
                control_sweep_min_cm_s=float(np.nanmin(ctrl_speeds)), control_sweep_max_cm_s=float(np.nanmax(ctrl_speeds)),
                pwr_sweep_low_mw=float(P_MAX * pwr.min() * 1e3), pwr_sweep_high_mw=float(P_MAX * pwr.max() * 1e3),
                morphology_slows_best_speed=slows("best_speed"), morphology_spread_cm_s=spread,
                morphology_slows_evolved_fastest=slows("evolved_fastest"), evolved_fastest_design=designs["evolved_fastest"],
                source=source, files=["summary.json", *files])


def one_at_a_time(names, speed, params, valid, k):
    """{design: {gene: dict(values, speed_cm_s, valid)}}: each design's sweep of each gene
    (``k`` points after the design itself) from the swept arrays [designs, 1 + 5 k]."""
    return {n: {g: dict(values=params[g][d, 1 + i * k:1 + (i + 1) * k], speed_cm_s=speed[d, 1 + i * k:1 + (i + 1) * k],
                        valid=valid[d, 1 + i * k:1 + (i + 1) * k])
                for i, g in enumerate(TABLE_5_1.names)} for d, n in enumerate(names)}


@figures("5.3")
def sweep_figures(data, cfg, out_dir: Path):
    """fig5_10_control_sweeps.png and fig5_11_morphology_sweeps.png."""
    names = [str(n) for n in data["designs"]]
    sweeps = one_at_a_time(names, data["speed_cm_s"], {g: data[f"param_{g}"] for g in TABLE_5_1.names},
                           data["valid"], int(cfg["points"]))
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5))
    for r, n in enumerate(("best_speed", "best_energy")):
        s = sweeps[n]
        axes[r, 0].plot(s["frequency"]["values"], s["frequency"]["speed_cm_s"], "o-")
        axes[r, 0].set_xlabel("frequency (Hz)")
        axes[r, 1].plot(s["pwr"]["values"], s["pwr"]["speed_cm_s"], "o-")
        axes[r, 1].set_xlabel("PWR (-)")
        top = axes[r, 1].secondary_xaxis("top", functions=(lambda x: x * P_MAX * 1e3, lambda y: y / (P_MAX * 1e3)))
        top.set_xlabel("mean power (mW)")
        for c in (0, 1):
            axes[r, c].set_ylabel(f"{n.replace('_', ' ')}: speed (cm/s)"), axes[r, c].grid(alpha=0.3)
    fig.suptitle("Fig 5.10: control sweeps (morphology fixed)")
    fig.tight_layout()
    fig.savefig(out_dir / "fig5_10_control_sweeps.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(2, 3, figsize=(11, 6.5))
    scale = dict(length=100, height=100, spring=1.0)
    label = dict(length="fin length (cm)", height="fin height (cm)", spring="spring (N m/rad)")
    for r, n in enumerate(("best_speed", "best_energy")):
        for c, g in enumerate(("length", "height", "spring")):
            s = sweeps[n][g]
            x, v, ok = s["values"] * scale[g], s["speed_cm_s"], s["valid"]
            axes[r, c].plot(x, v, "-", color="0.6")
            axes[r, c].plot(x[ok], v[ok], "o", label="length >= 3 height")
            axes[r, c].plot(x[~ok], v[~ok], "x", color="0.5", label="violates eq. 5.2")
            axes[r, c].axvline(TABLE_5_2[n][0][g] * scale[g], color="k", lw=0.8, ls="--")
            axes[r, c].set_xlabel(label[g]), axes[r, c].grid(alpha=0.3)
            if g == "spring":
                axes[r, c].set_xscale("log")
        axes[r, 0].set_ylabel(f"{n.replace('_', ' ')}: speed (cm/s)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Fig 5.11: morphology sweeps (control fixed; dashed = the design)")
    fig.tight_layout()
    fig.savefig(out_dir / "fig5_11_morphology_sweeps.png", dpi=110)
    plt.close(fig)
    return ["fig5_10_control_sweeps.png", "fig5_11_morphology_sweeps.png"]
