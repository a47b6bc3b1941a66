"""Shared pieces of the experiment modules: settings, plotting, checkpoints.

Design searches go through the public :func:`fishjax.fish_problem` (genes -> (fish,
controller) swims -> objectives); :func:`speed_problem` is its one-gene, fixed-sinusoid case.
"""
from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp

from .. import readings, report, revision, units, validate, verdicts
from ..control.signals import Sinusoid
from ..design import fish_problem
from ..genes import GeneSpace
from ..physics import DEFAULT_DT


def setting(cfg, key: str, rng: validate.Range) -> float:
    """The experiment setting ``cfg[key]`` (a number) as a float, checked against ``rng``
    (unit and valid range): a bad ``--set key=...`` is named as the user wrote it, e.g.
    ``setting 's_max' (N m/rad) must be finite and in (0, inf), got -0.018``."""
    return float(validate.check(f"setting {key!r}", cfg[key], rng, scalar=True))


def turning_rate(metrics, params=None):
    """Objective of :func:`fishjax.fish_problem`: |mean angular velocity| over the window,
    rad/s (either direction)."""
    return jnp.abs(metrics["angular_velocity"])


def speed_problem(name, make_fish, frequency_hz, amplitude_deg, duration, window_start, lower, upper, dt=DEFAULT_DT):
    """Maximise mean speed (m/s) of one gene in [lower, upper] under a fixed sinusoid.
    ``make_fish(values [N]) -> Fish`` batch of N; ``dt`` (s) the largest step. Read a bound
    from an experiment setting with :func:`setting`, so a bad one is named as the user's
    setting, not this gene."""
    ctrl = Sinusoid(amplitude=units.deg(amplitude_deg), frequency=frequency_hz)
    space = GeneSpace.create({"value": (lower, upper)})
    return fish_problem(lambda p: (make_fish(p["value"]), ctrl), space, "speed", duration=duration,
                        window_start=window_start, max_dt=dt, name=name)


def row(quantity, fishjax, dissertation, rtol=0.3, verdict=None):
    """A summary row; verdict :func:`fishjax.verdicts.compare` (within ``rtol``: reproduced,
    a factor 2: partly, else not) unless given. Experiments with a registered judge
    (``fishjax.verdicts``) get their rows from it instead."""
    f, d = float(fishjax), float(dissertation)
    return dict(quantity=quantity, fishjax=f, dissertation=d, verdict=verdict or verdicts.compare(f, d, rtol))


def trend_row(quantity, holds: bool, fishjax, dissertation):
    """A row for a qualitative claim: "reproduced" when it holds in fishjax too."""
    return row(quantity, fishjax, dissertation, verdict=verdicts.holds(holds))


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_speed_vs_modulus(path, layers, reference, title, ylabel="mean speed (cm/s)"):
    """The chapter-3 'speed vs Young's modulus' figure (Figs 3.4, 3.5): ``layers`` are
    ``(E [GPa], v [cm/s], matplotlib fmt, keyword dict)``, ``reference`` the dissertation's
    ``(E, v, label)`` drawn as an open square."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for e, v, fmt, kw in layers:
        ax.plot(e, v, fmt, **kw)
    ax.plot(reference[0], reference[1], "ks", mfc="none", ms=10, label=reference[2])
    ax.set_xlabel("Young's modulus (GPa)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


#: Settings that say how long a search runs or how often it is saved: a resumed run may change them.
EXTENDABLE = ("checkpoint_every", "generations", "evaluations", "iterations")


def identity(cfg) -> str:
    """The ``identity`` every resumable search of an experiment passes (``search.run``,
    ``EEA.run``, ``modes.discover``): a checkpoint is resumed only by a run of the same model
    revision, readings and settings (how long it searches aside: a resumed run may extend it)."""
    settings = {k: v for k, v in cfg.items() if k not in EXTENDABLE}
    return (f"model revision {revision.MODEL_REVISION}; settings "
            f"{report.fingerprint(dict(config=settings, readings=readings.differing()))}")


def checkpoint(cfg, out_dir: Path, tag: str):
    """Keyword arguments of ``search.run`` for checkpoints ``out_dir/checkpoint_<tag>.npz``
    (resumed only by a run of the same :func:`identity`)."""
    return dict(checkpoint_path=str(out_dir / f"checkpoint_{tag}.npz"), checkpoint_every=cfg.get("checkpoint_every", 10),
                resume=bool(cfg.get("resume", False)), identity=identity(cfg), progress=bool(cfg.get("progress", True)))


