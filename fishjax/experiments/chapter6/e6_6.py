"""Experiment 6.6: speed vs tail frequency for several fin flexibilities (Fig. 6.14), and
the direct- / reverse-acting / switching classification the MFAC relies on."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import units
from .. import draw, figures, register
from ..common import pyplot
from .response import classify_response, speed_frequency_curve
from .speed_control import SIM, scenario_fish

FULL = dict(flexibilities=[50, 100, 150, 200, 400], f_min=0.25, f_max=3.5, points=27, duration=15.0,
            window_start=10.0, amplitude_deg=20.0, dt=SIM["dt"], segments=5, loop_segments=SIM["segments"])
QUICK = dict(FULL, flexibilities=[100, 200, 400], points=8, duration=6.0, window_start=3.0)


@register("6.6", "speed vs tail frequency for several flexibilities: direct / reverse acting (Fig. 6.14)",
          full=FULL, quick=QUICK, model=("fin", "mfac_fish_body", "simulink_servo"), cost_rank=30)
def speed_vs_frequency(cfg, out_dir: Path, key):
    """Open-loop sinusoid at 20 degrees; mean speed over the window of each swim; default
    fin length (7.6 cm); flexibility X % = 3.0 GPa / (X / 100). Curves for the
    ``segments``-segment fin (the verdicts) and for the ``loop_segments``-segment fin the
    closed-loop experiments use (fewer segments smooth the reverse-acting dips)."""
    import jax

    freqs = np.linspace(float(cfg["f_min"]), float(cfg["f_max"]), int(cfg["points"]))
    flex = [float(f) for f in cfg["flexibilities"]]
    models = [int(cfg["segments"]), int(cfg["loop_segments"])]
    curves = {}
    for n in models:
        for fl in flex:
            fish = jax.tree.map(lambda x: x[0], scenario_fish(fl, 100.0, n))
            v = speed_frequency_curve(fish, freqs, units.deg(float(cfg["amplitude_deg"])), float(cfg["duration"]),
                                      float(cfg["window_start"]), float(cfg["dt"]))
            curves[n, fl] = v / units.CM
    labels = {k: classify_response(freqs, v) for k, v in curves.items()}
    files = draw("6.6", dict(frequencies_hz=freqs, flexibility_pct=np.asarray(flex), segments=np.asarray(models),
                             speed_cm_s=np.asarray([[curves[n, fl] for fl in flex] for n in models])), cfg, out_dir)

    table = [dict(segments=n, flexibility_pct=fl, kind=labels[n, fl]["kind"],
                  switch_frequencies_hz=labels[n, fl]["switch_frequencies"], peak_speed_cm_s=float(curves[n, fl].max()),
                  peak_frequency_hz=float(freqs[np.argmax(curves[n, fl])]))
             for n in models for fl in flex]
    return dict(table=table, files=["summary.json", *files])


@figures("6.6")
def response_figures(data, cfg, out_dir: Path):
    """speed_vs_frequency.png: each fin's curve, labelled direct / reverse / switching."""
    freqs, flex, models = data["frequencies_hz"], [float(f) for f in data["flexibility_pct"]], \
        [int(n) for n in data["segments"]]
    curves = {(n, fl): data["speed_cm_s"][i, j] for i, n in enumerate(models) for j, fl in enumerate(flex)}
    labels = {k: classify_response(freqs, v) for k, v in curves.items()}
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, n in zip(axes, models):
        for fl in flex:
            lab = labels[n, fl]
            sw = ", ".join(f"{f:.2g}" for f in lab["switch_frequencies"])
            ax.plot(freqs, curves[n, fl], "o-", ms=3,
                    label=f"{fl:g} %: {lab['kind']}" + (f" at {sw} Hz" if sw else ""))
        ax.set_xlabel("tail frequency (Hz)")
        ax.set_title(f"{n}-segment fin", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("speed (cm/s)")
    fig.suptitle("6.6 speed vs frequency, 20 degrees (flexibility % of the 3.0 GPa fin's compliance)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out_dir / "speed_vs_frequency.png", dpi=120)
    plt.close(fig)
    return ["speed_vs_frequency.png"]
