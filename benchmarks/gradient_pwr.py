"""The chapter-5 scalarisation (speed - 0.5 x actuator power) of the electromagnetic fish
driven by a PWR square wave: its gradient with respect to (frequency, PWR) on the JAX path is
exactly zero (the square wave is a comparison of the phase with PWR), while central
differences are not. Writes benchmarks/results/gradient_vs_evolution/chapter5_pwr_gradient.json.
"""
import fishjax as fj  # (before jax)

# isort: split

import json
import os
import time

import jax
import jax.numpy as jnp

from fishjax import gradients as G
from fishjax.control.signals import PWRSquareWave

W = 0.5  # (m/s) per W: the scalarisation speed - W x actuator power
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "gradient_vs_evolution",
                   "chapter5_pwr_gradient.json")


def main():
    f = G.metric_fn(lambda m: m["speed"] - W * m["actuator_power"], duration=2.0, dt=1e-3, window_start=1.0)
    fish = fj.robots.electromagnetic_fish()

    def objective(theta):  # theta = (frequency Hz, PWR)
        return f(fish, PWRSquareWave(theta[0], theta[1]))

    theta = jnp.asarray([3.0, 0.5])
    t0 = time.perf_counter()
    value, grad = jax.value_and_grad(objective)(theta)
    wall = time.perf_counter() - t0
    h = jnp.asarray([0.05, 0.02])
    fd = [float((objective(theta.at[i].add(h[i])) - objective(theta.at[i].add(-h[i]))) / (2 * h[i]))
          for i in range(2)]
    res = dict(point=dict(frequency_hz=3.0, pwr=0.5), objective=f"speed - {W} x actuator power (m/s)",
               value=float(value), gradient=[float(x) for x in grad], central_difference=fd, step=[0.05, 0.02],
               wall_s=wall)
    print(json.dumps(res))
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as fh:
        json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
