"""Experiment 3.6: evolved control at the prototype's fixed spring (Figs 3.10, 3.11)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ...units import to_deg
from .. import draw, figures, register
from ..common import pyplot
from . import EVOLVED_GAIT_DT, GA_FULL, GA_QUICK, PROTOTYPE_SPRING, SIM_QUICK, command_spectra, evolve_controllers

CONTROL_FULL = dict(GA_FULL, dt=EVOLVED_GAIT_DT, duration=15.0, window_start=5.0, spring=PROTOTYPE_SPRING, segments=3)
CONTROL_QUICK = dict(CONTROL_FULL, **GA_QUICK, **SIM_QUICK)


def plot_spectra(data, path, title):
    """Fig. 3.11: each kind's best command spectrum, and its command and hinge over time."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(10, 6))
    for j, kind in enumerate(("sinusoid", "mno")):
        f, a, fund = data[f"{kind}_spectrum_hz"], data[f"{kind}_spectrum_rad"], data[f"{kind}_fundamental_hz"]
        b = int(data[f"{kind}_best"])
        ax = axes[0, j]
        ax.plot(f, to_deg(a), "-")
        ax.axvline(fund[b], color="r", ls=":", label=f"fundamental {fund[b]:.2f} Hz")
        ax.axvline(1.26, color="k", ls="--", lw=0.8, label="dissertation 1.26 Hz")
        ax.set_xlim(0, min(20.0, f[-1])), ax.set_xlabel("frequency (Hz)"), ax.set_ylabel("amplitude (deg)")
        ax.set_title(f"{'ABCD'[j]}: best {kind} command, {data[f'{kind}_speed_cm_s'][b]:.2f} cm/s"), ax.legend(fontsize=7)
        ax = axes[1, j]
        t = data[f"{kind}_best_t"]
        ax.plot(t, to_deg(data[f"{kind}_best_command"]), "r--", lw=0.8, label="command")
        ax.plot(t, to_deg(data[f"{kind}_best_hinge"]), "b-", lw=1, label="hinge")
        ax.set_xlabel("time (s)"), ax.set_ylabel("angle (deg)"), ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_mno_boxes(data, path, title):
    """Fig. 3.10: boxplots of the best MNO parameters of each run."""
    plt = pyplot()
    names = [n for n in ("a", "b", "c", "tau", "T") if f"mno_{n}" in data]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.boxplot([data[f"mno_{k}"] for k in names])
    ax.set_xticks(range(1, len(names) + 1), names)
    ax.set_ylabel("value (tau, T in s)"), ax.set_ylim(0, 10), ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@register("3.6", "evolved control, fixed spring 1.8e-3 N m (Figs 3.10, 3.11)", full=CONTROL_FULL, quick=CONTROL_QUICK,
          model=("fin", "servo_prototype_body", "chapter3_servo"), cost_rank=100)
def evolved_control(cfg, out_dir: Path, key):
    """Two GAs at the prototype spring (1.8e-3 N m): a sinusoid (amplitude in [0, 720]
    degrees, frequency in [0, 20] Hz, no bias) and a Matsuoka oscillator (a, b, c in
    [0, 10], tau, T in [0.01, 10] s). Fitness = mean speed after the 5 s start-up of a
    15 s swim. Fig. 3.11: amplitude spectra of the best commands (FFT of the record)."""
    runs = evolve_controllers(cfg, out_dir, key, with_spring=False)
    spectra = command_spectra(runs, cfg)
    sin, mno = runs["sinusoid"][0], runs["mno"][0]
    data = {f"{k}_{n}": v for k, (ev, _) in runs.items() for n, v in ev.params.items()}
    data.update({f"{k}_speed_cm_s": ev.fitness * 100 for k, (ev, _) in runs.items()})
    data.update({f"{k}_fundamental_hz": spectra[k][2] for k in spectra})
    data.update({f"{k}_spectrum_hz": spectra[k][0] for k in spectra})
    data.update({f"{k}_spectrum_rad": spectra[k][1] for k in spectra})
    for k, (ev, m) in runs.items():
        data[f"{k}_best"] = ev.best
        data.update({f"{k}_best_{n}": np.asarray(m["record"][n][ev.best]) for n in ("t", "command", "hinge")})
    files = draw("3.6", data, cfg, out_dir)

    return dict(
        sinusoid=dict(amplitude_deg=to_deg(sin.params["amplitude"]).tolist(), frequency_hz=sin.params["frequency"].tolist(),
                      speed_cm_s=(sin.fitness * 100).tolist()),
        mno={**{k: v.tolist() for k, v in mno.params.items()}, "speed_cm_s": (mno.fitness * 100).tolist(),
             "fundamental_hz": spectra["mno"][2].tolist()},
        files=["summary.json", *files],
    )


@figures("3.6")
def control_figures(data, cfg, out_dir: Path):
    """control_spectra.png (Fig. 3.11) and mno_parameters.png (Fig. 3.10)."""
    tag = f"{cfg['runs']} runs x pop {cfg['population']} x {cfg['generations']} gens"
    plot_spectra(data, out_dir / "control_spectra.png", f"3.6 evolved control at s = {cfg['spring']:g} N m: {tag}")
    plot_mno_boxes(data, out_dir / "mno_parameters.png", f"3.6 best MNO parameters ({tag})")
    return ["control_spectra.png", "mno_parameters.png"]
