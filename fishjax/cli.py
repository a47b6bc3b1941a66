"""``fishjax`` command line: list, run and report the registered experiments.

    fishjax list
    fishjax run 3.2 [--quick] [--replicates R] [--seed S] [--out DIR] [--resume] [--set KEY=VALUE ...]
    fishjax report [--results results]

``run`` writes ``summary.json``, ``data.npz`` and a PNG into ``--out`` (default
``results/<id>`` or ``results/<id>-quick``); search progress bars come from the search
driver; ``--resume`` continues from the driver checkpoints in that directory. ``report``
collects every ``summary.json`` under ``--results`` into a markdown table (stdout and
``<results>/REPORT.md``).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _fmt(v):
    if isinstance(v, (int, float)):
        if v != v:
            return "-"
        return f"{v:.3g}"
    return str(v)


def report(results_dir="results", write=True) -> str:
    root = Path(results_dir)
    summaries = []
    for p in sorted(root.rglob("summary.json")):
        try:
            s = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        s["_dir"] = str(p.parent.relative_to(root)) if p.parent != root else "."
        summaries.append(s)
    lines = ["# fishjax experiment report", "",
             "| id | experiment | mode | run dir | quantity | fishjax | dissertation | verdict | wall (s) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        rows = s.get("rows") or [dict(quantity="-", fishjax="-", dissertation="-")]
        for r in rows:
            lines.append(f"| {s.get('id', '?')} | {s.get('description', '')} | {s.get('mode', '')} | {s['_dir']} | "
                         f"{r.get('quantity', '')} | {_fmt(r.get('fishjax'))} | {_fmt(r.get('dissertation'))} | "
                         f"{r.get('verdict', '-')} | "
                         f"{_fmt(s.get('wall_s', float('nan')))} |")
    text = "\n".join(lines) + "\n"
    if write:
        root.mkdir(parents=True, exist_ok=True)
        (root / "REPORT.md").write_text(text)
    return text


def main(argv=None):
    ap = argparse.ArgumentParser(prog="fishjax", description="Reproduce the dissertation's experiments.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="registered experiments")
    rp = sub.add_parser("run", help="run one experiment")
    rp.add_argument("id")
    rp.add_argument("--quick", action="store_true", help="small settings (seconds to minutes)")
    rp.add_argument("--replicates", type=int, default=None, help="independent runs (overrides the setting)")
    rp.add_argument("--seed", type=int, default=0)
    rp.add_argument("--out", default=None, help="output directory (default results/<id>[-quick])")
    rp.add_argument("--resume", action="store_true", help="continue from checkpoints in the output directory")
    rp.add_argument("--no-progress", action="store_true")
    rp.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override one setting, e.g. --set generations=30 (value parsed as JSON, else text)")
    pp = sub.add_parser("report", help="collect results/**/summary.json into a markdown table")
    pp.add_argument("--results", default="results")
    args = ap.parse_args(argv)

    if args.cmd == "report":
        sys.stdout.write(report(args.results))
        return 0

    from . import experiments  # imports jax: keep `report` light

    if args.cmd == "list":
        for e in experiments.list_experiments():
            print(f"{e.id:6s} {e.description}")
        return 0
    try:
        experiments.get(args.id)
    except KeyError as err:
        ap.error(str(err.args[0]))
    out = args.out or f"results/{args.id}{'-quick' if args.quick else ''}"
    overrides = dict(runs=args.replicates)
    for item in args.set:
        k, sep, v = item.partition("=")
        if not sep or not k:
            ap.error(f"--set expects KEY=VALUE, got {item!r}")
        if k not in experiments.get(args.id).full:
            ap.error(f"--set {k}: not a setting of {args.id}; settings: {', '.join(experiments.get(args.id).full)}")
        try:
            overrides[k] = json.loads(v)
        except ValueError:
            overrides[k] = v
    s = experiments.run_experiment(args.id, out, quick=args.quick, seed=args.seed, resume=args.resume,
                                   progress=not args.no_progress, **overrides)
    for r in s.get("rows", []):
        print(f"{r['quantity']:32s} fishjax {_fmt(r['fishjax']):>10s}   dissertation {_fmt(r['dissertation']):>10s}")
    print(f"wrote {out}/summary.json ({s['wall_s']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
