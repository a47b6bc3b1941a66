"""Memory and cost of reverse-mode gradients through the swim (fishjax.gradients).

For the chapter-3 prototype (3 segments, 30 deg at 0.9 Hz, RK4 at 1 ms, float32), at two
durations, with and without ``remat`` (a ``jax.checkpoint`` per 50 ms record interval):
the bytes of residuals the backward pass keeps (from the vjp closure's shapes: nothing
run) and XLA's compiled temp buffer size (``compiled.memory_analysis()``), plus the wall
time of one forward swim and of one value-and-gradient call (after compilation) and the
compile times. Writes benchmarks/results/gradients.json.

    python benchmarks/gradients.py [--durations 1 2]
"""
import argparse
import json
import platform
import time

import fishjax  # noqa: F401  (first: exposes the CPU cores as host devices before jax loads)

# isort: split
import jax
import jax.numpy as jnp
import numpy as np

from fishjax import gradients as G


def objective(duration, remat, has_aux=False):
    f = G.metric_fn("speed", duration=duration, dt=1e-3, window_start=0.0, remat=remat, has_aux=has_aux)
    build = G.prototype_sinusoid(3)
    return lambda th: f(*build({"modulus": th["e"] * 1e9, "amplitude": th["a"], "frequency": th["f"]}))


def best_of(fn, arg, n=3):
    times = []
    for _ in range(n):
        t = time.perf_counter()
        jax.block_until_ready(fn(arg))
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--durations", type=float, nargs="+", default=[1.0, 2.0])
    ap.add_argument("--out", default="benchmarks/results/gradients.json")
    a = ap.parse_args()
    th = {"e": jnp.float32(1.9), "a": jnp.float32(0.5236), "f": jnp.float32(0.9)}
    rows = []
    for T in a.durations:
        fwd = jax.jit(objective(T, True)).lower(th).compile()
        t_fwd = best_of(fwd, th)
        for remat in (True, False):
            scalar = objective(T, remat)
            pull = jax.eval_shape(lambda th, scalar=scalar: jax.vjp(scalar, th)[1], th)
            residual = sum(int(np.prod(x.shape)) * np.dtype(x.dtype).itemsize for x in jax.tree.leaves(pull))
            t0 = time.perf_counter()
            low = jax.jit(jax.value_and_grad(scalar)).lower(th)
            t1 = time.perf_counter()
            comp = low.compile()
            t2 = time.perf_counter()
            mem = comp.memory_analysis()
            rows.append(dict(duration_s=T, steps=int(round(T / 1e-3)), records=int(round(T / 0.05)), remat=remat,
                             residual_bytes=residual, compiled_temp_bytes=int(mem.temp_size_in_bytes),
                             trace_lower_s=t1 - t0, compile_s=t2 - t1, forward_s=t_fwd,
                             value_and_grad_s=best_of(comp, th)))
            print(rows[-1], flush=True)
    out = dict(machine=platform.processor() or platform.machine(), jax=jax.__version__,
               note="compile and trace times include the persistent XLA cache if warm; load from other jobs "
                    "inflates every time", rows=rows)
    with open(a.out, "w") as fh:
        json.dump(out, fh, indent=1)
    print("wrote", a.out)


if __name__ == "__main__":
    main()
