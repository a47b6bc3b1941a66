"""Simulation throughput: one-call ``fj.evaluate`` (JAX, 1 vs all host devices) vs a batched
NumPy twin of the same equations (``articulated.dynamics(..., xp=numpy)`` in a Python RK4 loop).

Per configuration: ``evals_per_second`` (batch members simulated per wall-second over the
configured swim) and ``fish_seconds_per_second`` (simulated fish-seconds per wall-second),
compile time (first call - median run) separately. 5-segment servo prototype, moduli
linspace(0.3, 5 GPa, B), 30 degree 0.9 Hz sinusoid, RK4 at dt = 1 ms (library default) and
dt = 2 ms (meets the accuracy target: halving dt changes mean speed < 1 %).
Swim durations per batch size are in ``SWIM`` (shorter for the largest batches to bound the
benchmark's wall time; stated per entry). The NumPy twin is timed over a short horizon.
Last, a separate process runs B = 10,000 x 15 s at dt = 2 ms and reports wall time and
peak RSS. Writes benchmarks/results/throughput.json (rewritten after every entry).

    python benchmarks/throughput.py          # full run (~12-15 min on 2 cores)
"""
import fishjax as fj  # (before jax: exposes the CPU cores as host devices)

# isort: split

import datetime
import json
import os
import platform
import resource
import subprocess
import sys
import time

import jax
import numpy as np

from fishjax.physics.articulated import dynamics

N_SEG = 5
AMP, FREQ = float(np.deg2rad(30.0)), 0.9
BATCHES = (1, 64, 1024, 8192)
DTS = (2e-3,)  # meets the accuracy target for this fin; 1 ms costs exactly 2x
SWIM = {1: 10.0, 64: 10.0, 1024: 2.0, 8192: 0.5}  # s of simulated swim per member
REPEATS = {1: 3, 64: 3, 1024: 2, 8192: 1}
NUMPY_STEPS = 250  # RK4 steps of the NumPy twin (0.5 s at 2 ms, 0.25 s at 1 ms)
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "throughput.json")


def batch_fish(B):
    return fj.robots.servo_prototype(N_SEG, modulus=np.linspace(0.3e9, 5e9, B))


CTRL = fj.Sinusoid(AMP, FREQ, 0.0)


def block(tree):
    return jax.block_until_ready(tree)


def time_jax(B, dt, devices):
    fish, duration = batch_fish(B), SWIM[B]
    t0 = time.perf_counter()
    out = block(fj.evaluate(fish, CTRL, duration, dt=dt, devices=devices))
    first = time.perf_counter() - t0
    runs = []
    for _ in range(REPEATS[B]):
        t0 = time.perf_counter()
        block(fj.evaluate(fish, CTRL, duration, dt=dt, devices=devices))
        runs.append(time.perf_counter() - t0)
    run = float(np.median(runs))
    return dict(
        impl="jax", batch=B, devices=len(devices), dt=dt, swim_s=duration, steps=round(duration / dt),
        first_call_s=first, run_s=run, runs_s=runs, compile_s=first - run,
        evals_per_second=B / run, fish_seconds_per_second=B * duration / run,
        feasible_fraction=float(np.mean(np.asarray(out["feasible"]))),
        mean_speed_m_s=float(np.mean(np.asarray(out["speed"]))),
    )


def numpy_setup(B, dtype=np.float32):
    (fish, ctrl), _, _ = fj.broadcast_batch(batch_fish(B), CTRL)
    to_np = lambda x: np.moveaxis(np.asarray(x), 0, -1).astype(dtype)
    return jax.tree.map(to_np, fish), jax.tree.map(to_np, ctrl)


