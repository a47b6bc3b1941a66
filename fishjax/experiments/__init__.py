"""Experiment registry: one decorated ``run(config, out_dir, key) -> summary`` per dissertation row.

    @register("3.2", "hill climber on Young's modulus", full={...}, quick={...})
    def run(config, out_dir, key): ...

``list_experiments()`` gives the registered experiments in id order; ``get(id)`` one of them.
``run_experiment(id, ...)`` merges the settings, times the run, judges its claims
(:func:`fishjax.verdicts.judge`, from the summary's numbers only) and writes ``summary.json``.
One module per experiment id, grouped by chapter: ``chapter3/e3_2.py`` registers "3.2"
(every module of the package is imported, whatever its name: the decorator alone registers,
and its ``requires=`` / ``model=`` / ``cost_rank=`` place the experiment in the run queue and
under the model revisions); helpers shared by all live in ``common.py``, those of one chapter in
its package (``chapter3``, ``chapter7``; chapter 6's in ``chapter6/speed_control.py``). Run them from the shell with ``fishjax run ID [--quick]`` (see :mod:`fishjax.cli`).
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .. import engine, readings
from ..revision import MODEL_REVISION
from ..verdicts import id_order

_REGISTRY: dict[str, "Experiment"] = {}


@dataclass(frozen=True)
class Experiment:
    id: str
    description: str
    fn: Callable
    full: dict = field(default_factory=dict)
    quick: dict = field(default_factory=dict)
    requires: tuple = ()  # ids whose results (sibling directories) this experiment reads
    model: frozenset | None = None  # the parts of the model it uses (fishjax.revision.PARTS; None: all)
    cost_rank: float | None = None  # its place in the cheapest-first run queue (None: after the ranked ones)

    def settings(self, quick: bool = False, **overrides) -> dict:
        cfg = dict(self.quick if quick else self.full)
        cfg.update({k: v for k, v in overrides.items() if v is not None})
        return cfg

    def check_setting(self, key: str, value):
        """``value`` checked against the kind of setting ``key``'s full/quick defaults, and
        normalised (an integral float for an integer setting becomes an int, an int for a
        float setting a float). Integer settings are counts (>= 0); numbers must be finite;
        a list takes the kind of its default's elements. Raises ValueError naming the
        setting. Keys without a default pass unchanged."""
        defaults = [d[key] for d in (self.full, self.quick) if key in d]
        kinds = {type(d) for d in defaults if d is not None}
        if not kinds or (value is None and len(kinds) < len(defaults)):
            return value  # no default to go by, or None where a default is None
        shown = ", ".join(f"{mode} {d[key]!r}" for mode, d in (("full", self.full), ("quick", self.quick)) if key in d)
        where = f"setting {key!r} of {self.id} (default: {shown})"
        if kinds <= {bool}:
            if isinstance(value, bool):
                return value
            raise ValueError(f"{where} is true or false, got {value!r}")
        if kinds <= {int}:
            if isinstance(value, float) and math.isfinite(value) and value == int(value):
                value = int(value)
            if not isinstance(value, int) or isinstance(value, bool):
                raise ValueError(f"{where} is an integer, got {value!r}")
            if value < 0:
                raise ValueError(f"{where} is a count (an integer >= 0), got {value!r}")
            return value
        if kinds <= {int, float}:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"{where} is a finite number, got {value!r}")
            return float(value)
        if kinds <= {str}:
            if not isinstance(value, str):
                raise ValueError(f"{where} is a text, got {value!r}")
            return value
        if kinds <= {list, tuple}:
            if not isinstance(value, (list, tuple)):
                raise ValueError(f"{where} is a list, e.g. [1, 2], got {value!r}")
            items = [x for d in defaults for x in d]
            if items and all(isinstance(x, str) for x in items):
                bad = [x for x in value if not isinstance(x, str)]
            elif items and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in items):
                bad = [x for x in value if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)]
            else:
                bad = []
            if bad:
                kind = "texts" if isinstance(items[0], str) else "finite numbers"
                raise ValueError(f"{where} is a list of {kind}, got {value!r}")
            return list(value)
        if not isinstance(value, tuple(kinds)):
            raise ValueError(f"{where} is a {' or '.join(sorted(k.__name__ for k in kinds))}, got {value!r}")
        return value

    def parse_setting(self, key: str, text: str):
        """The value of ``--set key=text``: a text setting takes ``text`` as it is; any
        other is parsed as JSON (e.g. ``30``, ``2.5``, ``true``, ``[0.3, 0.6]``) and checked
        by :meth:`check_setting`. Raises ValueError naming the setting."""
        if key not in self.full:
            raise ValueError(f"{key!r} is not a setting of {self.id}; settings: {', '.join(self.full)}")
        kinds = {type(d[key]) for d in (self.full, self.quick) if key in d and d[key] is not None}
        if kinds == {str}:
            return text
        try:
            value = json.loads(text)
        except ValueError:
            if not kinds:
                return text  # no typed default: free text
            value = text
        return self.check_setting(key, value)


_FIGURES: dict[str, Callable] = {}
FIGURE_DATA = "data.npz"  # what a figures function reads (beside summary.json's config)


def figures(eid: str):
    """Decorator registering ``fn(data, config, out_dir) -> [file names]``, the function that
    draws experiment ``eid``'s figures from its ``data.npz`` arrays (``data``: a mapping) and
    its settings: the run calls it through :func:`draw`, ``fishjax plot`` through
    :func:`redraw`, so a figure can be restyled without simulating again."""

    def deco(fn):
        if eid in _FIGURES:
            raise ValueError(f"figures of {eid} registered twice")
        _FIGURES[eid] = fn
        return fn

    return deco


def draw(eid: str, data: dict, config: dict, out_dir) -> list[str]:
    """Write ``data`` (arrays) to ``out_dir/data.npz`` and draw ``eid``'s figures from it
    (exactly what :func:`redraw` does later); returns the file names written."""
    out = Path(out_dir)
    np.savez_compressed(out / FIGURE_DATA, **data)
    return [FIGURE_DATA] + _draw_from(eid, out / FIGURE_DATA, config, out)  # what a redraw will see


def _draw_from(eid: str, data_file: Path, config: dict, out: Path) -> list[str]:
    with np.load(data_file) as z:
        return list(_FIGURES[eid](dict(z), config, out))


def redraw(eid: str, directory, out_dir=None) -> list[str]:
    """Draw ``eid``'s figures again from ``directory``'s ``data.npz`` and ``summary.json``
    (default into ``directory``), without simulating; returns the file names written."""
    if eid not in _REGISTRY:
        raise KeyError(f"unknown experiment {eid!r}; known: {', '.join(sorted(_REGISTRY))}")
    if eid not in _FIGURES:
        raise ValueError(f"{eid}'s figures are still drawn inside its run, not from data: rerun it "
                         f"(experiments with figures from data: {', '.join(sorted(_FIGURES))})")
    d = Path(directory)
    for name in (FIGURE_DATA, "summary.json"):
        if not (d / name).exists():
            raise FileNotFoundError(f"{d / name} not found: {eid}'s figures are drawn from its {FIGURE_DATA} "
                                    "and summary.json (a finished run's directory, e.g. docs/results/<id>)")
    config = json.loads((d / "summary.json").read_text()).get("config", {})
    out = Path(out_dir) if out_dir is not None else d
    out.mkdir(parents=True, exist_ok=True)
    return _draw_from(eid, d / FIGURE_DATA, config, out)


def has_figures(eid: str) -> bool:
    """True when ``eid``'s figures are drawn from its data (``fishjax plot`` can redraw them)."""
    return eid in _FIGURES


