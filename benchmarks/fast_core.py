"""The fast core: the C kernel (``backend="cpu-kernel"``) against the JAX path, side by side.

Every ratio below is measured in this one run, alternating the backends (medians of
``REPEATS``), on the same inputs:

- ``evaluate``: 5-segment servo prototype, moduli 0.3-5 GPa, 30 degree 0.9 Hz sinusoid, RK4
  at dt 2 ms, end to end (parameters in, metrics and records out), batch 1, 64, 1024, 8192
  on the kernel; the JAX path at 64 and 1024; the JAX path as it was before (dense mass
  matrix + Cholesky, ``tests/dense_oracle.py``) at 1024; 10^6 members (chunked) in a
  subprocess that reports its peak RSS.
- ``track``: the chapter-6 closed loop (MFAC over Table 6.1 genes, 3-segment fin, the
  chapter-6 reference), 5 s loops at dt 2 ms, batch 450 (a DE population of 50 x 9 fins).
- ``search``: a chapter-6 DE generation (the 6.3 objective: pop 50 x 9 fins, 5 s) through
  ``fishjax.search.run`` vs the same batch through ``track`` directly.
- ``build_flags``: the kernel built with its first gcc flags (fishjax 0.2) vs the current ones,
  evaluate (1024) and track (450), alternating.
- ``first_call``: a fresh process with an empty kernel cache (trace, lower, gcc, run) and a
  second fresh process with the cache warm.

- ``before``: the library at a given commit (default d76e7bf, the last before the fast
  core) in a git worktree, evaluate at 1024, same machine, same run.

Writes benchmarks/results/fast_core.json. ``python benchmarks/fast_core.py [REV]`` (~15 min).
"""
import fishjax as fj  # (before jax: exposes the CPU cores as host devices)

# isort: split

import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "fast_core.json")
REPEATS = 3
DT = 2e-3
CTRL = fj.Sinusoid(float(np.deg2rad(30.0)), 0.9, 0.0)


def fish(B):
    return fj.robots.servo_prototype(5, modulus=np.linspace(0.3e9, 5e9, B))


def timed(fn):
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    return time.perf_counter() - t0


def median_times(fns, repeats=REPEATS):
    """Alternate the callables ``repeats`` times (after one warm-up each); medians in s."""
    for fn in fns.values():
        fn()
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            times[k].append(timed(fn))
    return {k: float(np.median(v)) for k, v in times.items()}


def entry(results, kind, backend, B, duration, seconds):
    results[kind].append(dict(backend=backend, batch=B, duration_s=duration, dt_s=DT, wall_s=seconds,
                              fish_seconds_per_second=B * duration / seconds, load_average=os.getloadavg()[0]))
    print(f"{kind} {backend:10s} B={B:5d}: {B * duration / seconds:10.0f} fish-s/s")
    save(results)


def evaluate_entries(results):
    swim = {1: 10.0, 64: 10.0, 1024: 5.0, 8192: 2.0}
    for B, duration in swim.items():
        f = fish(B)
        fns = {"cpu-kernel": lambda f=f, d=duration: fj.evaluate(f, CTRL, d, dt=DT, backend="cpu-kernel")}
        jax_duration = 1.0 if B == 1024 else duration  # the JAX path is slow: a shorter swim, same rate
        if B in (64, 1024):
            fns["jax"] = lambda f=f, d=jax_duration: fj.evaluate(f, CTRL, d, dt=DT, backend="jax")
        for backend, seconds in median_times(fns).items():
            entry(results, "evaluate", backend, B, duration if backend == "cpu-kernel" else jax_duration, seconds)


#: the kernel's first gcc flags (fishjax 0.2), before the pre-RA scheduling and 512-bit preference
FIRST_FLAGS = ["-O3", "-march=native", "-fopenmp", "-fno-math-errno", "-fno-trapping-math", "-freciprocal-math",
                  "-fPIC", "-shared", "-w"]


