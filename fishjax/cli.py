"""``fishjax`` command line: list, run and report the registered experiments.

    fishjax list
    fishjax run 3.2 [--quick] [--replicates R] [--seed S] [--out DIR] [--resume] [--set KEY=VALUE ...]
    fishjax report [--results results]

Errors (a bad setting, an unknown id, bad input found while running) print one line to
stderr, ``fishjax: error: ...``, and exit with 2 (the command line itself is wrong) or 1
(the run failed); ``--debug`` shows the full traceback instead. ``--set KEY=VALUE`` values
must match the kind of the setting's default (an integer setting takes an integer, ...).

``run`` writes ``summary.json``, ``data.npz`` and a PNG into ``--out`` (default
``results/<id>`` or ``results/<id>-quick``); search progress bars come from the search
driver; ``--resume`` continues from the driver checkpoints in that directory. ``report``
collects every ``summary.json`` under ``--results`` into a markdown table (stdout and
``<results>/REPORT.md``), with verdict counts per chapter; ``--rejudge`` re-derives the
verdicts from the summaries' numbers (:mod:`fishjax.verdicts`).
"""
from __future__ import annotations

import argparse
import logging
import os
import sys

from .report import BEGIN, END, _fmt, markdown_summary, publish, report  # noqa: F401 (re-exported)


class UsageError(Exception):
    """A command line that parsed but asks for something that does not exist (exit 2)."""


def _error_line(err: BaseException) -> str:
    """One line for an error: its type (unless a plain usage error) and message."""
    text = str(err.args[0]) if isinstance(err, KeyError) and err.args else str(err)
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    if "Traceback (most recent call last)" in text and lines:
        return lines[-1]  # an error re-raised by JAX (e.g. from a pure_callback): its last line
    text = " ".join(text.split()) or "(no message)"
    return text if isinstance(err, UsageError) else f"{type(err).__name__}: {text}"


def main(argv=None):
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit code.
    Errors after parsing print one line (the traceback only with ``--debug``)."""
    debug = argparse.ArgumentParser(add_help=False)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="on an error, show the full traceback instead of one line")
    ap = argparse.ArgumentParser(prog="fishjax", description="Reproduce the dissertation's experiments.",
                                 parents=[debug])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="registered experiments", parents=[debug])
    rp = sub.add_parser("run", help="run one experiment", parents=[debug])
    rp.add_argument("id")
    rp.add_argument("--quick", action="store_true", help="small settings (seconds to minutes)")
    rp.add_argument("--replicates", type=int, default=None, help="independent runs (overrides the setting)")
    rp.add_argument("--seed", type=int, default=0)
    rp.add_argument("--out", default=None, help="output directory (default results/<id>[-quick])")
    rp.add_argument("--resume", action="store_true", help="continue from checkpoints in the output directory")
    rp.add_argument("--no-progress", action="store_true")
    rp.add_argument("--cluster", default=None, metavar="ADDRESS",
                    help="run the simulations on a Dask scheduler (tcp://host:8786; docs/distributed.md)")
    rp.add_argument("--workers", type=int, default=None,
                    help="run the simulations on a LocalCluster of this many worker processes")
    rp.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override one setting, e.g. --set generations=30: parsed as JSON (a text setting "
                         "takes it as is) and checked against the kind of the setting's default")
    fp = sub.add_parser("plot", help="redraw an experiment's figures from its data.npz and summary.json "
                                     "(no simulation)", parents=[debug])
    fp.add_argument("id")
    fp.add_argument("--from", dest="source", default=None, metavar="DIR",
                    help="the run's directory (default docs/results/<id>, the published run)")
    fp.add_argument("--out", default=None, metavar="DIR", help="where to write the figures (default: DIR itself)")
    pp = sub.add_parser("report", help="collect results/**/summary.json into a markdown table", parents=[debug])
    pp.add_argument("--results", default="results")
    pp.add_argument("--rejudge", action="store_true",
                    help="re-derive every verdict from the summaries' numbers with the current verdict functions")
    pp.add_argument("--into", default=None, metavar="FILE",
                    help="also write the table into FILE between the report markers (e.g. docs/REPRODUCTION.md)")
    args = ap.parse_args(argv)
    quiet = [] if getattr(args, "debug", False) else [logging.getLogger("jax._src.callback")]
    levels = [lg.level for lg in quiet]
    for lg in quiet:  # JAX logs the traceback of a failed pure_callback before re-raising it
        lg.setLevel(logging.CRITICAL + 1)
    try:
        return _main(args)
    except KeyboardInterrupt:
        if getattr(args, "debug", False):
            raise
        print(f"fishjax {args.cmd}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:
        if getattr(args, "debug", False):
            raise
        code = 2 if isinstance(err, UsageError) else 1
        hint = "" if code == 2 else " (--debug for the traceback)"
        print(f"fishjax {args.cmd}: error: {_error_line(err)}{hint}", file=sys.stderr)
        return code
    finally:
        for lg, level in zip(quiet, levels):
            lg.setLevel(level)


def _main(args):
    if args.cmd == "report":
        text = report(args.results, rejudge=args.rejudge)
        if args.into:  # figure links relative to the file written into
            rel = os.path.relpath(args.results, os.path.dirname(os.path.abspath(args.into)))
            publish(report(args.results, write=False, rejudge=args.rejudge, figures=rel + "/"), args.into)
        sys.stdout.write(text)
        return 0

    from . import experiments  # imports jax: keep `report` light

    if args.cmd == "plot":
        source = args.source or os.path.join("docs", "results", args.id)
        for name in experiments.redraw(args.id, source, args.out):
            print(os.path.join(args.out or source, name))
        return 0

    if args.cmd == "list":
        for e in experiments.list_experiments():
            print(f"{e.id:6s} {e.description}")
        return 0
    try:
        exp = experiments.get(args.id)
    except KeyError as err:
        raise UsageError(err.args[0]) from None
    out = args.out or f"results/{args.id}{'-quick' if args.quick else ''}"
    overrides = dict(runs=args.replicates)
    for item in args.set:
        k, sep, v = item.partition("=")
        if not sep or not k:
            raise UsageError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            overrides[k] = exp.parse_setting(k, v)
        except ValueError as err:
            raise UsageError(f"--set {item}: {err}") from err
    if args.replicates is not None and args.replicates < 1:
        raise UsageError(f"--replicates must be >= 1, got {args.replicates}")
    if args.cluster and args.workers:
        raise UsageError("--cluster and --workers exclude each other (an address, or a LocalCluster of N workers)")
    import contextlib

    from .cluster import ClusterError, distributed

    on_cluster = distributed(args.cluster, workers=args.workers, progress=not args.no_progress) \
        if (args.cluster or args.workers) else contextlib.nullcontext()
    try:
        with on_cluster:
            s = experiments.run_experiment(args.id, out, quick=args.quick, seed=args.seed, resume=args.resume,
                                           progress=not args.no_progress, **overrides)
    except ClusterError as err:
        raise UsageError(f"{err} (checkpoints in {out} are intact: rerun with --resume)") from None
    for r in s.get("rows", []):
        print(f"{r['quantity']:32s} fishjax {_fmt(r['fishjax']):>10s}   dissertation {_fmt(r['dissertation']):>10s}")
    print(f"wrote {out}/summary.json ({s['wall_s']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
