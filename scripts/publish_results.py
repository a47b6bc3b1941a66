"""Copy the small outputs of full / reduced runs (summary.json, controller.json, figures)
from results/<id>/ into docs/results/<id>/ and regenerate the experiment table of
docs/REPRODUCTION.md (``fishjax report --into``). Bulky raw data (data.npz) stays in
results/; the small search checkpoints are copied so a later session can resume.

    python scripts/publish_results.py [--results results] [--docs docs]
"""
from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from fishjax import cli

#: Search checkpoints are a few kB: publishing them lets a fresh clone resume a reduced run
#: towards the full size (copy them back into results/<id>/ and add --resume).
KEEP = ("summary.json", "controller.json", "*.png", "checkpoint_*.npz")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", default="results")
    ap.add_argument("--docs", default="docs")
    args = ap.parse_args(argv)
    dest_root = Path(args.docs) / "results"
    for summary in sorted(Path(args.results).glob("*/summary.json")):
        src = summary.parent
        if src.name.endswith("-quick"):
            continue
        dest = dest_root / src.name
        dest.mkdir(parents=True, exist_ok=True)
        for pattern in KEEP:
            for f in src.glob(pattern):
                shutil.copy2(f, dest / f.name)
        print(f"published {src} -> {dest}")
    cli.publish(cli.report(dest_root, write=False), Path(args.docs) / "REPRODUCTION.md")


if __name__ == "__main__":
    main()
