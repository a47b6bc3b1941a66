"""Experiment 6.1: MFAC with the typical parameters of Table 6.1 (Fig. 6.5), beside a PID
tuned on the same fin and reference."""
from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from ...control.mfac import MFACParams
from ...control.pid import pid_init
from ...units import CM
from .. import draw, figures, register
from ..common import pyplot
from .speed_control import SIM, initial_state, pid_baseline, plot_tracking, run_controllers

FULL = dict(duration=60.0, **SIM)
QUICK = dict(FULL, duration=10.0)


@register("6.1", "MFAC with typical parameters tracking the chapter-6 reference (Fig. 6.5)", full=FULL, quick=QUICK,
          model=("fin", "mfac_fish_body", "simulink_servo", "mfac"), cost_rank=40)
def typical_parameters(cfg, out_dir: Path, key):
    """Typical values T_s 0.1 s, e_b 15 cm/s, N 3, K_c 1.0, eta 0.8 on the default fin
    (7.6 cm, 3.0 GPa); initial weights U(-0.1, 0.1) from ``key``. 'Poor tracking' is judged
    by the absolute tracking level of ``fishjax.verdicts``; a PID tuned by grid search on
    the same fin and reference is shown beside it."""
    duration, segs = float(cfg["duration"]), int(cfg["segments"])
    params = jax.tree.map(lambda x: x[None], MFACParams.typical())
    out = run_controllers(params, initial_state(key, params), [(100, 100)], "ch6", duration,
                          dt=float(cfg["dt"]), segments=segs)
    pid, pid_mae = pid_baseline(duration, segments=segs)
    pid_out = run_controllers(pid, jax.vmap(pid_init)(pid), [(100, 100)], "ch6", duration, kind="pid",
                              dt=float(cfg["dt"]), segments=segs)
    mae = float(out["mae"][0, 0]) / CM
    pid_mae = float(pid_out["mae"][0, 0]) / CM
    rec = {k: v[0, 0] for k, v in out["record"].items()}
    files = draw("6.1", dict(mae_cm_s=mae, pid_mae_cm_s=pid_mae, pid_k_p=np.asarray(pid.k_p), pid_k_i=np.asarray(pid.k_i),
                             **{f"record_{k}": v for k, v in rec.items()},
                             **{f"pid_record_{k}": v[0, 0] for k, v in pid_out["record"].items()}), cfg, out_dir)

    return dict(
        mae_cm_s=mae, pid_mae_cm_s=pid_mae, pid_gains=dict(k_p=float(pid.k_p[0]), k_i=float(pid.k_i[0])),
        files=["summary.json", *files],
    )



@figures("6.1")
def typical_figures(data, cfg, out_dir: Path):
    """typical_tracking.png: the typical MFAC tracking the chapter-6 reference."""
    rec = {k[len("record_"):]: v for k, v in data.items() if k.startswith("record_")}
    mae, pid_mae = float(data["mae_cm_s"]), float(data["pid_mae_cm_s"])
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True, gridspec_kw=dict(height_ratios=[3, 1]))
    plot_tracking(axes, rec, f"6.1 typical MFAC: MAE {mae:.2f} cm/s (tuned PID {pid_mae:.2f} cm/s)")
    fig.tight_layout()
    fig.savefig(out_dir / "typical_tracking.png", dpi=120)
    plt.close(fig)
    return ["typical_tracking.png"]