_SWIMS: dict[str, tuple[Callable, float, float]] = {}


def swims(eid: str, *, duration: float, record_dt: float):
    """Decorator registering ``fn(data, config, directory, duration, record_dt) ->
    fishjax.plot.Swim``: experiment ``eid``'s published best design swimming again, from
    its ``data.npz`` arrays, its settings and (for what it read from other runs)
    ``directory``, for ``duration`` s with a frame every ``record_dt`` s (defaults given
    here). ``fishjax animate ID`` calls it through :func:`recorded_swim`."""

    def deco(fn):
        if eid in _SWIMS:
            raise ValueError(f"swim of {eid} registered twice")
        _SWIMS[eid] = (fn, float(duration), float(record_dt))
        return fn

    return deco


def has_swim(eid: str) -> bool:
    """True when ``eid`` registers a swim (``fishjax animate`` can animate it)."""
    return eid in _SWIMS


def swim_ids() -> list[str]:
    """The experiments that register a swim, in id order."""
    return sorted(_SWIMS, key=id_order)


def recorded_swim(eid: str, directory, *, duration: float | None = None, record_dt: float | None = None):
    """The ``fishjax.plot.Swim`` of ``eid``'s best design as ``directory``'s run (its
    ``data.npz`` and ``summary.json``) found it, simulated again for ``duration`` s with a
    frame every ``record_dt`` s (defaults: the registration's)."""
    if eid not in _SWIMS:
        raise KeyError(f"{eid} registers no swim; experiments with one: {', '.join(swim_ids())}")
    d = Path(directory)
    for name in (FIGURE_DATA, "summary.json"):
        if not (d / name).exists():
            raise FileNotFoundError(f"{d / name} not found: {eid}'s swim is its best design in {FIGURE_DATA} "
                                    "and summary.json (a finished run's directory, e.g. docs/results/<id>)")
    fn, d_default, r_default = _SWIMS[eid]
    config = json.loads((d / "summary.json").read_text()).get("config", {})
    with np.load(d / FIGURE_DATA) as z:
        data = dict(z)
    return fn(data, config, d, d_default if duration is None else float(duration),
              r_default if record_dt is None else float(record_dt))