def build_flags_entry(results):
    """The kernel built with its first flags vs the current ``build.FLAGS``: evaluate
    (B = 1024, 5 s) and track (B = 450, 5 s), the two builds alternating in this process."""
    from fishjax.engine import build
    from fishjax.engine import kernel as engine  # the module that holds the kernel cache
    from fishjax.experiments.chapter6.speed_control import REFERENCES
    from fishjax.loops.speed import track

    f, (tf, tp, ts) = fish(1024), tracking_inputs(450)
    runs = {"evaluate": (1024, lambda: fj.evaluate(f, CTRL, 5.0, dt=DT, backend="cpu-kernel")),
            "track": (450, lambda: track(tf, tp, ts, REFERENCES["ch6"], 5.0, dt=DT, backend="cpu-kernel"))}
    current, kernels = engine._kernels, {}
    for name, flags in (("first flags", FIRST_FLAGS), ("current flags", build.FLAGS)):
        saved, build.FLAGS, engine._kernels = build.FLAGS, flags, {}
        try:
            for _, fn in runs.values():
                fn()  # build (or load from the cache) with these flags
        finally:
            build.FLAGS = saved
        kernels[name] = engine._kernels

    def using(k, fn):
        engine._kernels = k
        return fn()

    out = results["build_flags"] = dict(first_flags=FIRST_FLAGS, current_flags=build.FLAGS,
                                        load_average_at_start=os.getloadavg()[0])
    try:
        for kind, (B, fn) in runs.items():
            times = median_times({name: lambda k=k, fn=fn: using(k, fn) for name, k in kernels.items()}, repeats=5)
            out[kind] = {name: dict(wall_s=t, fish_seconds_per_second=B * 5.0 / t) for name, t in times.items()}
            out[kind]["speedup"] = times["first flags"] / times["current flags"]
            print(f"{kind}: current flags {out[kind]['speedup']:.2f}x the first flags")
    finally:
        engine._kernels = current
    out["load_average_at_end"] = os.getloadavg()[0]
    save(results)


def experiment_rates(results):
    """Kernel rates of the other fish the full-scale runs swim, in member-steps per second:
    the 3-segment servo prototype of the chapter-3 / 4.1 GAs (a GA population x replicates,
    evolved sinusoid up to 20 Hz and 720 degrees, dt 2 ms) and the chapter-5
    electromagnetic fish (PWR square wave, dt 1 ms)."""
    B = 3750  # 30 replicates x 125
    genes = np.random.default_rng(0).uniform(size=(B, 3))
    cases = {
        "chapter-3 servo GA (3 segments, dt 2 ms)": (
            fj.robots.servo_prototype(3, modulus=0.3e9 + genes[:, 0] * 5e9),
            fj.Sinusoid(np.deg2rad(720.0) * genes[:, 1], 20.0 * genes[:, 2]), 2e-3),
        "chapter-5 electromagnetic fish (3 segments, dt 1 ms)": (
            fj.robots.electromagnetic_fish(length=0.031 + 0.009 * genes[:, 0], height=0.01),
            fj.PWRSquareWave(frequency=0.5 + 4.5 * genes[:, 1], pwr=0.1 + 0.9 * genes[:, 2]), 1e-3),
    }
    results["experiment_rates"] = {}
    for name, (f, c, dt) in cases.items():
        seconds = median_times({name: lambda f=f, c=c, dt=dt: fj.evaluate(f, c, 2.0, dt=dt)}, repeats=2)[name]
        results["experiment_rates"][name] = dict(batch=B, duration_s=2.0, dt_s=dt, wall_s=seconds,
                                                 member_steps_per_second=B * 2.0 / dt / seconds)
        print(f"{name}: {B * 2.0 / dt / seconds:.3g} member-steps/s")
    save(results)


def dense_entry(results):
    """Today's JAX path before this change: the dense mass matrix + unrolled Cholesky
    (tests/dense_oracle.py), B = 1024, 0.5 s swims (a new loop length: traced afresh)."""
    import importlib.util
    import sys as _sys

    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests", "dense_oracle.py")
    spec = importlib.util.spec_from_file_location("dense_oracle", path)
    dense = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(dense)
    simulate_module = _sys.modules["fishjax.loops.swim"]
    articulated, simulate_module.dynamics = simulate_module.dynamics, dense.dense_dynamics
    try:
        f = fish(1024)
        seconds = median_times({"jax-dense": lambda: fj.evaluate(f, CTRL, 0.5, dt=DT, backend="jax")}, repeats=2)
        entry(results, "evaluate", "jax-dense (before: dense M + Cholesky)", 1024, 0.5, seconds["jax-dense"])
    finally:
        simulate_module.dynamics = articulated


