"""Run the experiments as a resumable queue: cheapest first, prerequisites first.

    fishjax queue                        # every experiment, dissertation settings
    fishjax queue --chapter 6 --reduced  # chapter 6 at the reduced scale below
    fishjax queue --only 5.1 5.2 --publish
    fishjax queue --quick                # every experiment, smoke settings
    fishjax queue --list                 # the queue, what is done here and what is published
    fishjax queue --costs                # docs/runs.md's table from the published summaries

(``python scripts/run_all.py`` takes the same arguments.) The queue's order is derived from the
registrations (:func:`queue_order`): each experiment after the ones it reads
(``register(requires=...)``), otherwise cheapest first (``register(cost_rank=...)``).

Each experiment writes to ``<out>/<id>`` (``<id>-quick`` with --quick) and checkpoints its
searches there, so rerunning the same command resumes where it stopped. An experiment is
skipped when its directory holds a summary of the same mode and overrides that is newer
than the summaries of the experiments it reads (``register(requires=...)``); ``--force``
reruns it. A directory holding a finished run of another mode (a reduced run before the
full one) is moved aside to ``<id>-<mode>`` first; one of the same mode with other
overrides (more generations, say) is continued in place from its checkpoints; one computed on
an earlier model revision that changes the experiment (``fishjax.revision``) is moved aside to
``<id>-revision<k>`` and run afresh. ``--publish`` copies each finished
full / reduced run into docs/results and regenerates docs/REPRODUCTION.md
(:mod:`fishjax.reproduce.publish`).

Runs outlive a machine through git: ``--save-progress`` copies the search checkpoints of
every unfinished run in the queue into ``checkpoints/<id>-<mode>/`` (a few MB; commit
them), and a later run of that experiment whose directory holds no checkpoint starts from
them, so a fresh clone resumes where the last machine stopped. Publishing a finished run
removes its saved checkpoints (docs/results keeps the final ones).
"""
from __future__ import annotations

import argparse
import heapq
import json
import math
import shutil
import sys
import time
from pathlib import Path

from .. import experiments, revision
from ..verdicts import id_order
from . import ROOT


def queue_order(exps=None) -> list[str]:
    """Every registered experiment (or those of ``exps``), each after the ones it reads
    (``register(requires=...)``); among those whose reads come earlier, cheapest first
    (``register(cost_rank=...)``, the full runs' costs; an unranked one after the ranked, ties
    in id order)."""
    exps = {e.id: e for e in (experiments.list_experiments() if exps is None else exps)}
    waiting = {eid: set(e.requires) for eid, e in exps.items()}
    for eid, reqs in waiting.items():
        if reqs - set(exps):
            raise ValueError(f"experiment {eid} reads unregistered {', '.join(sorted(reqs - set(exps)))}")

    def key(eid):
        rank = exps[eid].cost_rank
        return (math.inf if rank is None else rank, id_order(eid), eid)

    ready = [key(eid) for eid, reqs in waiting.items() if not reqs]
    heapq.heapify(ready)
    order = []
    while ready:
        eid = heapq.heappop(ready)[-1]
        order.append(eid)
        for other, reqs in waiting.items():
            if eid in reqs:
                reqs.discard(eid)
                if not reqs:
                    heapq.heappush(ready, key(other))
    if len(order) < len(exps):
        raise ValueError(f"experiments that read each other in a circle: {', '.join(sorted(set(exps) - set(order)))}")
    return order


#: The queue: cheapest first, every experiment after the ones it requires (:func:`queue_order`).
ORDER = queue_order()
#: Committed search checkpoints of unfinished runs (``--save-progress``).
SAVED = ROOT / "checkpoints"
#: The published runs (:mod:`fishjax.reproduce.publish`) and the page of their costs.
PUBLISHED = ROOT / "docs" / "results"
RUNS_PAGE = PUBLISHED.parent / "runs.md"
#: The reduced scale (``--reduced``): a look at chapters 6-8 in a fraction of the full runs'
#: time (the published results are all full; docs/runs.md gives their costs).
REDUCED = {"6.2": dict(runs=2, generations=100), "6.3": dict(runs=1, generations=40),
           "6.5": dict(runs=1, generations=6), **{e: dict(runs=4) for e in ("7.2", "7.4", "7.5", "7.6")},
           # ~30 min (docs/aquatic.md): 5 runs x 8 rounds, 10 x 10 exploration, 12 x 40 estimation
           "8.1": dict(runs=4),
           "7.7": dict(runs=5, rounds=8, action_population=10, action_generations=10, model_population=12,
                       model_generations=40, inference_every=14, inference_population=6, inference_generations=5)}


