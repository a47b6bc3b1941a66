"""Compile cost per loop kind: for ``evaluate``, ``track``, ``follow`` and the aquatic loop,
on the C-kernel and the JAX path, the wall time (s) of a first call, then of a new batch size,
then of a new duration, each case in a fresh process with empty kernel and XLA caches.

``python benchmarks/compile_time.py [before|after] [TREE]`` (default after, this tree) writes
that column of benchmarks/results/compile_time.json (keeping the other); TREE is a source
tree to import fishjax from (e.g. ``git archive`` of the commit before); ``KINDS``, ``BACKENDS`` and ``STEPS`` name the cases,
``outputs(kind, backend, batch, duration)`` runs one (the bit-identity check reuses it).
"""
import datetime
import json
import os
import subprocess
import sys
import tempfile

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "compile_time.json")
KINDS = ("evaluate", "track", "follow", "aquatic")
BACKENDS = ("cpu-kernel", "jax")
# (label, batch, duration s): the first call, a new batch size, a new duration
STEPS = (("first", 8, 1.0), ("new_batch", 12, 1.0), ("new_duration", 12, 1.5))


def outputs(kind, backend, batch, duration):
    """One small swim of ``kind`` for ``batch`` members and ``duration`` s: its outputs."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    import fishjax as fj

    if kind == "evaluate":
        fish = fj.robots.servo_prototype(n_segments=3, modulus=jnp.geomspace(0.1e9, 10e9, batch))
        return fj.evaluate(fish, fj.Sinusoid(amplitude=fj.units.deg(30), frequency=0.9), duration, dt=2e-3,
                           record_dt=0.1, backend=backend)
    if kind == "track":
        from fishjax.control.pid import PIDParams, pid_init

        fish = fj.robots.mfac_fish(n_segments=3, modulus=jnp.linspace(1e9, 3e9, batch), min_aspect=0)
        pid = PIDParams.create(k_p=10.0, k_i=10.0, t_s=0.1)
        state = pid_init(pid)
        return fj.track(fish, pid, state, None, duration, kind="pid", reference_args=0.1,
                        dt=2e-3, window_start=0.5 * duration, backend=backend)
    if kind == "follow":
        from fishjax.control import closed_loop, mimo

        fish = fj.robots.chapter7_fish(0.08, 0.026, jnp.linspace(1e9, 3e9, batch), 3)
        p = mimo.pid_pair()
        return fj.follow(fish, p, closed_loop.mimo_init("pid", p), [[1.0, 0.0], [1.0, 1.0]], duration, kind="pid",
                         backend=backend)
    if kind == "aquatic":
        from fishjax.loops import aquatic
        from fishjax.physics import aquatic as aq

        angles = jnp.stack([jnp.linspace(-0.5, 0.5, batch), jnp.zeros(batch)], -1)
        out = aquatic.simulate(aq.Morphology(), aq.Action(), angles, duration=duration, dt=0.05, n_samples=5,
                               backend=backend)
        return jax.tree.map(np.asarray, out)
    raise ValueError(kind)


CHILD = """
import sys, time, json
sys.path.insert(0, {here!r})
t0 = time.perf_counter()
import jax, numpy as np, fishjax
from compile_time import outputs, STEPS
t_import = time.perf_counter() - t0
times = {{"import_s": t_import}}
for label, batch, duration in STEPS:
    t = time.perf_counter()
    jax.tree.map(np.asarray, outputs({kind!r}, {backend!r}, batch, duration))
    times[label + "_s"] = time.perf_counter() - t
print(json.dumps(times))
print(fishjax.__file__, file=sys.stderr)
"""


def case(kind, backend, tree=None):
    """Times of one case in a fresh process with empty caches (s), fishjax from ``tree``."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, FISHJAX_KERNEL_CACHE=os.path.join(tmp, "kernels"),
                   JAX_COMPILATION_CACHE_DIR=os.path.join(tmp, "xla"), JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0")
        env.pop("XLA_FLAGS", None)
        if tree:
            env["PYTHONPATH"] = tree
        code = CHILD.format(here=os.path.dirname(os.path.abspath(__file__)), kind=kind, backend=backend)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=tree or tmp)
        if out.returncode:
            raise RuntimeError(out.stderr[-2000:])
        return json.loads(out.stdout.strip().splitlines()[-1])


def main(column="after", tree=None):
    results = json.load(open(OUT)) if os.path.exists(OUT) else {}
    rows = {}
    for kind in KINDS:
        for backend in BACKENDS:
            rows[f"{kind} / {backend}"] = times = case(kind, backend, tree)
            print(f"{kind:9s} {backend:10s}", {k: round(v, 2) for k, v in times.items()}, flush=True)
    results["steps"] = [dict(label=s[0], batch=s[1], duration_s=s[2]) for s in STEPS]
    results[column] = dict(when=datetime.datetime.now().isoformat(timespec="seconds"), load_average=os.getloadavg()[0],
                           cases=rows)
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(results, f, indent=1)


if __name__ == "__main__":
    main(*sys.argv[1:])
