"""Any evosax strategy (CMA-ES, Sep-CMA-ES, SNES, OpenES, PGPE, DE, PSO, ...) as a
fishjax.search algorithm, through one adapter: :class:`EvosaxStrategy`.

    algo = EvosaxStrategy("CMA_ES", population_size=16, num_dims=problem.num_dims)
    res = fishjax.search.run(algo, problem, key, num_generations, num_replicates)

The adapter speaks the driver's protocol (``init(key, params=None)``, ``ask(key, state)
-> (genomes, state)``, ``tell(state, genomes, fitness, constraints=None)``; pure
functions, the state a pytree) and calls evosax's own public ``init`` / ``ask`` / ``tell``
(evosax >= 0.3: explicit keys, params passed in). So the driver's keys, progress bar,
history, replicates, checkpoint/resume and :class:`~fishjax.search.RunResult` work
unchanged.

Keys. ``init(key)``: ``k_start, k_init = split(key)``; the distribution's start mean (or,
for a population-based strategy, the initial population) is drawn from ``k_start``,
evosax's ``init`` gets ``k_init``. Each generation's key (the driver's ``fold_in(fold_in(
k_r, 1), g)``) is split into ``k_ask, k_tell = split(key)``: ``ask`` uses ``k_ask`` and keeps
``k_tell`` in the state for evosax's ``tell`` (the driver's ``tell`` takes no key).

Fitness. The driver's minimisation-form fitness is given to evosax as it is (evosax
minimises too). With constraints, infeasible members are told ``worst feasible fitness
of the population + cv`` (0 + cv if none is feasible): the ranking is Deb's rule, which
rank-based shaping (the default of CMA-ES, SNES, OpenES, PGPE) then sees exactly.
Non-finite values (a NaN objective is +inf) are told as the worst finite value + 1 (the
same ranks; a strategy that uses raw fitness values gets no inf).

The [0, 1] genome box. evosax samples in unbounded R^D; ``bounds`` maps a sample x to the
genome that is evaluated:

- ``"clip"`` (default): genome = clip(x, 0, 1), and evosax is told the clipped genomes
  (repair: what is told is what was evaluated, so the mean stays in the box; the told
  points are not quite samples of the strategy's distribution). A strategy that ignores
  the told population (one that keeps its own noise from ``ask``) sees no repair;
- ``"reflect"``: mirror at 0 and 1 (x in the box is its own genome, 1.2 -> 0.8,
  -0.3 -> 0.3, period 2), and evosax is told its own samples x: it optimises the
  unbounded periodic problem f(reflect(x)) with a consistent model (an optimum on a
  bound is a fold, not a plateau). But once a coordinate's std passes the period the
  reflected genomes are uniform whatever the std, nothing pulls it back and it can
  drift up (SNES on a 5-D sphere: 1 run of 5 stuck at 0.84 with that std at 3.0).
  Neither map wins everywhere (benchmarks/evosax_vs_de.py, 6-D, P 12, 8 seeds; table in
  docs/search.md): clip is better on the sphere (reflect's worst run 0.13 for CMA-ES,
  0.73 for SNES), reflect on Rosenbrock's worst runs and for CMA-ES with the optimum on
  the bound.

Non-finite samples (a diverged strategy) become 0.5 so the problem never sees them.
``std_init`` (default 0.3, in gene units: the optimum within about 3 sigma of any start
in the box) replaces evosax's 1.0 (meant for unscaled R^D) in the strategy's params when
they have one; ``std_init=None`` keeps evosax's. The start mean is uniform in the box
(``mean_init="random"``, so replicates start apart, as DE's random initial population),
the box centre (``"center"``) or given genes.

Distribution-based strategies ask from generation 0. A population-based one
(``DifferentialEvolution``, ``PSO``, ``SimpleGA``, ...) needs an evaluated population
for its ``init``: generation 0 asks a uniform random population and its ``tell`` is
evosax's ``init(k_tell, population, fitness, params)``; later generations ask / tell.

The state is :class:`EvosaxState`, a :class:`~fishjax.search.SOState` (population =
last evaluated genomes, fitness, cv, best-ever genome by Deb's rule, generation, params
= evosax's params) plus evosax's own state. evosax is imported when an adapter is built,
not with ``fishjax.search`` (it pulls in flax, orbax and google-cloud-storage): it is the
optional extra ``pip install "fishjax[evosax]"``, and without it building an adapter
raises an ImportError saying so.
"""
from __future__ import annotations