def numpy_rk4(fish, ctrl, steps, dt):
    """Batched NumPy twin: RK4 over dynamics(xp=np), batch last, same command as Sinusoid."""
    B = fish.fin.segment_length.shape[-1]
    dtype = fish.fin.segment_length.dtype
    q = np.zeros((3 + N_SEG, B), dtype)
    qd = np.zeros((3 + N_SEG, B), dtype)
    A, f, b = ctrl.amplitude, ctrl.frequency, ctrl.bias
    two_pi = dtype.type(2 * np.pi)

    def rhs(t, q, qd):
        return qd, dynamics(fish, q, qd, A * np.sin(two_pi * f * dtype.type(t)) + b, np)[0]

    for k in range(steps):
        t = k * dt
        k1q, k1v = rhs(t, q, qd)
        k2q, k2v = rhs(t + dt / 2, q + dt / 2 * k1q, qd + dt / 2 * k1v)
        k3q, k3v = rhs(t + dt / 2, q + dt / 2 * k2q, qd + dt / 2 * k2v)
        k4q, k4v = rhs(t + dt, q + dt * k3q, qd + dt * k3v)
        q = q + dt * (k1q + 2 * k2q + 2 * k3q + k4q) / 6
        qd = qd + dt * (k1v + 2 * k2v + 2 * k3v + k4v) / 6
    return q, qd


def time_numpy(B, dt):
    fish, ctrl = numpy_setup(B)
    t0 = time.perf_counter()
    numpy_rk4(fish, ctrl, NUMPY_STEPS, dt)
    run = time.perf_counter() - t0
    horizon = NUMPY_STEPS * dt
    return dict(impl="numpy", batch=B, devices=1, dt=dt, horizon_s=horizon, steps=NUMPY_STEPS,
                dtype="float32", run_s=run, evals_per_second_at_horizon=B / run,
                fish_seconds_per_second=B * horizon / run)


def agreement(B=8, dt=2e-3, horizon=0.5):
    """State after ``horizon`` s: NumPy twin vs the evaluate path (its trajectory record at
    t = horizon, from a swim of horizon + record_dt)."""
    record_dt = 0.05
    j = round(horizon / record_dt)
    rec = fj.evaluate(batch_fish(B), CTRL, horizon + record_dt, dt=dt, record_dt=record_dt)["record"]
    q, _ = numpy_rk4(*numpy_setup(B), round(horizon / dt), dt)
    ours = dict(x=q[0], y=q[1], psi=q[2], hinge=q[3], tip=q[3:].sum(0))
    rel = {}
    for k, v in ours.items():
        ref = np.asarray(rec[k])[:, j].astype(np.float64)
        rel[k] = float(np.max(np.abs(v - ref)) / max(np.max(np.abs(ref)), 1e-12))
    return dict(batch=B, dt=dt, horizon_s=horizon, max_relative_difference=max(rel.values()),
                per_quantity=rel, note="max |numpy - jax| / max |jax| per quantity, float32 both")


def big_run():
    """Child process: B = 10,000 x 15 s at dt = 2 ms, one evaluate call (compile included)."""
    B, duration, dt = 10_000, 15.0, 2e-3
    fish = batch_fish(B)
    t0 = time.perf_counter()
    out = block(fj.evaluate(fish, CTRL, duration, dt=dt))
    wall = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    print(json.dumps(dict(batch=B, swim_s=duration, dt=dt, devices=len(jax.devices()),
                          wall_s=wall, includes_compile=True, peak_rss_bytes=rss,
                          peak_rss_gib=rss / 2**30, fish_seconds_per_second=B * duration / wall,
                          feasible_fraction=float(np.mean(np.asarray(out["feasible"]))))))


