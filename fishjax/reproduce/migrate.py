"""Rewrite, once, the EEA and mode-discovery checkpoints of fishjax 0.8 and earlier in the
format of :mod:`fishjax.search.checkpoint`, and stamp the search-driver checkpoints written before
checkpoints recorded an identity, in place:

    python scripts/migrate_checkpoints.py docs/results [--dry-run]   # a results root or run directories

Those formats record no identity (model revision, readings, settings), so a run resuming from
them refuses them, and a published run could not be re-derived from its published checkpoints.
A run directory's checkpoints are stamped with the identity that ``fishjax run <id> --resume`` with the
settings of its ``summary.json`` computes today (``experiments.common.identity``), and only if
the run is on the current model (``revision.is_current``: computed on the current revision, or
on one whose later revisions leave its experiment unchanged). A run on an older model is
refused, to be re-run rather than stamped. A discovery checkpoint records its settings and key
(``modes.discovery.migrate_legacy``); an EEA checkpoint holds its key and target, and its
settings are those the experiment builds from the run's (:data:`EEAS`, ``EEA.migrate_legacy``),
and its best model must be the one the published run reports (7.7's ``best_genes``, 8.1's
``self_model``). A driver checkpoint (``search.run``) without an identity (a fingerprint
``<algorithm>|<problem>|<dimensions>|R=<replicates>``) gets that identity appended, its leaves,
keys, generation and records kept as written (:func:`stamp_driver`), and only if its records are
those of the published run where its data show them (:data:`DRIVER_RECORDS`). An EEA checkpoint of a
mission the summary records as undetected (8.1) is not part of the published run and is left as
it is, reported. Checkpoints in the format already (and driver checkpoints with an identity),
and the other files named ``checkpoint_*`` (8.1's finished missions and figure data), are left
as they are too. A run's checkpoints are migrated all or none. The command prints the
``fishjax run`` that re-derives each migrated run.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shlex
from pathlib import Path

import jax
import numpy as np

from .. import experiments, readings, revision, verdicts
from ..experiments.common import identity
from ..modes import discovery
from ..report import DRIVING
from ..search import checkpoint
from . import ROOT


class MigrationRefused(ValueError):
    """A run whose checkpoints may not be stamped: not on the current model, without a summary,
    or with an EEA checkpoint this module does not know or whose best model is not the
    published one."""


def _eea_7_7(cfg, summary: dict, directory: Path, name: str):
    """Treatment ``t``'s EEA for ``checkpoint_<t>_<run>.npz``; its best model must be the run's
    published ``best_genes_<t>`` (data.npz)."""
    import jax.numpy as jnp

    from ..experiments.chapter7 import e7_7

    _, treatment, r = name.split("_")
    if treatment not in e7_7.TREATMENTS or not r.isdigit():
        raise MigrationRefused(f"{name}: not a 7.7 checkpoint (checkpoint_<{'|'.join(e7_7.TREATMENTS)}>_<run>.npz)")
    data = directory / "data.npz"
    if not data.is_file():
        return e7_7.eea_settings(cfg, treatment), None
    with np.load(data) as z:
        if f"best_genes_{treatment}" not in z.files:
            return e7_7.eea_settings(cfg, treatment), None
        genes = z[f"best_genes_{treatment}"][int(r)]
    return e7_7.eea_settings(cfg, treatment), \
        lambda st: np.array_equal(np.asarray(st.models.population[jnp.argmin(st.models.fitness)]), genes)


def _eea_8_1(cfg, summary: dict, directory: Path, name: str):
    """The run's EEA for ``checkpoint_eea_<case>_<run>.npz`` of a mission the summary records as
    detected, whose self-model must be its best model; None for one it records as undetected:
    that mission ran no EEA, so the file is a leftover of an earlier computation, not part of the
    published run."""
    from ..experiments.chapter8 import e8_1

    stem, _, r = name.removeprefix("checkpoint_eea_").rpartition("_")
    entry = {e8_1._slug(c): e for c, e in (summary.get("cases") or {}).items()}.get(stem)
    if entry is None or not r.isdigit() or int(r) >= len(entry["detected_at"]) or entry["detected_at"][int(r)] is None:
        return None
    ee = e8_1.settings(cfg).eea
    return ee, lambda st: np.asarray(ee.best(st).row()).tolist() == entry["self_model"][int(r)]


#: experiment id -> (the run's settings, its summary, its directory, a checkpoint's file name) ->
#: (the EEA that wrote the checkpoint, a test that its state is the one behind the published
#: numbers, or None), or None for a file that is not part of the published run (left as it is).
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


#: experiment id -> {a record of its driver checkpoints: the data.npz array it must equal}: a
#: checkpoint whose records are not the published run's (written by an earlier computation, e.g.
#: 5.1's of revision 2 beside its revision-3 data) is not stamped.
DRIVER_RECORDS = {"5.1": {"hist_genomes": "genes", "hist_objectives": "objectives", "hist_constraints": "constraints"}}


def _check_driver(summary: dict, directory: Path, path: Path) -> None:
    """:class:`MigrationRefused` unless the driver checkpoint at ``path`` holds the records behind
    the published run (:data:`DRIVER_RECORDS`)."""
    pairs = DRIVER_RECORDS.get(summary["id"], {})
    if not pairs:
        return
    data = directory / "data.npz"
    with np.load(path, allow_pickle=False) as z, np.load(data, allow_pickle=False) as d:
        for rec, name in pairs.items():
            if not np.array_equal(z[f"rec_{rec}"], d[name], equal_nan=True):
                raise MigrationRefused(f"{path}: its {rec} are not the published run's ({data.name} {name}): the "
                                       f"checkpoint is of an earlier computation; re-run {summary['id']} rather than "
                                       f"stamp it")


#: The fingerprint parts of a driver checkpoint (``search.driver._fingerprint``) besides its identity.
DRIVER_PARTS = ("algorithm", "problem", "dimensions", "replicates")
_DRIVER_TAIL = re.compile(r"\|(\d+)\|R=(\d+)$")  # "|<dimensions>|R=<replicates>", the end of one without identity


def _driver_parts(path) -> dict | None:
    """The fingerprint parts of the driver checkpoint at ``path`` if it records no identity
    (written before checkpoints recorded one), else None (one with an identity, or not a
    driver checkpoint)."""
    with np.load(path, allow_pickle=False) as z:
        if not all(k in z.files for k in ("generation", "keys", "fingerprint", "rec_best")):
            return None
        text = str(z["fingerprint"])
        parts = json.loads(str(z["fingerprint_parts"])) if "fingerprint_parts" in z.files else None
    if parts is not None:
        return parts if tuple(parts) == DRIVER_PARTS else None
    end = _DRIVER_TAIL.search(text)
    algorithm, _, problem = text[:end.start()].rpartition("|") if end else ("", "", "")
    if not algorithm or not problem:
        return None
    dims, reps = end.group(1), f"R={end.group(2)}"
    return dict(algorithm=algorithm, problem=problem, dimensions=dims, replicates=reps)


def stamp_driver(path, ident: str) -> bool:
    """Append ``ident`` to the fingerprint of the identity-less driver checkpoint at ``path``, in
    place (atomically): the fingerprint a run of ``identity=ident`` computes (its parts, and the
    same joined by ``|``); every other array is kept as written. False (untouched) if it is not one."""
    parts = _driver_parts(path)
    if parts is None:
        return False
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    parts = dict(parts, identity=ident)
    arrays["fingerprint"] = np.str_("|".join(parts.values()))
    arrays["fingerprint_parts"] = np.str_(json.dumps(parts))
    tmp = Path(f"{path}.tmp{os.getpid()}")
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    tmp.replace(path)
    return True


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
    """The checkpoints of ``directory`` to migrate, with their kind: in an older format
    ("discovery", "eea"), or driver checkpoints without an identity ("driver")."""
    out = []
    for path in sorted(Path(directory).glob("checkpoint_*.npz")):
        arrays = checkpoint.legacy(path)
        kind = _kind(arrays) if arrays is not None else ("driver" if _driver_parts(path) is not None else None)
        if kind:
            out.append((path, kind))
    return out


def migrate_run(directory, dry_run: bool = False) -> tuple[list[tuple[Path, str]], list[Path]]:
    """Migrate the older-format and identity-less checkpoints of the run in ``directory`` in place (module
    docstring): returns those migrated, with their kind, and those left as they are (not part of
    the published run: :data:`EEAS`). All or none: :class:`MigrationRefused` for a run not on the
    current model, without a summary.json, with an EEA checkpoint of an experiment not in
    :data:`EEAS` or one whose state is not the one behind the published numbers;
    ``CheckpointError`` for a checkpoint that does not fit its settings."""
    directory = Path(directory)
    todo = plan(directory)
    if not todo:
        return [], []
    path = directory / "summary.json"
    if not path.is_file():
        raise MigrationRefused(f"{directory} has no summary.json: the settings its checkpoints belong to are unknown")
    summary = json.loads(path.read_text())
    ident, cfg = identity_of(summary), settings_of(summary)
    if any(kind == "eea" for _, kind in todo) and summary["id"] not in EEAS:
        raise MigrationRefused(f"{directory}: EEA checkpoints of experiment {summary['id']}, whose EEA settings this "
                               f"migration does not know (fishjax.reproduce.migrate.EEAS: {', '.join(EEAS)})")
    for p, kind in todo:
        if kind == "driver":
            _check_driver(summary, directory, p)
    eeas = {p: EEAS[summary["id"]](cfg, summary, directory, p.stem) for p, kind in todo if kind == "eea"}
    left = [p for p, got in eeas.items() if got is None]
    todo = [(p, kind) for p, kind in todo if p not in left]
    if dry_run:
        return todo, left
    originals = {p: p.read_bytes() for p, _ in todo}
    try:
        for p, kind in todo:
            if kind == "discovery":
                discovery.migrate_legacy(p, ident)
                continue
            if kind == "driver":
                stamp_driver(p, ident)
                continue
            ee, check = eeas[p]
            ee.migrate_legacy(p, ident)
            like = ee.init(jax.random.key(0), ee.plant.decode_model(np.zeros(len(ee.plant.model_bounds))))
            if check is not None and not check(checkpoint.load_checkpoint(p, like)[0]):
                raise MigrationRefused(f"{p}: its best model is not the one the published run reports: not stamped")
    except BaseException:
        for p, data in originals.items():  # none migrated
            tmp = p.with_name(p.name + ".restore")
            tmp.write_bytes(data)
            tmp.replace(p)
        raise
    return todo, left


def _run_dirs(paths) -> list[Path]:
    out = []
    for p in map(Path, paths):
        if not p.is_dir():
            raise MigrationRefused(f"{p} is not a directory (a run's, or a results root of runs)")
        if (p / "summary.json").is_file() or any(p.glob("checkpoint_*.npz")):
            out.append(p)
        else:
            out += sorted((d for d in p.iterdir() if d.is_dir()), key=lambda d: verdicts.id_order(d.name))
    return out


def main(argv=None, prog=None) -> int:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("paths", nargs="*", default=[str(ROOT / "docs" / "results")],
                    help="run directories or results roots (default: the checkout's docs/results)")
    ap.add_argument("--dry-run", action="store_true", help="list what would be migrated; write nothing")
    args = ap.parse_args(argv)
    refused = 0
    try:
        dirs = _run_dirs(args.paths)
    except MigrationRefused as err:
        ap.error(str(err))
    for d in dirs:
        try:
            done, left = migrate_run(d, dry_run=args.dry_run)
        except (MigrationRefused, checkpoint.CheckpointError) as err:
            print(f"{d}: not migrated: {err}")
            refused += 1
            continue
        if done:
            kinds = sorted({k for _, k in done})
            print(f"{d}: {'would migrate' if args.dry_run else 'migrated'} {len(done)} {' and '.join(kinds)} "
                  f"checkpoint(s); re-derive with: {command(d, json.loads((d / 'summary.json').read_text()))}")
        if left:
            print(f"{d}: left {len(left)} older-format checkpoint(s) not part of the published run (leftovers of an "
                  f"earlier computation, which a run reading them would refuse): {', '.join(p.name for p in left)}")
    return 1 if refused else 0