def _summary(directory: Path) -> dict | None:
    try:
        return json.loads((directory / "summary.json").read_text())
    except (OSError, ValueError):
        return None


def status(eid: str, root: Path, mode: str, overrides: dict) -> str:
    """'done', 'stale' (a prerequisite finished later), 'other settings' (same mode, other
    overrides: rerun in place, resuming its checkpoints, e.g. more generations), 'other mode',
    'old model' (computed on a model revision that changes this experiment) or 'to do'."""
    d = root / (f"{eid}-quick" if mode == "quick" else eid)
    s = _summary(d)
    if s is None:
        return "to do"
    if not revision.is_current(s):
        return "old model"
    if s.get("mode") != mode:
        return "other mode"
    if s.get("overrides", {}) != overrides:
        return "other settings"
    mine = (d / "summary.json").stat().st_mtime
    for req in experiments.get(eid).requires:
        rd = root / (f"{req}-quick" if mode == "quick" else req)
        if (rd / "summary.json").exists() and (rd / "summary.json").stat().st_mtime > mine:
            return "stale"
    return "done"


def published_status(eid: str, mode: str, published: Path = PUBLISHED) -> str:
    """What ``published`` holds of ``eid`` for a queue of ``mode``: 'published (rev N)' (a run of
    that mode, or a full one for a reduced queue, on a model revision that leaves the experiment as
    it is now: ``fishjax.revision``), 'stale (rev N)' (computed on a revision that changes it) or
    'to do'. A quick queue has no published runs."""
    s = _summary(published / eid)
    if s is None or mode == "quick" or s.get("mode") not in (mode, "full"):
        return "to do"
    return f"{'published' if revision.is_current(s) else 'stale'} (rev {revision.revision_of(s)})"


def saved_dir(eid: str, mode: str, root: Path | None = None) -> Path:
    """Where the checkpoints of an unfinished run are committed: ``checkpoints/<id>-<mode>``
    (wherever ``--out`` is: a fresh clone's results dir starts from them), or
    ``checkpoints/sensitivity/<tag>/<id>-<mode>`` for a sensitivity queue
    (``--out results/sensitivity/<tag>``)."""
    if root is not None and Path(root).resolve().parent.name == "sensitivity":
        return SAVED / "sensitivity" / Path(root).name / f"{eid}-{mode}"
    return SAVED / f"{eid}-{mode}"


def _copy_checkpoints(src: Path, dest: Path) -> int:
    files = sorted(src.glob("checkpoint_*.npz"))
    if files:
        dest.mkdir(parents=True, exist_ok=True)
    for f in files:
        shutil.copy2(f, dest / f.name)
    return len(files)


def save_progress(eid: str, out: Path, mode: str) -> int:
    """Copy the checkpoints of an unfinished run (no summary yet) to ``saved_dir``;
    returns how many were copied."""
    return 0 if _summary(out) is not None else _copy_checkpoints(out, saved_dir(eid, mode, out.parent))


def restore_progress(eid: str, out: Path, mode: str) -> int:
    """Start a run without checkpoints from the saved ones; returns how many were copied."""
    return 0 if any(out.glob("checkpoint_*.npz")) else _copy_checkpoints(saved_dir(eid, mode, out.parent), out)


def setting_overrides(items) -> dict:
    """``--set NAME=VALUE`` items as {name: value} (numbers parsed; each applies to the
    experiments that have that setting)."""
    out = {}
    for item in items or []:
        name, eq, value = item.partition("=")
        if not eq:
            sys.exit(f"--set takes NAME=VALUE, got {item!r}")
        try:
            out[name] = json.loads(value)
        except ValueError:
            out[name] = value
    return out