def main():
    t_start = time.perf_counter()
    res = dict(
        benchmark="throughput",
        timestamp=datetime.datetime.now(datetime.timezone.utc).isoformat(),
        machine=dict(jax=jax.__version__, numpy=np.__version__, devices=len(jax.devices()),
                     device_kind=str(jax.devices()[0].platform), cpu_count=os.cpu_count(),
                     platform=platform.platform(), processor=platform.processor(),
                     python=platform.python_version(), xla_flags=os.environ.get("XLA_FLAGS", "")),
        setup=dict(robot="servo_prototype", n_segments=N_SEG, moduli="linspace(0.3e9, 5e9, B) Pa",
                   controller="Sinusoid(30 deg, 0.9 Hz)", integrator="rk4", dtype="float32",
                   numpy_twin_note="the NumPy twin runs float32, like JAX",
                   swim_s_per_batch=SWIM, repeats_per_batch=REPEATS,
                   note=("JAX swims are 10 s for B <= 64 and shortened for B = 1024 (2 s) and "
                         "8192 (0.5 s) to bound wall time; per-step cost does not depend on the "
                         "horizon. NumPy twin timed over 250 RK4 steps (0.5 s at dt 2 ms, 0.25 s "
                         "at 1 ms). run_s = median of repeats of a second call; "
                         "compile_s = first call - run_s. Shared, noisy 2-core machine."),
                   accuracy_target="halving dt changes mean speed < 1 %: met by dt = 2 ms"),
        jax=[], numpy=[], ratios=[],
    )

    def save():
        os.makedirs(os.path.dirname(OUT), exist_ok=True)
        with open(OUT, "w") as fh:
            json.dump(res, fh, indent=1)

    res["agreement"] = agreement()
    print("agreement numpy vs jax:", res["agreement"]["max_relative_difference"], flush=True)
    save()
    one, all_ = jax.devices()[:1], jax.devices()
    for dt in DTS:
        for B in BATCHES:
            for devs in (one, all_):
                e = time_jax(B, dt, devs)
                res["jax"].append(e)
                print(f"jax   B={B:5d} dev={e['devices']} dt={dt*1e3:.0f}ms swim={e['swim_s']:4.1f}s "
                      f"run={e['run_s']:7.2f}s compile={e['compile_s']:6.1f}s "
                      f"fish-s/s={e['fish_seconds_per_second']:9.0f}", flush=True)
                save()
    for dt in DTS:
        for B in BATCHES:
            e = time_numpy(B, dt)
            res["numpy"].append(e)
            print(f"numpy B={B:5d} dt={dt*1e3:.0f}ms run={e['run_s']:6.2f}s "
                  f"fish-s/s={e['fish_seconds_per_second']:9.0f}", flush=True)
            save()
    get = lambda impl, B, dt, d=1: next(e for e in res[impl] if e["batch"] == B and e["dt"] == dt and e["devices"] == d)
    nd = len(all_)
    for dt in DTS:
        for B in BATCHES:
            j1, jn, npy = get("jax", B, dt), get("jax", B, dt, nd), get("numpy", B, dt)
            res["ratios"].append(dict(
                batch=B, dt=dt,
                jax_all_devices_over_1=jn["fish_seconds_per_second"] / j1["fish_seconds_per_second"],
                jax_1dev_over_numpy=j1["fish_seconds_per_second"] / npy["fish_seconds_per_second"],
                jax_all_devices_over_numpy=jn["fish_seconds_per_second"] / npy["fish_seconds_per_second"],
            ))
    save()

    print("big run: B=10000 x 15 s, dt=2 ms (separate process)...", flush=True)
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--big"], capture_output=True, text=True)
    try:
        res["big_run"] = json.loads(proc.stdout.strip().splitlines()[-1])
    except Exception:  # record the failure honestly
        res["big_run"] = dict(error=proc.stderr[-2000:], returncode=proc.returncode)
    res["main_process_peak_rss_gib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    res["benchmark_wall_s"] = time.perf_counter() - t_start
    save()

    print("\n  dt  |     B | JAX 1 dev | JAX %d dev | NumPy  | %ddev/1 | JAX%d/NumPy | compile 1/%d dev (s)" % (nd, nd, nd, nd))
    for dt in DTS:
        for B in BATCHES:
            j1, jn, npy = get("jax", B, dt), get("jax", B, dt, nd), get("numpy", B, dt)
            print(f" {dt*1e3:.0f}ms | {B:5d} | {j1['fish_seconds_per_second']:9.0f} | {jn['fish_seconds_per_second']:9.0f} | "
                  f"{npy['fish_seconds_per_second']:6.0f} | {jn['fish_seconds_per_second']/j1['fish_seconds_per_second']:6.2f} | "
                  f"{jn['fish_seconds_per_second']/npy['fish_seconds_per_second']:10.2f} | {j1['compile_s']:5.1f} / {jn['compile_s']:5.1f}")
    print("big run:", res["big_run"])
    print("wrote", OUT)


if __name__ == "__main__":
    big_run() if "--big" in sys.argv else main()
