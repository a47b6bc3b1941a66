"""Rewrite, once, the EEA and mode-discovery checkpoints of fishjax 0.8 and earlier in the
format of :mod:`fishjax.search.checkpoint`, in place:

    python scripts/migrate_checkpoints.py docs/results [--dry-run]   # a results root or run directories

Those formats record no identity (model revision, readings, settings), so a run resuming from
them refuses them, and a published run could not be re-derived from its published checkpoints.
A run directory's are stamped with the identity that ``fishjax run <id> --resume`` with the
settings of its ``summary.json`` computes today (``experiments.common.identity``), and only if
the run is on the current model (``revision.is_current``: computed on the current revision, or
on one whose later revisions leave its experiment unchanged). A run on an older model is
refused, to be re-run rather than stamped. A discovery checkpoint records its settings and key
(``modes.discovery.migrate_legacy``); an EEA checkpoint holds its key and target, and its
settings are those the experiment builds from the run's (:data:`EEAS`, ``EEA.migrate_legacy``).
Checkpoints in the format already, and the other files named ``checkpoint_*`` (8.1's finished
missions and figure data), are left as they are. The command prints the ``fishjax run`` that
re-derives each migrated run.
"""
from __future__ import annotations

import argparse
import json
import shlex
from pathlib import Path

from .. import experiments, readings, revision, verdicts
from ..experiments.common import identity
from ..modes import discovery
from ..report import DRIVING
from ..search import checkpoint


class MigrationRefused(ValueError):
    """A run whose checkpoints may not be stamped: not on the current model, without a summary,
    or with a checkpoint of an EEA this module does not know."""


def _eea_7_7(cfg, name: str):
    from ..experiments.chapter7 import e7_7

    treatment = name.split("_")[1]  # checkpoint_<treatment>_<run>.npz
    if treatment not in e7_7.TREATMENTS:
        raise MigrationRefused(f"{name}: not a 7.7 checkpoint (checkpoint_<{'|'.join(e7_7.TREATMENTS)}>_<run>.npz)")
    return e7_7.eea_settings(cfg, treatment)


def _eea_8_1(cfg, name: str):
    from ..experiments.chapter8 import e8_1

    return e8_1.settings(cfg).eea  # checkpoint_eea_<case>_<run>.npz: every case's EEA has the run's settings


#: experiment id -> (the run's settings, a checkpoint's file name) -> the EEA that wrote it.
EEAS = {"7.7": _eea_7_7, "8.1": _eea_8_1}


def settings_of(summary: dict) -> dict:
    """The settings (``cfg``) of ``fishjax run <id> --resume`` re-deriving the run of ``summary``:
    the experiment's full (or quick) settings with the summary's overrides, then its recorded
    config (which a setting's default changed since would need as ``--set``: :func:`command`)."""
    exp = experiments.get(summary["id"])
    quick = summary.get("mode") == "quick"
    cfg = exp.settings(quick, **{k: exp.check_setting(k, v) for k, v in (summary.get("overrides") or {}).items()})
    cfg.update({k: v for k, v in (summary.get("config") or {}).items() if k not in DRIVING})
    cfg.update(resume=True, progress=True, quick_mode=quick)
    return cfg


def identity_of(summary: dict) -> str:
    """The identity a resumed run of ``summary``'s settings and readings passes its searches
    today; :class:`MigrationRefused` unless the run is on the current model."""
    if not revision.is_current(summary):
        r = revision.revision_of(summary)
        later = [n for n in range(r + 1, revision.MODEL_REVISION + 1)
                 if revision.parts_of(summary.get("id")) & revision.CHANGED.get(n, frozenset(revision.PARTS))]
        raise MigrationRefused(f"{summary.get('id')} was computed on model revision {r}, and revision "
                               f"{', '.join(map(str, later))} changed the model it uses: re-run it on the current "
                               f"model (revision {revision.MODEL_REVISION}) rather than stamp its checkpoints")
    with readings.use(**(summary.get("readings") or {})):
        return identity(settings_of(summary))


