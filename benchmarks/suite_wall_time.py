"""The README's test command, this tree vs the tree at REV, side by side on this machine.

Each tree gets its own venv (``pip install -e ".[test]"``, timed apart) and then runs
``python -m pytest tests -n 2`` twice: **cold** in a fresh ``$HOME`` (no kernel, XLA or
test compile cache: a fresh machine, where compiling dominates) and **warm** right after in
the same ``$HOME`` (a developer's second run). Records wall times, test counts and the ten
slowest tests. Writes benchmarks/results/suite_wall_time.json.

``python benchmarks/suite_wall_time.py [REV]`` (default bc87bdb, the last commit of
fishjax 0.3). Run it on an idle machine: it takes about 12 minutes.
"""
import datetime
import json
import os
import re
import subprocess
import sys
import tempfile
import time

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results", "suite_wall_time.json")
TEST = ["-m", "pytest", "tests", "-n", "2", "--durations=10", "-p", "no:cacheprovider"]


def pytest_run(tree, python, home):
    env = dict(os.environ, HOME=home)
    for k in ("XLA_FLAGS", "JAX_COMPILATION_CACHE_DIR", "FISHJAX_TEST_JAX_CACHE", "PYTHONPATH"):
        env.pop(k, None)
    t = time.perf_counter()
    p = subprocess.run([python, *TEST], cwd=tree, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    summary = re.findall(r"(\d+) passed", p.stdout)
    slowest = re.findall(r"^(\d+\.\d+)s (call|setup|teardown)\s+(\S+)", p.stdout, re.M)
    return dict(wall_s=round(wall, 1), returncode=p.returncode, passed=int(summary[-1]) if summary else 0,
                slowest=[dict(s=float(s), phase=ph, test=t) for s, ph, t in slowest])


def venv(tree, tmp, name):
    env_dir = os.path.join(tmp, f"venv-{name}")
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "venv", env_dir], check=True)
    python = os.path.join(env_dir, "bin", "python")
    subprocess.run([python, "-m", "pip", "install", "-q", "-e", ".[test]"], cwd=tree, check=True)
    return python, round(time.perf_counter() - t, 1)


def main(rev):
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    head = subprocess.run(["git", "-C", repo, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          check=True).stdout.strip()
    results = dict(when=datetime.datetime.now().isoformat(timespec="seconds"), cores=os.cpu_count(),
                   command="python -m pytest tests -n 2", load_average_at_start=os.getloadavg()[0])
    with tempfile.TemporaryDirectory() as tmp:
        before = os.path.join(tmp, "before")
        subprocess.run(["git", "-C", repo, "worktree", "add", "--detach", before, rev], check=True, capture_output=True)
        try:
            for name, tree, commit in (("before", before, rev), ("after", repo, head)):
                python, install_s = venv(tree, tmp, name)
                home = os.path.join(tmp, f"home-{name}")
                os.makedirs(home)
                results[name] = dict(commit=commit, install_s=install_s, cold=pytest_run(tree, python, home),
                                     warm=pytest_run(tree, python, home))
                print(name, commit, {k: results[name][k]["wall_s"] for k in ("cold", "warm")}, flush=True)
        finally:
            subprocess.run(["git", "-C", repo, "worktree", "remove", "--force", before], capture_output=True)
    results["load_average_at_end"] = os.getloadavg()[0]
    results["ratio_after_over_before"] = {k: round(results["after"][k]["wall_s"] / results["before"][k]["wall_s"], 3)
                                          for k in ("cold", "warm")}
    print("after / before:", results["ratio_after_over_before"])
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(results, f, indent=1)
    print("wrote", OUT)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "bc87bdb")
