"""Experiment 3.1: the 'mathematical model' -- massless fin, body anchored (Fig. 3.4)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import robots, validate
from ...loops.swim import evaluate
from ...units import GPA
from .. import draw, figures, register
from ..common import plot_speed_vs_modulus, setting
from . import SIM_QUICK, sinusoid

MODEL_FULL = dict(points=101, e_max_gpa=5.0, duration=10.0, window_start=5.0, dt=1e-3, record_dt=0.05,
                  frequency_hz=0.9, amplitude_deg=30.0, segments=3)
MODEL_QUICK = dict(MODEL_FULL, points=41,  # the peak near 0.8 GPa is ~0.5 GPa wide
                    **{k: SIM_QUICK[k] for k in ("duration", "window_start", "dt")})


def thrust_speed(thrust, body):
    """Speed at which the body's drag 1/2 rho S C_D v^2 balances a mean thrust (N), m/s;
    0 for a non-positive thrust."""
    t = np.maximum(np.asarray(thrust, float), 0.0)
    return np.sqrt(2.0 * t / (body.water_density * body.wetted_area * body.drag_coefficient))


@register("3.1", "mathematical model: anchored body, massless fin, speed vs E (Fig. 3.4)", full=MODEL_FULL,
          quick=MODEL_QUICK, model=("fin", "servo_prototype_body", "chapter3_servo"), cost_rank=10)
def mathematical_model(cfg, out_dir: Path, key):
    """Sweep E over (0, e_max] with the body held fixed (``anchored=True``) and a massless
    fin (density 0): Wang's model of section 3.2.1 ignores the body and the fin's mass.
    Its 'predicted velocity' is read as the speed at which the prototype body's drag
    balances the mean thrust (``thrust_speed``); no search (``key`` unused)."""
    del key
    segs, n = int(cfg["segments"]), int(cfg["points"])
    e_max = setting(cfg, "e_max_gpa", validate.positive("GPa"))
    moduli = np.linspace(0.0, e_max, n + 1)[1:]  # GPa; E = 0 is a free hinge
    fish = robots.servo_prototype(segs, modulus=moduli * GPA, density=0.0)
    ctrl = sinusoid({}, amplitude=np.deg2rad(cfg["amplitude_deg"]), frequency=cfg["frequency_hz"])
    m = evaluate(fish, ctrl, float(cfg["duration"]), window_start=float(cfg["window_start"]), dt=float(cfg["dt"]),
                 record_dt=float(cfg["record_dt"]), anchored=True)
    thrust = np.asarray(m["thrust"], float)
    ok = np.asarray(m["feasible"], bool)
    if not ok.all():
        raise RuntimeError(f"anchored model diverged at E = {moduli[~ok]} GPa; lower dt={cfg['dt']}")
    v = thrust_speed(thrust, fish.body) * 100  # cm/s
    k = int(np.argmax(v))
    files = draw("3.1", dict(modulus_gpa=moduli, thrust_n=thrust, speed_cm_s=v), cfg, out_dir)
    return dict(
        peak_modulus_gpa=float(moduli[k]), peak_speed_cm_s=float(v[k]), peak_thrust_n=float(thrust[k]),
        speed_conversion="v = sqrt(2 T / (rho S C_D)) with the prototype body's S and C_D",
        files=["summary.json", *files],
    )


@figures("3.1")
def model_figures(data, cfg, out_dir: Path):
    """model_speed_vs_modulus.png: the drag-balance speed over E and its peak (Fig. 3.4)."""
    moduli, v = data["modulus_gpa"], data["speed_cm_s"]
    k = int(np.argmax(v))
    plot_speed_vs_modulus(
        out_dir / "model_speed_vs_modulus.png",
        [(moduli, v, "-", dict(label="fishjax: drag-balance speed of the mean thrust")),
         (moduli[k], v[k], "r*", dict(ms=10, label=f"peak {v[k]:.2f} cm/s at {moduli[k]:.2f} GPa"))],
        (0.9, 5.1, "dissertation peak 5.1 cm/s, 0.9 GPa"),
        f"3.1 anchored, massless fin: {cfg['frequency_hz']:g} Hz, {cfg['amplitude_deg']:g} deg",
        ylabel="predicted speed (cm/s)")
    return ["model_speed_vs_modulus.png"]
