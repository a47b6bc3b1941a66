"""Shared pieces of the experiment modules: speed objectives, plotting, checkpoints.

Population objectives go through :func:`swim_problem` (genes -> (fish, controller) swims ->
speed, turning rate or any objective; :func:`speed_problem` is its one-gene, fixed-sinusoid
case). The search driver jit-compiles and
vmaps its generation step over replicates, so the simulator is called from a
``jax.pure_callback`` with ``vmap_method="expand_dims"``: the whole population x replicates
``[R, P, D]`` is decoded and swum in ONE batched :func:`fishjax.evaluate` call, which shares
it across the host devices (``fishjax.engine.across_devices``). NaN or infeasible swims -> NaN
-> the worst.
"""
from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import readings, report, revision, units, validate, verdicts
from ..control.signals import Sinusoid
from ..genes import GeneSpace
from ..loops.swim import evaluate
from ..physics import DEFAULT_DT
from ..search import Problem


def setting(cfg, key: str, rng: validate.Range) -> float:
    """The experiment setting ``cfg[key]`` (a number) as a float, checked against ``rng``
    (unit and valid range): a bad ``--set key=...`` is named as the user wrote it, e.g.
    ``setting 's_max' (N m/rad) must be finite and in (0, inf), got -0.018``."""
    return float(validate.check(f"setting {key!r}", cfg[key], rng, scalar=True))


def speed(metrics):
    """Objective: mean speed over the window, m/s."""
    return metrics["speed"]


def turning_rate(metrics):
    """Objective: |mean angular velocity| over the window, rad/s (either direction)."""
    return jnp.abs(metrics["angular_velocity"])


def evaluate_designs(space: GeneSpace, design, genomes, *, duration, window_start, dt=DEFAULT_DT,
                     record_dt=0.05, pad_to=None):
    """Swim the designs of ``genomes [N, D]`` (genes in [0, 1]).

    ``design(params) -> (fish, controller)`` builds a batch of N from ``space.decode``'s
    ``{name: [N]}``, or returns ``{swim_name: (fish, controller)}`` for several swims per
    genome (each swum from rest with the same settings). Returns the metrics of
    :func:`fishjax.evaluate` (with ``record``), or ``{swim_name: metrics}``. ``pad_to``
    runs the batch in chunks of exactly that many members (the last padded by repeating
    its final genome) so a re-swim of a few designs reuses the search's compiled shape.
    ``dt`` (s) is the largest step (``evaluate``'s ``max_dt``): a design whose fin is too
    stiff for it swims at ``dt / 2**k`` (``physics.integrator.default_step``), every other at
    exactly ``dt``.
    """
    genomes = np.asarray(genomes, np.float32).reshape(-1, space.size)
    n = genomes.shape[0]
    size = n if pad_to is None else int(pad_to)
    if size < 1:
        raise ValueError(f"pad_to must be a positive batch size, got {pad_to!r}")
    chunks = []
    for lo in range(0, n, size):
        part = genomes[lo:lo + size]
        index = np.minimum(np.arange(size), len(part) - 1)
        swims = design(space.decode(jnp.asarray(part[index])))
        many = isinstance(swims, dict)
        out = {k: evaluate(f, c, duration, window_start=window_start, max_dt=dt, record_dt=record_dt)
               for k, (f, c) in (swims.items() if many else [("", swims)])}
        n_part = len(part)
        out = jax.tree.map(lambda x, n=n_part: np.asarray(x)[:n], out)
        chunks.append(out if many else out[""])
    return jax.tree.map(lambda *xs: np.concatenate(xs), *chunks)


def swim_problem(name, space: GeneSpace, design, objective=speed, *, duration, window_start, dt=DEFAULT_DT,
                 record_dt=0.05):
    """Maximise ``objective(metrics) -> [N]`` of the designs a genome decodes to.

    ``design`` as in :func:`evaluate_designs`; with several swims ``objective`` receives
    ``{swim_name: metrics}``. Genes are decoded by ``space`` (the Problem itself is the
    identity on [0, 1]). A swim that diverged (``feasible`` False) or a non-finite
    objective gives NaN, which the search treats as the worst fitness.
    """

    def host(x):
        x = np.asarray(x, np.float32)
        m = evaluate_designs(space, design, x.reshape(-1, x.shape[-1]), duration=duration,
                             window_start=window_start, dt=dt, record_dt=record_dt)
        swims = [m] if "feasible" in m else list(m.values())
        ok = np.logical_and.reduce([np.asarray(s["feasible"], bool) for s in swims])
        v = np.asarray(objective(m), np.float32)
        v = np.where(ok & np.isfinite(v), v, np.nan).astype(np.float32)
        return v.reshape(x.shape[:-1])

    def fn(x):  # [P, D] genes (identity decode)
        return jax.pure_callback(host, jax.ShapeDtypeStruct(x.shape[:-1], jnp.float32), x,
                                 vmap_method="expand_dims")

    return Problem(name, space.size, fn, lower=0.0, upper=1.0, maximize=True,
                   info=dict(space=space, design=design))


def speed_problem(name, make_fish, frequency_hz, amplitude_deg, duration, window_start, lower, upper, dt=DEFAULT_DT):
    """Maximise mean speed (m/s) of one gene in [lower, upper] under a fixed sinusoid.
    ``make_fish(values [N]) -> Fish`` batch of N. Read a bound from an experiment setting
    with :func:`setting`, so a bad one is named as the user's setting, not this gene."""
    ctrl = Sinusoid(amplitude=units.deg(amplitude_deg), frequency=frequency_hz)
    space = GeneSpace.create({"value": (lower, upper)})
    return swim_problem(name, space, lambda p: (make_fish(p["value"]), ctrl), speed,
                        duration=duration, window_start=window_start, dt=dt)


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


def checkpoint(cfg, out_dir: Path, tag: str):
    """Keyword arguments of ``search.run`` for checkpoints ``out_dir/checkpoint_<tag>.npz``; a
    checkpoint is resumed only by a run of the same model revision, readings and settings (how
    long it searches aside: a resumed run may extend it)."""
    settings = {k: v for k, v in cfg.items() if k not in ("checkpoint_every", "generations", "evaluations")}
    identity = (f"model revision {revision.MODEL_REVISION}; settings "
                f"{report.fingerprint(dict(config=settings, readings=readings.differing()))}")
    return dict(checkpoint_path=str(out_dir / f"checkpoint_{tag}.npz"), checkpoint_every=cfg.get("checkpoint_every", 10),
                resume=bool(cfg.get("resume", False)), identity=identity, progress=bool(cfg.get("progress", True)))