def baseline_entry(results, rev):
    """The library as it was at ``rev`` (a git worktree, its own process, alternating with
    this one's kernel), evaluate at B = 1024, 1 s swims: the 'before' of this change."""
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = ("import time, numpy as np, fishjax as fj, jax\n"
            "f = fj.robots.servo_prototype(5, modulus=np.linspace(0.3e9, 5e9, 1024))\n"
            "c = fj.Sinusoid(float(np.deg2rad(30.0)), 0.9, 0.0)\n"
            "jax.block_until_ready(fj.evaluate(f, c, 1.0, dt=2e-3))\n"
            "t = time.perf_counter(); jax.block_until_ready(fj.evaluate(f, c, 1.0, dt=2e-3))\n"
            "print(time.perf_counter() - t)\n")
    with tempfile.TemporaryDirectory() as tmp:
        tree = os.path.join(tmp, "baseline")
        subprocess.run(["git", "-C", repo, "worktree", "add", "--detach", tree, rev], check=True, capture_output=True)
        try:
            seconds = float(subprocess.run([sys.executable, "-c", code], cwd=tree, env=dict(os.environ, PYTHONPATH=tree),
                                           capture_output=True, text=True, check=True).stdout.split()[-1])
        finally:
            subprocess.run(["git", "-C", repo, "worktree", "remove", "--force", tree], capture_output=True)
    entry(results, "evaluate", f"jax at {rev} (before)", 1024, 1.0, seconds)


def million(results):
    code = ("import fishjax as fj, numpy as np, resource, time\n"
            "f = fj.robots.servo_prototype(5, modulus=np.linspace(0.3e9, 5e9, 1_000_000))\n"
            "c = fj.Sinusoid(float(np.deg2rad(30.0)), 0.9, 0.0)\n"
            "fj.evaluate(fj.robots.servo_prototype(5), c, 0.2, dt=2e-3, record_dt=0.1)\n"
            "t = time.perf_counter(); m = fj.evaluate(f, c, 0.2, dt=2e-3, record_dt=0.1); w = time.perf_counter() - t\n"
            "print(w, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, int(m['feasible'].sum()))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    wall, rss, feasible = float(out[0]), float(out[1]), int(out[2])
    results["evaluate"].append(dict(backend="cpu-kernel", batch=1_000_000, duration_s=0.2, dt_s=DT, wall_s=wall,
                                    fish_seconds_per_second=2e5 / wall, peak_rss_mb=rss, feasible=feasible))
    print(f"evaluate 10^6 x 0.2 s: {2e5 / wall:.0f} fish-s/s, peak RSS {rss:.0f} MB")
    save(results)


def tracking_inputs(B):
    from fishjax.control.mfac import decode_ch6, mfac_init

    params = decode_ch6(jax.random.uniform(jax.random.PRNGKey(0), (B, 5)))
    state = jax.vmap(lambda p: mfac_init(jax.random.PRNGKey(1), p))(params)
    lengths = np.repeat(np.linspace(0.6, 1.15, 9), B // 9)[:B]
    f = jax.tree.map(lambda *x: jnp.stack(x), *[fj.robots.mfac_fish(3, length=0.076 * l, min_aspect=0.0) for l in lengths])
    return f, params, state


def track_entries(results):
    from fishjax.experiments.chapter6.speed_control import REFERENCES
    from fishjax.loops.speed import track

    B, duration = 450, 5.0
    f, params, state = tracking_inputs(B)
    fns = {be: (lambda be=be: track(f, params, state, REFERENCES["ch6"], duration, dt=DT, backend=be))
           for be in ("cpu-kernel", "jax")}
    for backend, seconds in median_times(fns, repeats=2).items():
        entry(results, "track", backend, B, duration, seconds)


def first_call(results):
    code = ("import time; t = time.perf_counter()\n"
            "import fishjax as fj\n"
            "m = fj.evaluate(fj.robots.servo_prototype(5), fj.Sinusoid(0.5, 0.9), 1.0, dt=2e-3)\n"
            "print(time.perf_counter() - t)\n")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, FISHJAX_KERNEL_CACHE=cache)
        cold = float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                                    check=True).stdout)
        warm = float(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                                    check=True).stdout)
    results["first_call"] = dict(cold_cache_s=cold, warm_cache_s=warm,
                                 note="whole process after `import fishjax`: trace, lower, build (cold), run")
    print(f"first call: cold cache {cold:.1f} s, warm cache {warm:.1f} s")
    save(results)


