"""Design search: put your own fish behind any fishjax search.

A *design function* turns decoded genes into swims; a :class:`fishjax.GeneSpace` names the
genes with their bounds and units; :func:`fish_problem` makes the two a
:class:`fishjax.search.Problem` that every optimiser (DE, GA, hill climber, NSGA-II,
``EvosaxStrategy``) runs on, with objectives and constraints named by metric or given as
functions::

    space = fj.GeneSpace.create({"modulus": (0.1e9, 10e9, {"scale": "log", "unit": "Pa"}),
                                 "frequency": (0.5, 2.5, "Hz")})

    def design(p):  # {gene: [N]} in the genes' units -> (Fish batch, controller batch)
        fish = fj.robots.servo_prototype(n_segments=3, modulus=p["modulus"])
        return fish, fj.Sinusoid(amplitude=fj.units.deg(30), frequency=p["frequency"])

    problem = fj.fish_problem(design, space, "speed", duration=6.0, window_start=3.0)
    res = fj.search.run(fj.search.DE(16, space.size), problem, jax.random.key(0), 10)
    print(space.format(res.X[res.best_replicate]))      # modulus = ... Pa, frequency = ... Hz

The search calls the simulator from a ``jax.pure_callback`` (``vmap_method="expand_dims"``):
the whole population x replicates ``[R, P, D]`` is decoded and swum in ONE batched
:func:`fishjax.evaluate` call, shared across the host devices. A swim that diverged
(``feasible`` False) or a non-finite objective gives NaN, which the search treats as the
worst; constraints are returned as computed (NaN counts as violated).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .genes import GeneSpace
from .loops.clock import record_steps
from .loops.swim import evaluate
from .metrics import METRICS
from .physics import DEFAULT_DT
from .search import Problem

#: An objective or constraint: a metric name of :func:`fishjax.evaluate` (e.g. ``"speed"``,
#: m/s), or ``f(metrics, params) -> [N]`` of the swims' metrics and the decoded genes.
Measure = str | Callable[[dict, dict], Any]

_SENSES = {"<=": 1.0, ">=": -1.0}


def evaluate_designs(space: GeneSpace, design, genomes, *, duration: float, window_start: float | None = None,
                     max_dt: float = DEFAULT_DT, dt: float | None = None, record_dt: float = 0.05,
                     pad_to: int | None = None) -> dict:
    """Swim the designs of ``genomes [N, D]`` (genes in [0, 1]).

    ``design(params) -> (fish, controller)`` builds a batch of N from ``space.decode``'s
    ``{name: [N]}``, or returns ``{swim_name: (fish, controller)}`` for several swims per
    genome (each swum from rest with the same settings). Returns the metrics of
    :func:`fishjax.evaluate` (with ``record``), or ``{swim_name: metrics}``. ``pad_to``
    runs the batch in chunks of exactly that many members (the last padded by repeating
    its final genome) so a re-swim of a few designs reuses the search's compiled shape.
    ``max_dt`` (s) is the largest step: a design whose fin is too stiff for it swims at
    ``max_dt / 2**k`` (``physics.integrator.default_step``), every other at exactly
    ``max_dt``; ``dt`` (s) instead fixes every member's step (warned when too coarse).
    """
    genomes = np.asarray(genomes, np.float32).reshape(-1, space.size)
    n = genomes.shape[0]
    size = n if pad_to is None else int(pad_to)
    if size < 1:
        raise ValueError(f"pad_to must be a positive batch size, got {pad_to!r}")
    step = dict(max_dt=max_dt) if dt is None else dict(dt=dt)
    chunks = []
    for lo in range(0, n, size):
        part = genomes[lo:lo + size]
        index = np.minimum(np.arange(size), len(part) - 1)
        swims = design(space.decode(jnp.asarray(part[index])))
        many = isinstance(swims, dict)
        out = {k: evaluate(f, c, duration, window_start=window_start, record_dt=record_dt, **step)
               for k, (f, c) in (swims.items() if many else [("", swims)])}
        n_part = len(part)
        out = jax.tree.map(lambda x, n=n_part: np.asarray(x)[:n], out)
        chunks.append(out if many else out[""])
    return jax.tree.map(lambda *xs: np.concatenate(xs), *chunks)


def _measure(what, kind: str, i: int):
    """``(metrics, params) -> [N]`` of a metric name or a callable."""
    if callable(what):
        return what
    if isinstance(what, str):
        if what not in METRICS:
            raise ValueError(f"{kind} {what!r} is not a metric of fishjax.evaluate; metrics: {', '.join(METRICS)}")

        def by_name(metrics, params):
            if "feasible" not in metrics:
                raise ValueError(f"{kind} {what!r}: with several swims per genome give {kind}s as functions of "
                                 f"{{swim_name: metrics}}, not metric names")
            return metrics[what]

        return by_name
    raise ValueError(f"{kind} {i} must be a metric name or a function (metrics, params) -> [N], got {what!r}")


def _is_triple(x) -> bool:
    return isinstance(x, (tuple, list)) and len(x) == 3 and isinstance(x[1], str)


def _constraint(spec, i: int):
    """A constraint ``g(metrics, params) -> [N]`` (``g <= 0`` feasible) from a function or a
    ``(measure, "<=" | ">=", bound)`` triple (g = value - bound, or bound - value)."""
    if isinstance(spec, (tuple, list)):
        if not _is_triple(spec) or spec[1] not in _SENSES:
            raise ValueError(f"constraint {i} must be (measure, '<=' or '>=', bound) or a function, got {spec!r}")
        try:
            bound = float(spec[2])
        except (TypeError, ValueError):
            raise ValueError(f"constraint {i}: the bound must be a number in the measure's unit, got {spec[2]!r}") \
                from None
        value, sign = _measure(spec[0], "constraint", i), _SENSES[spec[1]]
        return lambda metrics, params: sign * (np.asarray(value(metrics, params), np.float64) - bound)
    return _measure(spec, "constraint", i)


def _as_list(x) -> list:
    """One measure (a name, a function or a bound triple) as a list of one; a sequence as a list."""
    return [x] if isinstance(x, str) or callable(x) or _is_triple(x) else list(x)


def _check_swim(duration, window_start, max_dt, dt, record_dt):
    """The swim settings (s), checked when the problem is made rather than at its first swim
    (by the loops' own rules: positive finite seconds, records of whole steps)."""
    record_steps(duration, max_dt if dt is None else dt, record_dt)
    if window_start is not None and not (isinstance(window_start, (int, float, np.number))
                                         and 0.0 <= window_start < duration):
        raise ValueError(f"window_start must lie in [0, duration = {duration:g}) s, got {window_start!r}")


def fish_problem(design: Callable, space: GeneSpace, objectives: Measure | Sequence[Measure] = "speed", *,
                 maximize: bool | Sequence[bool] = True, constraints: Sequence = (), duration: float,
                 window_start: float | None = None, max_dt: float = DEFAULT_DT, dt: float | None = None,
                 record_dt: float = 0.05, pad_to: int | None = None, name: str = "fish") -> Problem:
    """A :class:`~fishjax.search.Problem` whose genomes are the designs of ``space``.

    ``design(params) -> (fish, controller)``: ``params`` is ``{gene: [N]}`` in the genes'
    units, the result a batch of N (or ``{swim_name: (fish, controller)}`` for several swims
    per genome). ``objectives``: one or several metric names of :func:`fishjax.evaluate`
    (``"speed"`` m/s, ``"efficiency"``, ``"actuator_power"`` W, ...) or functions
    ``(metrics, params) -> [N]``; ``maximize`` one bool or one per objective.
    ``constraints``: functions ``(metrics, params) -> [N]`` with ``g <= 0`` feasible, or
    ``(measure, "<=" | ">=", bound)`` in the measure's unit. The swim settings (s):
    ``duration``, ``window_start`` (metrics from there on), ``max_dt`` (the largest step;
    a stiffer fin swims at ``max_dt / 2**k``) or a fixed ``dt``, ``record_dt``, ``pad_to``
    (see :func:`evaluate_designs`). The answer of a run on it (``RunResult.X``,
    ``best_design``) is in the space's units.
    """
    if not isinstance(space, GeneSpace):
        raise ValueError(f"space must be a fishjax.GeneSpace, got {type(space).__name__}")
    if not callable(design):
        raise ValueError(f"design must be a function params -> (fish, controller), got {design!r}")
    _check_swim(duration, window_start, max_dt, dt, record_dt)
    objs = [_measure(o, "objective", i) for i, o in enumerate(_as_list(objectives))]
    if not objs:
        raise ValueError("objectives must name at least one metric or function")
    cons = [_constraint(c, i) for i, c in enumerate(_as_list(constraints))]
    m, c = len(objs), len(cons)
    settings = dict(duration=duration, window_start=window_start, max_dt=max_dt, dt=dt, record_dt=record_dt,
                    pad_to=pad_to)

    def host(x):
        x = np.asarray(x, np.float32)
        flat = x.reshape(-1, x.shape[-1])
        metrics = evaluate_designs(space, design, flat, **settings)
        params = {k: np.asarray(v) for k, v in space.decode(jnp.asarray(flat)).items()}
        swims = [metrics] if "feasible" in metrics else list(metrics.values())
        ok = np.logical_and.reduce([np.asarray(s["feasible"], bool) for s in swims])
        f = np.stack([np.asarray(o(metrics, params), np.float32).reshape(len(flat)) for o in objs], axis=-1)
        f = np.where(ok[:, None] & np.isfinite(f), f, np.nan).astype(np.float32)
        f = f.reshape(x.shape[:-1] + ((m,) if m > 1 else ()))
        if not c:
            return f
        g = np.stack([np.asarray(k(metrics, params), np.float32).reshape(len(flat)) for k in cons], axis=-1)
        return f, g.astype(np.float32).reshape(x.shape[:-1] + (c,))

    def fn(x):  # [P, D] genes in [0, 1]: the space decodes them on the host
        f_like = jax.ShapeDtypeStruct(x.shape[:-1] + ((m,) if m > 1 else ()), jnp.float32)
        like = f_like if not c else (f_like, jax.ShapeDtypeStruct(x.shape[:-1] + (c,), jnp.float32))
        return jax.pure_callback(host, like, x, vmap_method="expand_dims")

    return Problem(name, space.size, fn, num_objectives=m, num_constraints=c, maximize=maximize, space=space,
                   info=dict(design=design, settings=settings, objective_names=tuple(
                       o if isinstance(o, str) else getattr(o, "__name__", f"objective {i}")
                       for i, o in enumerate(_as_list(objectives)))))
