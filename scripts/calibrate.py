"""Re-fit the model's calibrated constants, each by its written rule (docs/model.md).

    python scripts/calibrate.py            # every fit, prints a table, writes results/calibration.json
    python scripts/calibrate.py --only ch5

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

from fishjax import robots
from fishjax.batch import evaluate
from fishjax.control.signals import PWRSquareWave, Sinusoid
from fishjax.physics.model import ElectromagneticActuator
from fishjax.units import CM, DEG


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
    return best, float(measure(best))


def prototype():
    """Servo prototype: Table 3.1's 0.9 Hz speed, 3.02 cm/s = the best spring's speed at 30 deg
    (3.5's protocol: 15 s, last 10 s, dt 5 ms; spring 0..1.8e-2 N m/rad)."""
    springs = np.concatenate([[0.0], np.geomspace(1e-4, 1.8e-2, 24)])
    fishes = [robots.servo_prototype(3, stiffness=s) for s in springs]
    gait = [Sinusoid(amplitude=30 * DEG, frequency=0.9)]
    return fit(lambda c: best_speed(fishes, gait, c, duration=15.0, window_start=5.0, dt=5e-3), 3.02, 0.1, 5.0)


def mfac_fish():
    """Chapter-6 fish: top speed at the NCO's 20 deg over u in (0, 3.5] Hz = 15 cm/s (6.2.1),
    the default 7.6 cm, 3.0 GPa fin, 3 segments, dt 2 ms, 20 s swims (last 10 s)."""
    gaits = [Sinusoid(amplitude=20 * DEG, frequency=f) for f in np.arange(1.0, 3.51, 0.25)]
    fishes = [robots.mfac_fish(3)]
    return fit(lambda c: best_speed(fishes, gaits, c, duration=20.0, window_start=10.0, dt=2e-3), 15.0, 0.01, 1.0)


def chapter7_fish(max_amplitude_deg=55):
    """Chapter-7 fish: the base fin's best gait (amplitude <= ``max_amplitude_deg``, 1-3 Hz) =
    22 cm/s (7.1), 15 s swims (last 5 s), dt 2 ms. 55 deg: the primary reading (the loops run at
    the base system's amplitude); 20 deg: the other (the loops at chapter 6's NCO amplitude)."""
    amps = [a for a in range(20, 56, 5) if a <= max_amplitude_deg] or [max_amplitude_deg]
    gaits = [Sinusoid(amplitude=a * DEG, frequency=f) for a in amps for f in np.arange(1.0, 3.01, 0.25)]
    fishes = [robots.chapter7_fish()]
    return fit(lambda c: best_speed(fishes, gaits, c, duration=15.0, window_start=10.0, dt=2e-3), 22.0, 0.005, 0.5)


def electromagnetic_fish():
    """Chapter-5 fish: the Table 5.2 Best Speed design swims 8.6 cm/s (Table 5.3), 10 s, last 5 s, dt 1 ms."""
    from fishjax.experiments.chapter5.e5_3 import TABLE_5_2

    d, speed = TABLE_5_2["best_speed"]
    fishes = [robots.electromagnetic_fish(d["length"], d["height"], d["spring"], 3, min_aspect=0)]
    gait = [PWRSquareWave(d["frequency"], d["pwr"])]
    return fit(lambda c: best_speed(fishes, gait, c, duration=10.0, window_start=5.0, dt=1e-3), speed, 0.01, 2.0)


def swing_ms(rotor_inertia, length=3.4 * CM, height=1.0 * CM, spring=5e-5):
    """Full-voltage swing from rest to 95 % of the 38 deg stop (ms) of a chapter-5 fin."""
    act = ElectromagneticActuator(rotor_inertia=float(rotor_inertia))
    fish = robots.electromagnetic_fish(length, height, spring, 3, actuator=act, min_aspect=0)
    m = evaluate(fish, PWRSquareWave(0.5, 1.0), 0.3, dt=2.5e-4, record_dt=5e-4, window_start=0.0)
    h, t = np.asarray(m["record"]["hinge"]), np.asarray(m["record"]["t"])
    reached = h >= 0.95 * act.amplitude_limit
    return float(t[np.argmax(reached)] * 1e3) if reached.any() else np.inf


def rotor():
    """Rotor inertia: the converged fin's swing takes 50 ms (section 5.2's "lower limit of
    approximately 50 ms"; a 40 ms activation "is not enough time to rotate the caudal fin")."""
    return fit(lambda i: -swing_ms(i), -50.0, 1e-7, 3e-6)


FITS = {"ch3": ("prototype C_D", prototype), "ch5-rotor": ("rotor inertia (kg m^2)", rotor),
        "ch5": ("electromagnetic C_D", electromagnetic_fish), "ch6": ("MFAC fish C_D", mfac_fish),
        "ch7": ("chapter-7 C_D", chapter7_fish),
        "ch7-20deg": ("chapter-7 C_D, loops at 20 deg", lambda: chapter7_fish(20))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", choices=sorted(FITS), help="fits to run (default: all)")
    ap.add_argument("--out", default="results/calibration.json")
    args = ap.parse_args(argv)
    out = {}
    for key in args.only or FITS:
        name, fn = FITS[key]
        value, check = fn()
        out[key] = dict(constant=name, value=value, achieved=check)
        print(f"{key:10s} {name:26s} {value:.4g}   (achieves {check:.4g})", flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
