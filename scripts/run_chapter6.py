"""Run the chapter-6 experiments in dependency order (6.2 and 6.3 feed 6.4, 6.5 and 6.7).

    python scripts/run_chapter6.py                 # the dissertation's full settings
    python scripts/run_chapter6.py --reduced       # the reduced runs of docs/REPRODUCTION.md
    python scripts/run_chapter6.py --quick         # seconds-to-minutes smoke run

Every search checkpoints into its results directory; rerunning the same command resumes.
Results go to ``--out`` (default results/), one directory per experiment id.
"""
from __future__ import annotations

import argparse
import time

from fishjax import experiments

ORDER = ["6.6", "6.1", "6.2", "6.3", "6.4", "6.7", "6.5"]
#: Reduced scale used for the committed results (a 2-core machine; see docs/REPRODUCTION.md).
REDUCED = {"6.2": dict(runs=2, generations=100), "6.3": dict(runs=1, generations=40),
           "6.5": dict(runs=1, generations=6)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--reduced", action="store_true")
    ap.add_argument("--out", default="results")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", nargs="*", default=None, help="a subset of the ids, still run in order")
    args = ap.parse_args(argv)
    for eid in ORDER:
        if args.only and eid not in args.only:
            continue
        over = REDUCED.get(eid, {}) if args.reduced else {}
        t0 = time.time()
        out = f"{args.out}/{eid}{'-quick' if args.quick else ''}"
        s = experiments.run_experiment(eid, out, quick=args.quick, seed=args.seed, resume=True, **over)
        print(f"[{eid}] {time.time() - t0:.0f} s -> {out}", flush=True)
        for r in s.get("rows", []):
            print(f"   {r['quantity']}: fishjax {r['fishjax']} | dissertation {r['dissertation']} | {r.get('verdict', '-')}",
                  flush=True)


if __name__ == "__main__":
    main()