def search_entry(results):
    """A real search: chapter-6 DE (pop 50) on the 9 Table 6.2 fins (the 6.3 objective), 5 s
    loops, through ``fishjax.search.run`` (driver, pure_callback, DE; one generation in
    steady state), vs ``track`` on the same 450 members; rates in member-steps per second."""
    from fishjax.experiments.chapter6.speed_control import REFERENCES, TABLE_6_2, tracking_problem
    from fishjax.loops.speed import track
    from fishjax.search import DE, run

    pop, duration, gens = 50, 5.0, 6
    prob = tracking_problem("bench", TABLE_6_2, jax.random.PRNGKey(1), "ch6", duration, dt=DT, segments=3)
    algo = DE(pop, 5)
    params = algo.default_params(0.8, 0.7)
    go = lambda g: run(algo, prob, jax.random.PRNGKey(0), g, 1, params=params, progress=False)
    go(2)  # compile / build
    # a generation in steady state: a run of 1 + gens generations minus a run of 1 (the
    # run's fixed setup and the first evaluation cancel), medians of REPEATS
    t = median_times({"one": lambda: go(1), "more": lambda: go(1 + gens)})
    per_generation = (t["more"] - t["one"]) / gens
    B = pop * len(TABLE_6_2)
    f, mfac, state = tracking_inputs(B)
    direct = median_times({"track": lambda: track(f, mfac, state, REFERENCES["ch6"], duration, dt=DT)}, repeats=2)
    steps = B * duration / DT
    results["search"] = dict(search="6.3-style DE generation (pop 50 x 9 fins, 5 s)", batch=B,
                             search_member_steps_per_second=steps / per_generation,
                             track_member_steps_per_second=steps / direct["track"],
                             search_over_track=direct["track"] / per_generation)
    print(f"DE generation: {steps / per_generation:.3g} member-steps/s, track {steps / direct['track']:.3g} "
          f"({direct['track'] / per_generation:.2f})")
    save(results)


def save(results):
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as fh:
        json.dump(results, fh, indent=1)


if __name__ == "__main__":
    results = dict(
        when=datetime.datetime.now().isoformat(timespec="seconds"), machine=platform.processor() or platform.machine(),
        cores=os.cpu_count(), jax=jax.__version__, evaluate=[], track=[],
        load_average_at_start=os.getloadavg()[0],
    )
    build_flags_entry(results)
    evaluate_entries(results)
    dense_entry(results)
    baseline_entry(results, sys.argv[1] if len(sys.argv) > 1 else "d76e7bf")
    track_entries(results)
    search_entry(results)
    experiment_rates(results)
    first_call(results)
    million(results)
    k = {e["batch"]: e["fish_seconds_per_second"] for e in results["evaluate"] if e["backend"] == "cpu-kernel"}
    j = {e["batch"]: e["fish_seconds_per_second"] for e in results["evaluate"] if e["backend"] == "jax"}
    results["kernel_over_jax_at_1024"] = k[1024] / j[1024]
    dense = [e["fish_seconds_per_second"] for e in results["evaluate"] if e["backend"].startswith("jax-dense")][0]
    results["kernel_over_dense_jax_at_1024"] = k[1024] / dense
    results["jax_over_dense_jax_at_1024"] = j[1024] / dense
    before = [e["fish_seconds_per_second"] for e in results["evaluate"] if e["backend"].endswith("(before)")][0]
    results["kernel_over_before_at_1024"] = k[1024] / before
    results["jax_over_before_at_1024"] = j[1024] / before
    t = {e["backend"]: e["fish_seconds_per_second"] for e in results["track"]}
    results["track_kernel_over_jax"] = t["cpu-kernel"] / t["jax"]
    results["load_average_at_end"] = os.getloadavg()[0]
    save(results)
    print(json.dumps({k: v for k, v in results.items() if not isinstance(v, list)}, indent=1))
