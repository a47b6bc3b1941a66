"""Quick reproduction: speed vs Young's modulus of the chapter-3 prototype (Figs 3.4-3.6).

The 8.0 x 2.5 x 0.1 cm fin at 0.9 Hz and 30 degrees, 10 s swims (mean speed over the last
5 s), every modulus in one batched call. Prints a table, marks the optimum, writes
``results/quickstart/speed_vs_modulus.png`` and ``.json``.

    python scripts/quickstart.py [--segments 3] [--points 41] [--out results/quickstart]
"""
import argparse
import json
import time
from pathlib import Path

import fishjax as fj  # before jax: exposes all CPU cores as devices

# isort: split

import jax.numpy as jnp
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

DISSERTATION = {"simulator": (1.9, 1.4), "mathematical model": (0.9, 5.1), "physical": (1.5, 3.7)}  # GPa, cm/s


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, default=3, help="fin segments (the chapter-3 simulator used 3)")
    ap.add_argument("--points", type=int, default=41, help="moduli in the sweep")
    ap.add_argument("--out", default="results/quickstart")
    args = ap.parse_args()
    moduli = np.geomspace(0.05, 20.0, args.points)  # GPa
    fish = fj.robots.servo_prototype(args.segments, modulus=jnp.asarray(moduli * 1e9))
    ctrl = fj.Sinusoid(amplitude=fj.units.deg(30.0), frequency=0.9)
    t0 = time.time()
    m = fj.evaluate(fish, ctrl, duration=10.0)
    speed = np.asarray(m["speed"]) * 100  # cm/s
    wall = time.time() - t0
    best = int(np.nanargmax(speed))
    stiffness = np.asarray(fj.spring_coefficient(moduli * 1e9, 0.08, 0.025))

    print(f"Chapter-3 prototype, {args.segments}-segment 8.0 x 2.5 cm fin, 30 deg at 0.9 Hz, 10 s swims")
    print(f"{'E (GPa)':>9} {'s (N m/rad)':>12} {'speed (cm/s)':>13} {'efficiency':>11}")
    for i in range(0, len(moduli), max(1, len(moduli) // 20)) if len(moduli) > 25 else range(len(moduli)):
        mark = "  <- optimum" if i == best else ""
        print(f"{moduli[i]:9.3f} {stiffness[i]:12.3e} {speed[i]:13.3f} {float(m['efficiency'][i]):11.3f}{mark}")
    if len(moduli) > 25 and best % max(1, len(moduli) // 20):
        print(f"{moduli[best]:9.3f} {stiffness[best]:12.3e} {speed[best]:13.3f} {float(m['efficiency'][best]):11.3f}  <- optimum")
    print(f"optimum: {speed[best]:.2f} cm/s at E = {moduli[best]:.2f} GPa (s = {stiffness[best]:.2e} N m/rad)")
    print("dissertation: simulator 1.4 cm/s at 1.9 GPa (Fig. 3.5); model 5.1 cm/s at 0.9 GPa (Fig. 3.4); "
          "robot 3.7 cm/s at 1-2 GPa (Fig. 3.6)")
    print(f"{len(moduli)} swims in {wall:.1f} s (including compilation)")

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogx(moduli, speed, "o-", ms=3, label=f"fishjax, {args.segments} segments")
    ax.plot(moduli[best], speed[best], "r*", ms=14, label=f"optimum {speed[best]:.2f} cm/s @ {moduli[best]:.2f} GPa")
    for name, (e, v) in DISSERTATION.items():
        ax.plot(e, v, "s", mfc="none", label=f"dissertation {name}")
    ax.set_xlabel("Young's modulus (GPa)")
    ax.set_ylabel("mean speed, last 5 s (cm/s)")
    ax.set_title("8.0 x 2.5 x 0.1 cm fin, 0.9 Hz, 30 deg")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "speed_vs_modulus.png", dpi=120)
    (out / "speed_vs_modulus.json").write_text(json.dumps(dict(
        modulus_gpa=moduli.tolist(), speed_cm_s=speed.tolist(), stiffness_n_m=stiffness.tolist(),
        optimum=dict(modulus_gpa=float(moduli[best]), speed_cm_s=float(speed[best])), segments=args.segments,
    ), indent=1))
    print(f"wrote {out / 'speed_vs_modulus.png'} and .json")


if __name__ == "__main__":
    main()