def command(directory, summary: dict) -> str:
    """The ``fishjax run`` that re-derives the run of ``summary`` from its checkpoints in ``directory``."""
    quick = summary.get("mode") == "quick"
    default = experiments.get(summary["id"]).settings(quick)
    sets = [f"--set {k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in sorted(settings_of(summary).items())
            if k not in DRIVING and (k not in default or default[k] != v)]
    env = f"FISHJAX_READINGS={readings.as_text(summary['readings'])} " if summary.get("readings") else ""
    return " ".join([f"{env}fishjax run {summary['id']}", *(["--quick"] if quick else []),
                     *([f"--seed {summary['seed']}"] if summary.get("seed", 0) else []), "--resume",
                     f"--out {shlex.quote(str(directory))}", *sets])


def _kind(arrays: dict | None) -> str | None:
    """"discovery" or "eea" for a checkpoint in their older formats, else None."""
    if arrays is None:
        return None
    if "meta" in arrays and "state_0" in arrays:
        return "discovery"
    if "leaf_0" in arrays and "leaf_paths" not in arrays:
        return "eea"
    return None  # not a search checkpoint (e.g. 8.1's finished missions)


def plan(directory) -> list[tuple[Path, str]]:
    """The checkpoints of ``directory`` in an older format, with their kind."""
    out = []
    for path in sorted(Path(directory).glob("checkpoint_*.npz")):
        kind = _kind(checkpoint.legacy(path))
        if kind:
            out.append((path, kind))
    return out


def migrate_run(directory, dry_run: bool = False) -> list[tuple[Path, str]]:
    """Migrate the older-format checkpoints of the run in ``directory`` in place (module
    docstring); returns them with their kind. :class:`MigrationRefused`, before any is written,
    for a run not on the current model, without a summary.json, or with an EEA checkpoint of an
    experiment not in :data:`EEAS`; ``CheckpointError`` for a checkpoint that does not fit (those
    before it are migrated: each is rewritten atomically)."""
    directory = Path(directory)
    todo = plan(directory)
    if not todo:
        return []
    path = directory / "summary.json"
    if not path.is_file():
        raise MigrationRefused(f"{directory} has no summary.json: the settings its checkpoints belong to are unknown")
    summary = json.loads(path.read_text())
    ident = identity_of(summary)
    cfg = settings_of(summary)
    if any(kind == "eea" for _, kind in todo) and summary["id"] not in EEAS:
        raise MigrationRefused(f"{directory}: EEA checkpoints of experiment {summary['id']}, whose EEA settings this "
                               f"migration does not know (fishjax.reproduce.migrate.EEAS: {', '.join(EEAS)})")
    eeas = {p: EEAS[summary["id"]](cfg, p.stem) for p, kind in todo if kind == "eea"}
    if not dry_run:
        for p, kind in todo:
            if kind == "eea":
                eeas[p].migrate_legacy(p, ident)
            else:
                discovery.migrate_legacy(p, ident)
    return todo


def _run_dirs(paths) -> list[Path]:
    out = []
    for p in map(Path, paths):
        if (p / "summary.json").is_file() or any(p.glob("checkpoint_*.npz")):
            out.append(p)
        else:
            out += sorted((d for d in p.iterdir() if d.is_dir()), key=lambda d: verdicts.id_order(d.name))
    return out


def main(argv=None, prog=None) -> int:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("paths", nargs="*", default=["docs/results"], help="run directories or results roots")
    ap.add_argument("--dry-run", action="store_true", help="list what would be migrated; write nothing")
    args = ap.parse_args(argv)
    refused = 0
    for d in _run_dirs(args.paths):
        try:
            done = migrate_run(d, dry_run=args.dry_run)
        except (MigrationRefused, checkpoint.CheckpointError) as err:
            print(f"{d}: not migrated: {err}")
            refused += 1
            continue
        if done:
            kinds = sorted({k for _, k in done})
            print(f"{d}: {'would migrate' if args.dry_run else 'migrated'} {len(done)} {' and '.join(kinds)} "
                  f"checkpoint(s); re-derive with: {command(d, json.loads((d / 'summary.json').read_text()))}")
    return 1 if refused else 0
