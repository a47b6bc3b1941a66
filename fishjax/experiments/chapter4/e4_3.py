"""Experiment 4.3: energy per metre (eq. 4.9) picks a front design.

``P_total = t_1m * P_average`` with t_1m = 1 m / mean speed and P_average the mean shaft
power of the design's control pattern (the 4.1 total power), i.e. joules per metre. Read from
4.1's sibling directory when present (same settings), else a run of our own. The
dissertation finds the middle of the front best and the fast, inefficient tail worst.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...units import MW
from .. import draw, figures, register
from ..common import pyplot
from .e4_1 import NSGA_FULL, NSGA_QUICK, load_or_run


def energy_per_metre(speed, power):
    """Eq. 4.9: J/m from mean speed (m/s) and mean power (W); NaN where speed <= 0."""
    speed, power = np.asarray(speed, float), np.asarray(power, float)
    return np.where(speed > 0, power / np.where(speed > 0, speed, 1.0), np.nan)


@register("4.3", "energy per metre (eq. 4.9) along the front", full=NSGA_FULL, quick=NSGA_QUICK, requires=("4.1",),
          model=("fin", "servo_prototype_body", "simulink_servo", "max_power"), cost_rank=0)
def energy_pick(cfg, out_dir: Path, key):
    """Rank the combined front by eq. 4.9; position 0 = slowest (most efficient) end, 1 = fastest."""
    data, source = load_or_run(cfg, out_dir, key, "4.3")
    f, c = data["combined_objectives"], data["combined_constraints"]  # sorted by speed
    speed, eff = f[:, 0], f[:, 1]
    power = (c[:, 1] + 1.0) * float(cfg["max_power_mw"]) * MW  # W, from eq. 4.2's g = P / MAX - 1
    jpm = energy_per_metre(speed, power)
    n = len(speed)
    pos = np.arange(n) / max(n - 1, 1)
    best = int(np.nanargmin(jpm)) if np.isfinite(jpm).any() else -1
    worst = int(np.nanargmax(jpm)) if np.isfinite(jpm).any() else -1
    files = draw("4.3", dict(source=np.asarray(source), speed_cm_s=speed * 100, efficiency_pct=eff * 100,
                             power_mw=power / MW, energy_j_per_m=jpm, front_position=pos, best=best, worst=worst),
                 cfg, out_dir)

    b = float(pos[best]) if best >= 0 else float("nan")
    w = float(pos[worst]) if worst >= 0 else float("nan")
    return dict(source=source, front_size=n, best_position=b, worst_position=w,
                best=dict(speed_cm_s=float(speed[best] * 100), efficiency_pct=float(eff[best] * 100),
                          power_mw=float(power[best] / MW), energy_j_per_m=float(jpm[best])) if best >= 0 else None,
                energy_j_per_m=[float(x) for x in jpm],
                files=["summary.json", *files])


@figures("4.3")
def energy_figures(data, cfg, out_dir: Path):
    """fig4_energy_per_metre.png: the front coloured by eq. 4.9 and J/m along it."""
    speed, eff, jpm, pos = data["speed_cm_s"] / 100, data["efficiency_pct"] / 100, data["energy_j_per_m"], \
        data["front_position"]
    best = int(data["best"])
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    sc = a1.scatter(speed * 100, eff * 100, c=jpm, cmap="viridis_r", s=18)
    if best >= 0:
        a1.plot(speed[best] * 100, eff[best] * 100, "r*", ms=12, label="lowest J/m")
        a1.legend(fontsize=7)
    fig.colorbar(sc, ax=a1, label="energy per metre (J/m)")
    a1.set_xlabel("speed (cm/s)"), a1.set_ylabel("efficiency (%)"), a1.grid(alpha=0.3)
    a2.plot(pos, jpm, "o-", ms=3)
    a2.set_xlabel("position along the front (0 = most efficient, 1 = fastest)"), a2.set_ylabel("J/m")
    a2.grid(alpha=0.3)
    fig.suptitle("4.3: eq. 4.9, energy to swim 1 m along the combined front", fontsize=9)
    fig.tight_layout(), fig.savefig(out_dir / "fig4_energy_per_metre.png", dpi=120), plt.close(fig)
    return ["fig4_energy_per_metre.png"]