def register(eid: str, description: str, *, full: dict | None = None, quick: dict | None = None,
             requires: tuple = (), model: tuple | None = None, cost_rank: float | None = None):
    """Decorator registering ``fn(config, out_dir, key) -> summary dict`` under ``eid``: all an
    experiment needs besides its judge (any module of this package that calls it registers).
    ``requires``: ids whose results this one reads from sibling directories (the run queue
    puts them first). ``model``: the parts of the model it uses (``fishjax.revision.PARTS``;
    default all), so a model revision that changes none of them leaves its published runs
    current. ``cost_rank``: its place in the cheapest-first queue among the experiments whose
    reads have run (lower first, ties in id order; 0 for an analysis that takes seconds, None:
    after every ranked one). ``requires`` and ``model`` are literal tuples (the report reads
    them from the source, :func:`fishjax.revision.declarations`)."""
    from ..revision import PARTS

    unknown = sorted(set(model or ()) - set(PARTS))
    if unknown:
        raise ValueError(f"experiment {eid}: unknown model part(s) {', '.join(unknown)}; parts: {', '.join(PARTS)}")

    def deco(fn):
        if eid in _REGISTRY:
            raise ValueError(f"experiment {eid} registered twice")
        _REGISTRY[eid] = Experiment(eid, description, fn, dict(full or {}), dict(quick or {}), tuple(requires),
                                    None if model is None else frozenset(model), cost_rank)
        fn.experiment = _REGISTRY[eid]
        return fn

    return deco


def list_experiments() -> list[Experiment]:
    return [_REGISTRY[k] for k in sorted(_REGISTRY, key=id_order)]


def get(eid: str) -> Experiment:
    if eid not in _REGISTRY:
        raise KeyError(f"unknown experiment {eid!r}; known: {', '.join(e.id for e in list_experiments())}")
    return _REGISTRY[eid]


def _commit() -> str | None:
    """The git commit of the fishjax checkout, "-dirty" when its package has uncommitted changes
    (None outside a checkout)."""
    import subprocess

    def git(*args):
        return subprocess.run(["git", *args], cwd=Path(__file__).parent, capture_output=True, text=True,
                              timeout=10).stdout.strip()

    try:
        head, dirty = git("rev-parse", "HEAD"), git("status", "--porcelain", "--untracked-files=no", "--", ":/fishjax")
    except (OSError, subprocess.SubprocessError):
        return None
    return (head + ("-dirty" if dirty else "")) or None


