"""A cached second process: ``import fishjax`` and a first ``evaluate`` in a fresh Python,
with warm kernel and XLA caches, this tree vs the library at REV (a git worktree),
alternating (medians of REPEATS), and the import of ml_dtypes alone (jax imports it; version
0.7.0 takes ~2 s here, which is why pyproject excludes it). Writes benchmarks/results/startup.json.

``python benchmarks/startup.py [REV]`` (default dea9b61, the last commit importing flax).
"""
import datetime
import json
import os
import statistics
import subprocess
import sys
import tempfile

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "startup.json")
REPEATS = 7
CODE = ("import time; t = time.perf_counter()\n"
        "import jax; t_jax = time.perf_counter()\n"
        "import fishjax as fj; t_fj = time.perf_counter()\n"
        "m = fj.evaluate(fj.robots.servo_prototype(5), fj.Sinusoid(0.5, 0.9), 1.0, dt=2e-3)\n"
        "print(t_jax - t, t_fj - t_jax, time.perf_counter() - t_fj)\n")
PARTS = ("import_jax_s", "import_fishjax_s", "first_evaluate_s")


def run(tree, env):
    out = subprocess.run([sys.executable, "-c", CODE], cwd=tree, env=dict(env, PYTHONPATH=tree), capture_output=True,
                         text=True, check=True).stdout.split()  # cwd: `python -c` imports from it first
    return [float(x) for x in out]


def main(rev):
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as tmp:
        before = os.path.join(tmp, "before")
        subprocess.run(["git", "-C", repo, "worktree", "add", "--detach", before, rev], check=True, capture_output=True)
        try:
            trees = {"this tree": repo, f"at {rev}": before}
            env = dict(os.environ, FISHJAX_KERNEL_CACHE=os.path.join(tmp, "kernels"))
            env.pop("XLA_FLAGS", None)
            for tree in trees.values():
                run(tree, env)  # fill the caches
            load = os.getloadavg()[0]
            times = {k: [] for k in trees}
            for _ in range(REPEATS):
                for k, tree in trees.items():
                    times[k].append(run(tree, env))
        finally:
            subprocess.run(["git", "-C", repo, "worktree", "remove", "--force", before], capture_output=True)
    ml = "import time; t = time.perf_counter(); import ml_dtypes; print(time.perf_counter() - t, ml_dtypes.__version__)"
    ml_runs = [subprocess.run([sys.executable, "-c", ml], capture_output=True, text=True, check=True).stdout.split()
               for _ in range(REPEATS)]
    results = dict(when=datetime.datetime.now().isoformat(timespec="seconds"), rev=rev, repeats=REPEATS,
                   load_average_at_start=load, load_average_at_end=os.getloadavg()[0],
                   ml_dtypes=ml_runs[0][1], import_ml_dtypes_s=statistics.median(float(r[0]) for r in ml_runs))
    for k, v in times.items():
        results[k] = {p: statistics.median(x[i] for x in v) for i, p in enumerate(PARTS)}
        results[k]["whole_process_s"] = statistics.median(sum(x) for x in v)
        print(k, {p: round(s, 2) for p, s in results[k].items()})
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as fh:
        json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "dea9b61")
