"""Experiment 4.2: what the combined front says about design (Figs 4.8, 4.9).

Reads 4.1's fronts from the sibling directory (``<out>/../4.1`` or ``4.1-quick``, same
settings) when present, else runs the NSGA-II itself with the same settings. Claims
checked: front fin lengths 6-12 cm with speed rising and efficiency falling in length;
length:height near 3:1 (median 3.2); flexible fins (scaled modulus near 0); amplitude
high and frequency low (scaled); the best solutions use all the power allowed.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...units import GPA
from .. import draw, figures, register
from ..common import pyplot
from .e4_1 import NSGA_FULL, NSGA_QUICK, TABLE_4_1, decode_np, load_or_run


def _slope(x, y):
    """Least-squares slope of y on x (NaN for fewer than 2 distinct x)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2 or np.ptp(x[ok]) == 0:
        return float("nan")
    return float(np.polyfit(x[ok], y[ok], 1)[0])


@register("4.2", "front analysis: fin length, aspect, flexibility, amplitude vs frequency, power (Figs 4.8, 4.9)",
          full=NSGA_FULL, quick=NSGA_QUICK, requires=("4.1",),
          model=("fin", "servo_prototype_body", "simulink_servo", "max_power"), cost_rank=0)
def front_analysis(cfg, out_dir: Path, key):
    """Scaled genes and objectives of the combined front (4.1's, or a run of our own)."""
    data, source = load_or_run(cfg, out_dir, key, "4.2")
    g, f, c = data["combined_genomes"], data["combined_objectives"], data["combined_constraints"]
    p = decode_np(g)
    length_cm, ratio = p["length"] * 100, p["length"] / p["height"]
    speed, eff = f[:, 0] * 100, f[:, 1] * 100
    power_use = c[:, 1] + 1.0  # power / MAX_POWER
    scaled = {k: np.asarray(g[:, i], float) for i, k in enumerate(TABLE_4_1.names)}
    files = draw("4.2", dict(source=np.asarray(source), genes=np.asarray(TABLE_4_1.names), scaled=g,
                             length_cm=length_cm, height_cm=p["height"] * 100, modulus_gpa=p["modulus"] / GPA,
                             damping_n_m_s=p["damping"], amplitude_rad=p["amplitude"], frequency_hz=p["frequency"],
                             speed_cm_s=speed, efficiency_pct=eff, power_fraction=power_use,
                             length_height_ratio=ratio), cfg, out_dir)

    med = lambda x: float(np.median(x)) if len(x) else float("nan")
    lo, hi = (float(length_cm.min()), float(length_cm.max())) if len(g) else (np.nan, np.nan)
    slope_v, slope_e = _slope(length_cm, speed), _slope(length_cm, eff)
    return dict(source=source, front_size=int(len(g)), front_length_cm=[lo, hi],
                slope_speed_per_length=slope_v, slope_efficiency_per_length=slope_e,
                scaled_median={k: med(v) for k, v in scaled.items()},
                median_length_cm=med(length_cm), median_ratio=med(ratio), mean_ratio=float(np.mean(ratio)) if len(g) else float("nan"),
                median_power_fraction=med(power_use), median_modulus_gpa=med(p["modulus"] / GPA),
                files=["summary.json", *files])


@figures("4.2")
def front_analysis_figures(data, cfg, out_dir: Path):
    """fig4_8_length.png (length vs the objectives) and fig4_9_scaled.png (the scaled genes)."""
    length_cm, speed, eff, g = data["length_cm"], data["speed_cm_s"], data["efficiency_pct"], data["scaled"]
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(5.5, 6), sharex=True)
    for ax, y, lab in ((a1, speed, "speed (cm/s)"), (a2, eff, "efficiency (%)")):
        ax.plot(length_cm, y, "o", ms=4)
        if len(y) > 1 and np.ptp(length_cm) > 0:
            k, b = np.polyfit(length_cm, y, 1)
            xs = np.linspace(length_cm.min(), length_cm.max(), 2)
            ax.plot(xs, k * xs + b, "-", color="tab:orange", label=f"fit: {k:+.3g} per cm")
            ax.legend(fontsize=7)
        ax.set_ylabel(lab), ax.grid(alpha=0.3)
    a2.set_xlabel("fin length (cm)")
    a1.set_title("Fig 4.8: fin length vs the objectives (combined front)", fontsize=9)
    fig.tight_layout(), fig.savefig(out_dir / "fig4_8_length.png", dpi=120), plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4))
    names = [str(n) for n in data["genes"]]
    for row in g:
        ax.plot(range(len(names)), row, "-o", ms=3, alpha=0.5)
    ax.set_xticks(range(len(names)), names), ax.set_ylim(-0.05, 1.05), ax.set_ylabel("scaled value (0-1)")
    ax.set_title(f"Fig 4.9: scaled genes of the {len(g)} front designs (damping log-scaled)", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout(), fig.savefig(out_dir / "fig4_9_scaled.png", dpi=120), plt.close(fig)
    return ["fig4_8_length.png", "fig4_9_scaled.png"]
