"""fishjax on a Dask LocalCluster here: 1 vs 2 worker processes (one thread each), side by side.

(a) one chapter-6 DE generation: the ``tracking_problem`` objective on a population of 50 x
    Table 6.2's 9 fins (450 speed loops), called as the search driver calls it (a host
    callback inside a jitted call);
(b) a set of replicate runs: ``--replicates`` runs of a GA experiment (3.3's search, quick
    scale) submitted as independent tasks (different seeds);
(c) one batch of ``--swims`` open-loop swims (default 1e5, 2 s each).

For each: the wall time on this process alone (no cluster; it uses both cores), on 1 worker and
on 2 (one thread each; the median of ``--repeats`` after a warm-up call that compiles on every
worker), the speed-up 2 vs 1, and the per-task overhead on 1 worker: (wall - the tasks'
compute time on the worker, from Dask's task stream) / tasks, also as a share of a task's
compute. From the measured per-task compute and overhead, a projection (labelled so) for 16,
64 and 256 workers: T(w) = work / w + overhead x tasks / w, tasks = 2 w. Writes
benchmarks/results/distributed.json.
"""
import sys
from pathlib import Path

# this file's name would shadow the ``distributed`` package it benchmarks: drop its directory
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import argparse
import json
import os
import platform
import statistics
import time

import fishjax

# isort: split
import jax
import jax.numpy as jnp
from dask.distributed import Client, LocalCluster

from fishjax import robots
from fishjax.control.signals import Sinusoid

OUT = Path(__file__).parent / "results" / "distributed.json"


def timed(fn, repeats, client=None):
    """Median wall (s) of ``repeats`` calls after a warm-up, and (with ``client``) the median
    total compute time (s) of the tasks the calls ran on the workers."""
    fn()  # warm-up: compiles on every worker
    walls, computes = [], []
    for _ in range(repeats):
        if client is not None:
            from dask.distributed import get_task_stream

            with get_task_stream(client) as ts:
                t = time.perf_counter()
                fn()
                walls.append(time.perf_counter() - t)
            computes.append(sum(s["stop"] - s["start"] for task in ts.data for s in task["startstops"]
                                if s["action"] == "compute"))
        else:
            t = time.perf_counter()
            fn()
            walls.append(time.perf_counter() - t)
    return (statistics.median(walls), statistics.median(computes)) if client is not None else statistics.median(walls)


def case_generation():
    from fishjax.experiments.chapter6 import speed_control

    prob = speed_control.tracking_problem("bench", speed_control.TABLE_6_2, jax.random.key(0), "ch6", 60.0,
                                          dt=2e-3, segments=3)
    genomes = jax.random.uniform(jax.random.key(1), (50, 5))
    fn = jax.jit(prob.evaluate)
    return lambda: jax.block_until_ready(fn(genomes)), 50 * 9


def case_swims(n):
    E = jnp.linspace(0.3, 3.0, n) * 1e9
    fish = jax.vmap(lambda e: robots.servo_prototype(3, modulus=e))(E)
    ctrl = Sinusoid(amplitude=jnp.full(n, 0.4), frequency=jnp.linspace(0.5, 2.0, n))
    return lambda: fishjax.evaluate(fish, ctrl, 2.0, dt=1e-3), n


def _replicate(seed, out):
    from fishjax.experiments import run_experiment

    return run_experiment("3.3", out, quick=True, seed=seed, progress=False, runs=1, population=32, generations=6)


def case_replicates(client, k, root):
    """k independent runs as tasks (on ``client``), or here when ``client`` is None."""
    def go():
        tag = time.perf_counter_ns()
        if client is None:
            return [_replicate(s, f"{root}/here-{tag}-{s}") for s in range(k)]
        futures = [client.submit(_replicate, s, f"{root}/c-{tag}-{s}", pure=False) for s in range(k)]
        return client.gather(futures)
    return go


def projection(task_s, overhead_s, fixed_s, tasks_1):
    """Projected wall time and speed-up over 1 worker for 16, 64, 256 workers (a model, not a measurement)."""
    work = task_s * tasks_1
    t1 = fixed_s + work + overhead_s * tasks_1
    out = {}
    for w in (16, 64, 256):
        tw = fixed_s + work / w + overhead_s * 2 * w / w
        out[str(w)] = dict(seconds=tw, speedup_vs_1=t1 / tw)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--swims", type=int, default=100_000)
    ap.add_argument("--replicates", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    root = "/tmp/fishjax-bench-distributed"
    cases = {"generation": case_generation(), "swims": case_swims(args.swims)}
    result = dict(machine=dict(platform=platform.platform(), cpus=os.cpu_count()), repeats=args.repeats,
                  note="medians after a warm-up call; 'local' = this process alone, no cluster", cases={})
    local = {name: timed(fn, args.repeats) for name, (fn, _) in cases.items()}
    local["replicates"] = timed(case_replicates(None, args.replicates, root), 1)
    per_workers = {}
    for w in (1, 2):
        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
                Client(lc) as client, fishjax.distributed(client) as session:
            times = {name: timed(fn, args.repeats, client) for name, (fn, _) in cases.items()}
            tasks = {name: session.chunks(size) for name, (_, size) in cases.items()}
        with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
                Client(lc) as client:
            times["replicates"] = timed(case_replicates(client, args.replicates, root), 1, client)
            tasks["replicates"] = args.replicates
        per_workers[w] = (times, tasks)
    for name in ("generation", "replicates", "swims"):
        (t1, c1), n1 = per_workers[1][0][name], per_workers[1][1][name]
        (t2, _), n2 = per_workers[2][0][name], per_workers[2][1][name]
        overhead = max(t1 - c1, 0.0) / n1
        task = c1 / n1
        result["cases"][name] = dict(
            local_s=local[name], one_worker_s=t1, one_worker_compute_s=c1, two_workers_s=t2, tasks_one_worker=n1,
            tasks_two_workers=n2,
            speedup_two_vs_one=t1 / t2, overhead_per_task_s=overhead, overhead_share_of_task=overhead / task,
            projection_label="PROJECTION from the 1-worker task time and overhead (not measured)",
            projection=projection(task, overhead, 0.0, n1))
        print(f"{name:11s} local {local[name]:7.2f} s | 1 worker {t1:7.2f} s ({n1} tasks) | 2 workers {t2:7.2f} s | "
              f"speed-up {t1 / t2:4.2f} | overhead {overhead * 1e3:6.1f} ms/task ({100 * overhead / task:4.1f} %)")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