from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .. import struct
from .base import SOState, evaluated, so_finish
from .operators import check_float, check_int

BOUNDS = ("clip", "reflect")


@struct.dataclass
class EvosaxState(SOState):
    """:class:`SOState` plus the evosax strategy's own state, the samples it was asked
    for (what is told back to it) and the key of the coming ``tell``."""

    strategy_state: Any
    samples: jax.Array  # [P, D] evosax's points (genomes = bounds map of them)
    tell_key: jax.Array  # [2] uint32


def reflect(x: jax.Array) -> jax.Array:
    """Mirror ``x`` into [0, 1] at both bounds (period 2); values in [0, 1] unchanged."""
    y = jnp.mod(x, 2.0)
    y = jnp.clip(jnp.where(y > 1.0, 2.0 - y, y), 0.0, 1.0)
    return jnp.where((x >= 0.0) & (x <= 1.0), x, y)


def _describe(v):
    """Process-independent text of a constructor argument (for the checkpoint
    fingerprint: a function's default repr holds its address)."""
    if callable(v) and hasattr(v, "__qualname__"):
        return f"{getattr(v, '__module__', '')}.{v.__qualname__}"
    if isinstance(v, (tuple, list)):
        return "(" + ", ".join(_describe(x) for x in v) + ")"
    return repr(v)


#: how to install the optional dependency (evosax pulls in flax, orbax, tensorstore, ...)
EXTRA = 'pip install "fishjax[evosax]"'


def _evosax_algorithms():
    """``evosax.algorithms`` (imported here, when an adapter is built, never with
    ``fishjax.search``); an ImportError naming the extra when evosax is not installed."""
    try:
        import evosax.algorithms
        import evosax.algorithms.population_based.base
    except ImportError as e:
        raise ImportError(f"fishjax.search.EvosaxStrategy needs evosax, an optional dependency: {EXTRA} "
                          f"(or pip install evosax); importing it failed: {e}", name="evosax") from e
    return evosax.algorithms


def _strategy_class(strategy):
    algorithms = _evosax_algorithms().algorithms

    if isinstance(strategy, str):
        if strategy not in algorithms:
            raise ValueError(f"unknown evosax strategy {strategy!r}; one of {sorted(algorithms)}")
        return algorithms[strategy]
    if isinstance(strategy, type):
        return strategy
    raise ValueError(f"strategy must be an evosax algorithm name or class, got {strategy!r}")