def main(argv=None, prog=None):
    ap = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    mode_group = ap.add_mutually_exclusive_group()
    mode_group.add_argument("--quick", action="store_true")
    mode_group.add_argument("--reduced", action="store_true", help="chapters 6-8 at the REDUCED scale")
    ap.add_argument("--chapter", type=int, help="only this chapter's experiments")
    ap.add_argument("--only", nargs="*", help="only these ids (still in queue order)")
    ap.add_argument("--out", default="results")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--force", action="store_true", help="rerun experiments that are done")
    ap.add_argument("--publish", action="store_true", help="publish each finished run to docs/")
    ap.add_argument("--list", action="store_true",
                    help="print the queue and exit: each experiment's state in --out, or, when it has no run "
                         "there, in --published: 'published (rev N)', 'stale (rev N)' (an older model) or 'to do'")
    ap.add_argument("--published", default=str(PUBLISHED), help="the published runs (default docs/results)")
    ap.add_argument("--costs", action="store_true",
                    help=f"write the cost table of the published runs into {RUNS_PAGE.name} beside them and exit")
    ap.add_argument("--set", nargs="*", metavar="NAME=VALUE",
                    help="setting overrides for the experiments that have the setting (a sensitivity run)")
    ap.add_argument("--cluster", default=None, metavar="ADDRESS",
                    help="run the experiments as tasks on a Dask scheduler (docs/distributed.md)")
    ap.add_argument("--workers", type=int, default=None, help="... or on a LocalCluster of N worker processes")
    ap.add_argument("--save-progress", action="store_true",
                    help=f"copy the checkpoints of unfinished runs to {SAVED.name}/ (commit them) and exit")
    args = ap.parse_args(argv)
    if args.costs:
        return write_costs(Path(args.published))
    root = Path(args.out)
    queue = [e for e in ORDER if (args.chapter is None or e.split(".")[0] == str(args.chapter))
             and (not args.only or e in args.only)]
    settings = setting_overrides(args.set)
    todo = []  # (eid, out, mode, overrides) to run, in queue order
    for eid in queue:
        over = REDUCED.get(eid, {}) if args.reduced else {}
        exp = experiments.get(eid)
        over = {**over, **{k: v for k, v in settings.items() if k in exp.full or k in exp.quick}}
        mode = "quick" if args.quick else ("reduced" if over else "full")
        state = status(eid, root, mode, over)
        out = root / (f"{eid}-quick" if args.quick else eid)
        if args.save_progress:
            if n := save_progress(eid, out, mode):
                print(f"[{eid}] saved {n} checkpoint(s) of the unfinished {mode} run to {saved_dir(eid, mode, root)}")
            continue
        if args.list:
            shown = published_status(eid, mode, Path(args.published)) if state == "to do" else state
            print(f"{eid:5s} {mode:8s} {shown:17s} {experiments.get(eid).description}")
            continue
        if state == "done" and not args.force:
            print(f"[{eid}] done, skipped ({root / eid})", flush=True)
            continue
        if state in ("other mode", "old model"):  # kept aside; an old model's checkpoints must not seed the run
            old = _summary(out)["mode"] if state == "other mode" else f"revision{revision.revision_of(_summary(out))}"
            aside = root / f"{out.name}-{old}"
            if aside.exists():
                sys.exit(f"[{eid}] {out} holds a {old} run and {aside} exists: move one of them away")
            shutil.move(str(out), str(aside))
            print(f"[{eid}] moved the {old} run to {aside}", flush=True)
        if n := restore_progress(eid, out, mode):
            print(f"[{eid}] resuming from {n} saved checkpoint(s) in {saved_dir(eid, mode, root)}", flush=True)
        todo.append((eid, out, mode, over))
    if args.list or args.save_progress:
        return

    def finished(eid, out, mode, s, seconds):
        print(f"[{eid}] {mode} run finished in {seconds:.0f} s -> {out}", flush=True)
        for r in s.get("rows", []):
            print(f"   {r['quantity']}: fishjax {r['fishjax']} | dissertation {r['dissertation']} | "
                  f"{r.get('verdict', '-')}", flush=True)
        if args.publish and not args.quick:
            from . import publish

            publish.main(["--results", str(root)])
            shutil.rmtree(saved_dir(eid, mode, root), ignore_errors=True)

    if args.cluster or args.workers:
        return run_on_cluster(todo, args, finished)
    for eid, out, mode, over in todo:
        t0 = time.time()
        s = experiments.run_experiment(eid, out, quick=args.quick, seed=args.seed, resume=True, **over)
        finished(eid, out, mode, s, time.time() - t0)


def write_costs(published: Path = PUBLISHED) -> None:
    """The generated block of ``runs.md`` beside ``published``: every published run's size,
    member-steps and recorded wall, with the rates of benchmarks/results/reproduction_cost.json."""
    from .. import report

    page = published.parent / "runs.md"
    report.write_block(report.cost_table(report.load_summaries(published), report.load_measured(published)), page)
    print(f"wrote the cost table of {published} into {page}")


def run_on_cluster(todo, args, finished):
    """The queue's experiments as Dask tasks (``fishjax.experiments.cluster_queue.run_experiments``)."""
    from ..cluster import connect
    from ..experiments.cluster_queue import run_experiments

    client, owned = connect(args.cluster, args.workers)
    try:
        run_experiments(client, todo, quick=args.quick, seed=args.seed, finished=finished)
    finally:
        for obj in owned:
            obj.close()


if __name__ == "__main__":  # python -m fishjax.reproduce.queue (a sensitivity queue's subprocess)
    sys.exit(main())
