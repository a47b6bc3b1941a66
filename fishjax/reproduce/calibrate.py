"""Re-fit the model's calibrated constants (``fishjax.readings.CALIBRATED``), each by its
written rule (docs/model.md), under the current readings.

    fishjax calibrate                       # every fit: a table and results/calibration.json
    fishjax calibrate --only rotor_inertia
    FISHJAX_READINGS=servo_rate_limit=1.97 fishjax calibrate   # the fits of another reading

(``python scripts/calibrate.py`` takes the same arguments.)

Each body has one drag coefficient fitted on one number of the dissertation (every other
number is held out and judged); the electromagnetic actuator's rotor inertia is fitted on the
50 ms swing of section 5.2. A fit is a grid of candidate values evaluated in one batched call
per candidate set, then a log-linear interpolation of the crossing, refined once on a finer
grid around it. The constants in ``fishjax/robots.py`` and ``physics/model.py`` are the values
this prints (rounded); rerun it whenever the model changes.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import readings, robots
from ..control.signals import PWRSquareWave, Sinusoid
from ..loops.swim import evaluate
from ..physics.model import ElectromagneticActuator
from ..units import CM, DEG


def _stack(items):
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *items)


def _with_drag(fish, c_d):
    return dataclasses.replace(fish, body=dataclasses.replace(fish.body, drag_coefficient=float(c_d)))


def best_speed(fishes, gaits, c_d, **swim):
    """Max over ``gaits`` (controllers) and ``fishes`` of the speed (cm/s) at drag ``c_d``."""
    pairs = [(_with_drag(f, c_d), g) for f in fishes for g in gaits]
    fish, ctrl = _stack([p[0] for p in pairs]), _stack([p[1] for p in pairs])
    m = evaluate(fish, ctrl, **swim)
    v = np.where(np.asarray(m["feasible"]), np.asarray(m["speed"]), np.nan) / CM
    return float(np.nanmax(v))


def fit(measure, target, low, high, points=7, rounds=3):
    """The value of a monotone ``measure`` (decreasing in its argument) that gives ``target``:
    log grid on [low, high], interpolate the crossing, refine on a grid 4x narrower."""
    for _ in range(rounds):
        grid = np.geomspace(low, high, points)
        values = np.array([measure(x) for x in grid])
        above = values >= target
        if above.all() or not above.any():
            raise RuntimeError(f"target {target} outside [{values.min():.3g}, {values.max():.3g}] on [{low:.3g}, {high:.3g}]")
        i = int(np.argmin(above)) - 1  # last grid point above the target
        x0, x1, v0, v1 = np.log(grid[i]), np.log(grid[i + 1]), values[i], values[i + 1]
        best = float(np.exp(x0 + (target - v0) * (x1 - x0) / (v1 - v0)))
        low, high = grid[i], grid[i + 1]
    return best


def prototype_speed(c_d):
    """Servo prototype: the best spring's speed (cm/s) at 0.9 Hz, 30 deg (3.5's protocol: 15 s,
    last 10 s, dt 5 ms; spring 0..1.8e-2 N m/rad). Target: Table 3.1's 3.02 cm/s."""
    springs = np.concatenate([[0.0], np.geomspace(1e-4, 1.8e-2, 24)])
    fishes = [robots.servo_prototype(3, stiffness=s) for s in springs]
    return best_speed(fishes, [Sinusoid(amplitude=30 * DEG, frequency=0.9)], c_d, duration=15.0, window_start=5.0,
                      dt=5e-3)


def mfac_speed(c_d):
    """Chapter-6 fish: top speed (cm/s) at the NCO's 20 deg over u in 1..3.5 Hz, the default
    7.6 cm, 3.0 GPa fin, 3 segments, dt 2 ms, 20 s swims (last 10 s). Target: 15 cm/s (6.2.1)."""
    gaits = [Sinusoid(amplitude=20 * DEG, frequency=f) for f in np.arange(1.0, 3.51, 0.25)]
    return best_speed([robots.mfac_fish(3)], gaits, c_d, duration=20.0, window_start=10.0, dt=2e-3)


def chapter7_speed(c_d):
    """Chapter-7 fish: the base fin's best gait (cm/s; amplitude <= the loop amplitude reading,
    1-3 Hz), 15 s swims (last 5 s), dt 2 ms. Target: 7.1's ~22 cm/s."""
    top = readings.get("chapter7_amplitude_deg")
    amps = [a for a in range(20, 56, 5) if a <= top] or [top]
    gaits = [Sinusoid(amplitude=a * DEG, frequency=f) for a in amps for f in np.arange(1.0, 3.01, 0.25)]
    return best_speed([robots.chapter7_fish()], gaits, c_d, duration=15.0, window_start=10.0, dt=2e-3)


