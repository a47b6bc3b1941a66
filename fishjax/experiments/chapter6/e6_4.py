"""Experiment 6.4: adaptation ranges of the best 9-evaluation controller: sweeps over fin
length and over flexibility with the other fixed (section 6.4: 60-137 % and 90-160 %)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...modes import contiguous_span
from ...units import CM
from .. import draw, figures, register
from ..common import pyplot
from .speed_control import DE_QUICK, DE_SEARCH, TABLE_6_2, evolved_controller, run_controllers

FULL = dict(DE_QUICK, duration=60.0, lengths=list(np.arange(40.0, 182.5, 2.5)),
            flexibilities=list(np.arange(40.0, 305.0, 5.0)), tolerance=1.5)
QUICK = dict(DE_QUICK, lengths=[60.0, 80.0, 100.0, 120.0, 140.0], flexibilities=[50.0, 100.0, 150.0, 200.0],
             tolerance=1.5)


def contiguous_range(x, mae, limit):
    """Largest interval of x around 100 % where mae <= limit (NaN counts as failing)."""
    x, ok = np.asarray(x, float), np.asarray(mae, float) <= limit
    i0 = int(np.argmin(np.abs(x - 100.0)))
    if not ok[i0]:
        return float("nan"), float("nan")
    lo, hi = contiguous_span(ok, i0)
    return float(x[lo]), float(x[hi])


@register("6.4", "adaptation-range sweeps of the best 9-evaluation MFAC over fin length and flexibility",
          full=FULL, quick=QUICK, requires=("6.3",),
          model=("fin", "mfac_fish_body", "simulink_servo", "mfac"), cost_rank=0)
def adaptation_ranges(cfg, out_dir: Path, key):
    """The controller comes from 6.3 (``../6.3/controller.json``; else a DE run here with
    this config's DE settings). A fin is 'within range' while its MAE stays below
    ``tolerance`` x the default-fin MAE (the dissertation's 'noticeable increase in the
    error'); the range is the contiguous interval around 100 %."""
    params, state, how = evolved_controller(cfg, out_dir, key, "6.3", TABLE_6_2)
    lengths, flex = [float(v) for v in cfg["lengths"]], [float(v) for v in cfg["flexibilities"]]
    scen = [(100.0, l) for l in lengths] + [(f, 100.0) for f in flex] + [(100.0, 100.0)]
    out = run_controllers(params, state, scen, "ch6", float(cfg["duration"]), dt=float(cfg["dt"]),
                          segments=int(cfg["segments"]))
    mae = out["mae"][0] / CM
    mae_len, mae_flex, base = mae[: len(lengths)], mae[len(lengths) : -1], float(mae[-1])
    limit = float(cfg["tolerance"]) * base
    len_range, flex_range = contiguous_range(lengths, mae_len, limit), contiguous_range(flex, mae_flex, limit)
    files = draw("6.4", dict(lengths_pct=lengths, flexibilities_pct=flex, mae_length_cm_s=mae_len,
                             mae_flexibility_cm_s=mae_flex, default_mae_cm_s=base, limit_cm_s=limit,
                             controller=np.asarray(how)), cfg, out_dir)

    unused = list(DE_SEARCH) if how.startswith("read") else []  # the 6.3 run's own scale: sources
    return dict(unused_settings=unused, length_range_pct=len_range, flexibility_range_pct=flex_range, default_mae_cm_s=base,
                controller=how,
                files=["summary.json", *files])


@figures("6.4")
def range_figures(data, cfg, out_dir: Path):
    """adaptation_ranges.png: MAE over the length and flexibility sweeps, the ranges."""
    lengths, flex = data["lengths_pct"], data["flexibilities_pct"]
    mae_len, mae_flex, limit, how = data["mae_length_cm_s"], data["mae_flexibility_cm_s"], float(data["limit_cm_s"]), \
        str(data["controller"])
    len_range, flex_range = contiguous_range(lengths, mae_len, limit), contiguous_range(flex, mae_flex, limit)
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, x, m, rng, ref, lab in ((a1, lengths, mae_len, len_range, (60, 137), "fin length (% of 7.6 cm)"),
                                    (a2, flex, mae_flex, flex_range, (90, 160), "flexibility (% of default)")):
        ax.plot(x, m, "o-", ms=3, label="best 9-evaluation MFAC")
        ax.axhline(limit, color="r", ls=":", label=f"{cfg['tolerance']:g} x default MAE")
        ax.axvspan(*ref, color="k", alpha=0.08, label=f"dissertation {ref[0]}-{ref[1]} %")
        if np.isfinite(rng[0]):
            ax.axvspan(*rng, color="tab:green", alpha=0.15, label=f"fishjax {rng[0]:g}-{rng[1]:g} %")
        ax.set_xlabel(lab), ax.grid(alpha=0.3), ax.legend(fontsize=7)
    a1.set_ylabel("MAE (cm/s)"), a1.set_yscale("log")
    fig.suptitle("6.4 adaptation ranges (controller " + how + ")", fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "adaptation_ranges.png", dpi=120)
    plt.close(fig)
    return ["adaptation_ranges.png"]
