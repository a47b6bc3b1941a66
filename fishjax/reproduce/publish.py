"""Copy the small outputs of full / reduced runs (summary.json, controller.json, figures)
from results/<id>/ into docs/results/<id>/ and regenerate the generated block of
docs/REPRODUCTION.md (verdict counts per chapter and every row, from the published
summaries only), the cost table of docs/runs.md and docs/sensitivity.md. Bulky raw data (data.npz) stays in results/ (except the figure data of an experiment drawn from it, ``fishjax plot``); the small search checkpoints
are copied so a fresh clone can resume, and chapter 7's modes, limits and sweep (its data
product, ~2 MB compressed) are copied whole.

A derived run (one that read another's output) records the summary it read (``sources``: id,
settings fingerprint, commit); it is refused when that differs from the published summary of
its source, so a published result never rests on a source that is not the published one.

``--rejudge`` re-derives every published verdict from the published numbers with the
current verdict functions (``fishjax.verdicts``) and rewrites the published summary.json /
summary.md rows -- no simulation; a claim whose numbers a summary lacks becomes
"stale: needs re-run".

    fishjax publish [--results results] [--docs docs] [--rejudge]

(``python scripts/publish_results.py`` takes the same arguments.)
"""
from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from .. import experiments, report, verdicts
from . import sensitivity

#: Search checkpoints are a few kB: publishing them lets a fresh clone resume a reduced run
#: towards the full size (copy them back into results/<id>/ and add --resume).
MAX_CHECKPOINT_BYTES = 5_000_000  # a checkpoint that carries a whole history (4.1: 88 MB) stays out of git
KEEP = ("summary.json", "controller.json", "*.png", "checkpoint_*.npz", "mode.json", "mode.npz", "sweep.json",
        "sweep.npz", "boundary.npz")
#: An experiment whose figures are drawn from its data (``experiments.figures``) publishes that
#: data too, so ``fishjax plot ID`` redraws them from docs/results/ID.
MAX_FIGURE_DATA_BYTES = 10_000_000


def rejudge(dest_root: Path) -> int:
    """Re-judge every published summary in place; returns how many changed."""
    changed = 0
    for path in sorted(dest_root.glob("*/summary.json")):
        s = json.loads(path.read_text())
        new = verdicts.rejudge(s)
        if new.get("rows") != s.get("rows"):
            path.write_text(json.dumps(new, indent=1, default=float))
            if (path.parent / "summary.md").exists():
                (path.parent / "summary.md").write_text(report.markdown_summary(new))
            changed += 1
    return changed


def main(argv=None, prog=None):
    ap = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", default="results")
    ap.add_argument("--docs", default="docs")
    ap.add_argument("--rejudge", action="store_true", help="re-derive the published verdicts (no simulation)")
    args = ap.parse_args(argv)
    dest_root = Path(args.docs) / "results"
    ids = {e.id for e in experiments.list_experiments()}
    refused = []
    for summary in sorted(Path(args.results).glob("*/summary.json"), key=lambda p: verdicts.id_order(p.parent.name)):
        src = summary.parent
        if src.name not in ids:  # <id>-quick, and runs moved aside (<id>-revision2, <id>-reduced, ...)
            continue
        problems = report.provenance_problems(json.loads(summary.read_text()), dest_root)
        if problems:  # sources first (id order), so a source published in this call counts
            refused += problems
            print("  not published: " + "; ".join(problems))
            continue
        dest = dest_root / src.name
        dest.mkdir(parents=True, exist_ok=True)
        for pattern in KEEP:
            for f in src.glob(pattern):
                if f.name.startswith("checkpoint_") and f.stat().st_size > MAX_CHECKPOINT_BYTES:
                    print(f"  not published: {f} ({f.stat().st_size / 1e6:.0f} MB; its history stays in results/)")
                    continue
                shutil.copy2(f, dest / f.name)
        data = src / experiments.FIGURE_DATA
        if experiments.has_figures(src.name) and data.exists():
            if data.stat().st_size <= MAX_FIGURE_DATA_BYTES:
                shutil.copy2(data, dest / data.name)
            else:
                print(f"  not published: {data} ({data.stat().st_size / 1e6:.0f} MB; `fishjax plot` needs --from results/)")
        print(f"published {src} -> {dest}")
    if args.rejudge:
        print(f"re-judged: {rejudge(dest_root)} summaries changed")
    report.publish(report.report(dest_root, write=False, figures="results/"), Path(args.docs) / "REPRODUCTION.md")
    report.write_block(report.cost_table(report.load_summaries(dest_root), report.load_measured(dest_root)),
                       Path(args.docs) / "runs.md")
    sensitivity.write(Path(args.docs))  # its primary column is the published table's
    if refused:
        raise SystemExit(f"{len(refused)} derived run(s) not published: their sources differ from the published ones")