def electromagnetic_speed(c_d):
    """Chapter-5 fish: the Table 5.2 Best Speed design's speed (cm/s), 10 s, last 5 s, dt 1 ms.
    Target: Table 5.3's 8.6 cm/s."""
    from ..experiments.chapter5.e5_3 import TABLE_5_2

    d, _ = TABLE_5_2["best_speed"]
    fish = robots.electromagnetic_fish(d["length"], d["height"], d["spring"], 3, min_aspect=0)
    return best_speed([fish], [PWRSquareWave(d["frequency"], d["pwr"])], c_d, duration=10.0, window_start=5.0, dt=1e-3)


def stroke_pulse_ms(rotor_inertia, length=3.4 * CM, height=1.0 * CM, spring=5e-5, frequency=5.0):
    """The shortest coil activation (ms, to 1 ms) that completes a stroke, i.e. takes the
    hinge to 95 % of the 38 deg stop, in steady driving at 5 Hz (PWR 0.20-1.00; 2 s swims,
    last 1 s, 0.25 ms steps) of a chapter-5 fin (the converged 3.4 x 1 cm one). Target: section
    5.2's "lower limit of approximately 50 ms", at the 5 Hz where the text says a 40 ms
    activation (PWR 0.4) "is not enough time to rotate the caudal fin"."""
    act = ElectromagneticActuator(rotor_inertia=float(rotor_inertia))
    pwr = np.round(np.arange(0.20, 1.0001, 2e-3 * frequency), 4)  # activation pwr / (2 f) in 1 ms steps
    n = len(pwr)
    fish = robots.electromagnetic_fish(np.full(n, length), np.full(n, height), np.full(n, spring), 3, actuator=act,
                                       min_aspect=0)
    m = evaluate(fish, PWRSquareWave(np.full(n, frequency), pwr), 2.0, dt=2.5e-4, record_dt=5e-4, window_start=1.0)
    h = np.abs(np.asarray(m["record"]["hinge"]))[:, np.asarray(m["record"]["t"][0]) >= 1.0].max(axis=1)
    stroke = h >= 0.95 * act.amplitude_limit
    return round(float(pwr[np.argmax(stroke)] / (2 * frequency) * 1e3), 3) if stroke.any() else np.inf


def max_power_mw(_=None):
    """Chapter 4's MAX_POWER (mW) by its rule (``e4_1.reference_power``, docs/chapter4.md): a
    measurement under the current readings, not a fit."""
    from ..experiments.chapter4.e4_1 import reference_power

    return reference_power() * 1e3


#: ``readings.CALIBRATED`` name -> (measure of the constant, target, search range; None: the
#: measure is the value), in dependency order: the rotor before the chapter-5 drag, the
#: prototype drag before MAX_POWER (which swims the prototype body).
FITS = {"prototype_drag": (prototype_speed, 3.02, (0.1, 5.0)),
        "rotor_inertia": (lambda i: -stroke_pulse_ms(i), -50.0, (1e-7, 1e-5)),
        "electromagnetic_drag": (electromagnetic_speed, 8.6, (0.01, 2.0)),
        "mfac_drag": (mfac_speed, 15.0, (0.01, 1.0)),
        "chapter7_drag": (chapter7_speed, 22.0, (0.005, 0.5)),
        "max_power_mw": (max_power_mw, None, None)}


def fit_all(only=None, echo=print) -> dict:
    """Every fit (or ``only`` these) under the current readings, each one using those before it:
    {name: (value rounded to 3 significant digits, what that value gives)}."""
    out = {}
    for name in only or FITS:
        measure, target, box = FITS[name]
        with readings.use(**{k: v for k, (v, _) in out.items()}):
            value = measure() if target is None else float(f"{fit(measure, target, *box):.3g}")
            achieved = value if target is None else measure(value)
        out[name] = (value, achieved)
        echo(f"{name:22s} {value:.4g}   (gives {abs(achieved):.4g}; default {readings.CALIBRATED[name]:.4g})")
    return out


def main(argv=None, prog=None):
    ap = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", choices=list(FITS), help="fits to run (default: all)")
    ap.add_argument("--out", default="results/calibration.json")
    args = ap.parse_args(argv)
    out = fit_all(args.only, echo=lambda line: print(line, flush=True))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(dict(readings=readings.current(),
                                              fits={k: dict(value=v, achieved=a) for k, (v, a) in out.items()}), indent=1))