_READ: dict = {}  # the sources the running experiment has read (note_source), by id


def note_source(req: str, directory) -> None:
    """Record that the running experiment read experiment ``req``'s output in ``directory``
    (its summary's id, mode, settings fingerprint, commit and scale go into ``sources``).
    Called by the functions that read another experiment's results."""
    from ..report import source_record

    p = Path(directory) / "summary.json"
    if p.exists():
        _READ[req] = source_record(json.loads(p.read_text()))


def run_experiment(eid: str, out_dir, *, quick: bool = False, seed: int = 0, resume: bool = False,
                   progress: bool = True, **overrides) -> dict:
    """Run one experiment into ``out_dir``; returns (and writes) its ``summary.json`` and
    ``summary.md``. ``mode`` is "quick", "full", or "reduced" when an override changes a
    full setting (the overrides are recorded)."""
    import jax

    from .. import verdicts
    from ..report import markdown_summary

    exp = get(eid)
    overrides = {k: exp.check_setting(k, v) if v is not None else v for k, v in overrides.items()}
    cfg = exp.settings(quick, **overrides)
    changed = {k: v for k, v in overrides.items() if v is not None and exp.full.get(k) != v}
    cfg.setdefault("resume", resume)
    cfg.setdefault("progress", progress)
    cfg.setdefault("quick_mode", quick)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    _READ.clear()
    commit = _commit()  # the code that runs, before the run (a checkout may move during a long one)
    resumed = bool(cfg.get("resume")) and any(out.glob("checkpoint_*.npz"))  # a part of the work is the checkpoints'
    steps0 = engine.member_steps()
    t0 = time.time()
    summary = dict(exp.fn(cfg, out, jax.random.key(seed)))
    steps = {k: n - steps0.get(k, 0) for k, n in engine.member_steps().items() if n > steps0.get(k, 0)}
    sources = dict(_READ)  # what the run read (note_source)
    unused = set(summary.pop("unused_settings", ()))  # settings of a step the run skipped (e.g. a read controller)
    # where the run read from is provenance (``sources``), not a setting: no path in the summary
    changed = {k: v for k, v in changed.items() if not k.startswith("from_")}
    summary.update(id=eid, description=exp.description, seed=seed, wall_s=round(time.time() - t0, 2),
                   mode="quick" if quick else ("reduced" if changed else "full"), overrides=changed,
                   config={k: v for k, v in cfg.items() if isinstance(v, (int, float, str, bool, list, type(None)))
                           and not k.startswith("from_") and k not in unused},
                   commit=commit, model_revision=MODEL_REVISION,
                   member_steps=steps,  # simulated by this invocation (a resumed run: only what it ran)
                   **({"resumed_from_checkpoints": True} if resumed else {}),
                   **({"readings": readings.differing()} if readings.differing() else {}),
                   **({"cluster": engine.active_cluster().describe()} if engine.active_cluster() else {}),
                   **({"requires": list(exp.requires)} if exp.requires else {}),
                   **({"sources": sources} if sources else {}))
    summary = json.loads(json.dumps(summary, default=float))  # the numbers as summary.json holds them
    if verdicts.has_judge(eid):
        summary["rows"] = verdicts.judge(eid, summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    (out / "summary.md").write_text(markdown_summary(summary))
    return summary


def _import_all():
    """Import every module of this package and its subpackages, whatever its name: each
    ``@register`` registers its experiment (a module that registers nothing is fine). Then check
    that what registered is what :func:`fishjax.revision.declarations` reads from the source."""
    import importlib
    import pkgutil

    from ..revision import declarations

    for m in pkgutil.walk_packages(__path__, prefix=f"{__name__}."):
        importlib.import_module(m.name)
    declared = declarations()
    for e in _REGISTRY.values():
        if declared.get(e.id) != (e.model, e.requires):
            raise RuntimeError(f"experiment {e.id} registers model={e.model} requires={e.requires}, but its source "
                               f"reads {declared.get(e.id)}: give register() its id and these as literals")


_import_all()