class EvosaxStrategy:
    """An evosax strategy on a fishjax :class:`~fishjax.search.Problem` (module docstring).

    ``strategy``: a name of ``evosax.algorithms.algorithms`` (``"CMA_ES"``, ``"Sep_CMA_ES"``,
    ``"SNES"``, ``"Open_ES"``, ``"PGPE"``, ...) or an evosax algorithm class;
    ``strategy_kwargs`` go to its constructor (e.g. ``optimizer=``, ``fitness_shaping_fn=``).
    ``params`` of :func:`~fishjax.search.run` are evosax's params, see
    :meth:`default_params`. Immutable; equal (and sharing the driver's compile cache) when
    built from equal arguments."""

    # set once in __init__ (the instance is immutable); declared for type checkers
    strategy_class: type
    population_size: int
    num_dims: int
    bounds: str
    std_init: float | None
    mean_init: str | tuple[float, ...]
    strategy_kwargs: dict[str, Any]
    strategy: Any
    population_based: bool
    _default_params: Any
    _config: tuple

    def __init__(self, strategy: str | type, population_size: int, num_dims: int, *, bounds: str = "clip",
                 std_init: float | None = 0.3, mean_init: str | Sequence[float] | np.ndarray = "random",
                 **strategy_kwargs: Any) -> None:
        cls = _strategy_class(strategy)
        p, d = check_int("population_size", population_size, 1), check_int("num_dims", num_dims, 1)
        if bounds not in BOUNDS:
            raise ValueError(f"bounds must be one of {BOUNDS}, got {bounds!r}")
        if std_init is not None:
            std_init = check_float("std_init", std_init, 0.0, 1e3, low_open=True)
        if isinstance(mean_init, str):
            if mean_init not in ("random", "center"):
                raise ValueError(f"mean_init must be 'random', 'center' or {d} genes in [0, 1], got {mean_init!r}")
        else:
            m = np.asarray(mean_init, np.float64).reshape(-1)
            if m.shape != (d,) or not np.all((m >= 0.0) & (m <= 1.0)):
                raise ValueError(f"mean_init must be 'random', 'center' or {d} genes in [0, 1], got {mean_init!r}")
            mean_init = tuple(float(x) for x in m)
        try:
            es = cls(population_size=p, solution=jnp.zeros((d,), jnp.float32), **strategy_kwargs)
        except AssertionError as e:  # evosax validates with assert (e.g. an even population)
            raise ValueError(f"evosax {cls.__name__}: {e or 'invalid arguments'}") from None
        PopulationBasedAlgorithm = _evosax_algorithms().population_based.base.PopulationBasedAlgorithm

        d_ = self.__dict__
        d_.update(strategy_class=cls, population_size=p, num_dims=d, bounds=bounds, std_init=std_init,
                  mean_init=mean_init, strategy_kwargs=dict(strategy_kwargs), strategy=es,
                  population_based=isinstance(es, PopulationBasedAlgorithm))
        # evosax computes its default params (e.g. CMA-ES's weights) with jnp ops: computed
        # here, eagerly, once, so a run's params are the bits evosax's own loop gets (traced
        # inside the driver's compiled init, XLA's log / division differed in the last bit)
        d_["_default_params"] = jax.device_get(es.default_params)
        d_["_config"] = (cls, p, d, bounds, std_init, mean_init, tuple(sorted(strategy_kwargs.items())))

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is immutable")

    def __eq__(self, other):
        if not isinstance(other, EvosaxStrategy):
            return NotImplemented
        try:
            return self._config == other._config
        except Exception:
            return self is other

    def __hash__(self):
        try:
            return hash(self._config)
        except TypeError:  # unhashable kwargs: identity (equal only to itself)
            return id(self)

    def __repr__(self):
        kw = "".join(f", {k}={_describe(v)}" for k, v in sorted(self.strategy_kwargs.items()))
        return (f"EvosaxStrategy({self.strategy_class.__module__}.{self.strategy_class.__name__}, "
                f"population_size={self.population_size}, num_dims={self.num_dims}, bounds={self.bounds!r}, "
                f"std_init={self.std_init!r}, mean_init={self.mean_init!r}{kw})")

    # ------------------------------------------------------------------ protocol

    def default_params(self, **overrides: Any) -> Any:
        """evosax's default params of the strategy, ``std_init`` set to the adapter's (if
        the params have one), then ``overrides`` (params field names)."""
        p = self._default_params
        if self.std_init is not None and hasattr(p, "std_init"):
            old = p.std_init
            p = p.replace(std_init=self.std_init if isinstance(old, (int, float)) else
                          jnp.asarray(self.std_init, jnp.asarray(old).dtype))
        return p.replace(**overrides) if overrides else p

    def start(self, key: jax.Array) -> jax.Array:
        """The genomes drawn from ``key`` (the first half of init's split): the start mean
        ``[D]``, or the initial population ``[P, D]`` of a population-based strategy."""
        p, d = self.population_size, self.num_dims
        if self.population_based:
            return jax.random.uniform(key, (p, d), jnp.float32)
        if self.mean_init == "random":
            return jax.random.uniform(key, (d,), jnp.float32)
        if self.mean_init == "center":
            return jnp.full((d,), 0.5, jnp.float32)
        return jnp.asarray(self.mean_init, jnp.float32)

    def init(self, key: jax.Array, params: Any = None) -> EvosaxState:
        p, d = self.population_size, self.num_dims
        params = self.default_params() if params is None else params
        k_start, k_init = jax.random.split(key)
        x0 = self.start(k_start)
        if self.population_based:  # a placeholder state of the right structure; gen 0's tell inits it
            es_state = self.strategy.init(k_init, x0, jnp.full((p,), jnp.inf, jnp.float32), params)
            pop = x0
        else:
            es_state = self.strategy.init(k_init, x0, params)
            pop = jnp.broadcast_to(x0, (p, d))
        return EvosaxState(
            population=pop, fitness=jnp.full((p,), jnp.inf, jnp.float32), cv=jnp.full((p,), jnp.inf, jnp.float32),
            best_genome=jnp.full((d,), 0.5, jnp.float32), best_fitness=jnp.asarray(jnp.inf, jnp.float32),
            best_cv=jnp.asarray(jnp.inf, jnp.float32), generation=jnp.asarray(0, jnp.int32), params=params,
            strategy_state=es_state, samples=pop, tell_key=jnp.zeros((2,), jnp.uint32),
        )

    def to_genomes(self, x: jax.Array) -> jax.Array:
        """evosax points ``[..., D]`` -> genomes in [0, 1] (the ``bounds`` map)."""
        x = jnp.where(jnp.isfinite(x), x, 0.5)
        return reflect(x) if self.bounds == "reflect" else jnp.clip(x, 0.0, 1.0)

    def ask(self, key: jax.Array, state: EvosaxState) -> tuple[jax.Array, EvosaxState]:
        k_ask, k_tell = jax.random.split(key)

        def asked():
            x, es_state = _isolated(self.strategy.ask, k_ask, state.strategy_state, state.params)
            return jnp.asarray(x, jnp.float32), es_state

        if self.population_based:  # generation 0: the initial population itself
            x, es_state = jax.lax.cond(state.generation == 0, lambda: (state.samples, state.strategy_state), asked)
        else:
            x, es_state = asked()
        genomes = self.to_genomes(x)
        told = x if self.bounds == "reflect" else genomes
        return genomes, state.replace(strategy_state=es_state, samples=told, tell_key=k_tell)

    def tell(self, state: EvosaxState, genomes: jax.Array, fitness: jax.Array,
             constraints: jax.Array | None = None) -> EvosaxState:
        x, f, cv = evaluated(genomes, fitness, constraints)
        told = _told_fitness(f, cv)
        es = self.strategy
        if self.population_based:
            es_state = jax.lax.cond(
                state.generation == 0,
                lambda: es.init(state.tell_key, state.samples, told, state.params),
                lambda: es.tell(state.tell_key, state.samples, told, state.strategy_state, state.params)[0])
        else:
            es_state = _isolated(es.tell, state.tell_key, state.samples, told, state.strategy_state, state.params)[0]
        return so_finish(state.replace(strategy_state=es_state), x, f, cv)

    # ------------------------------------------------------------------ helpers

    def mean(self, state: EvosaxState) -> jax.Array:
        """Genome of the distribution's mean (distribution-based strategies), any leading
        axes (e.g. ``RunResult.state``'s replicate axis)."""
        if self.population_based:
            raise ValueError(f"{self.strategy_class.__name__} is population-based: it has no mean")
        return self.to_genomes(state.strategy_state.mean)


def _isolated(fn, *args):
    """``fn(*args)`` between optimisation barriers, so XLA compiles evosax's ask / tell as
    it compiles them alone (fused with the adapter's code around them, PGPE's and CMA-ES's
    results differed from evosax's own loop in the last bits)."""
    b = jax.lax.optimization_barrier
    return b(fn(*b(args)))


def _told_fitness(f, cv):
    """Fitness given to evosax: Deb's ranking as one number (module docstring)."""
    feas = cv <= 0.0
    worst = jnp.max(jnp.where(feas & jnp.isfinite(f), f, -jnp.inf))
    worst = jnp.where(jnp.isfinite(worst), worst, 0.0)
    told = jnp.where(feas, f, worst + cv)
    finite = jnp.isfinite(told)
    top = jnp.max(jnp.where(finite, told, -jnp.inf))
    return jnp.where(finite, told, jnp.where(jnp.isfinite(top), top, 0.0) + 1.0)
