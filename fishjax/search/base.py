"""State shared by the single-objective algorithms and its bookkeeping."""
from __future__ import annotations

from collections.abc import Hashable
from typing import Any, Protocol

import jax
import jax.numpy as jnp

from .. import struct
from .operators import as_single_objective, lex_argmin, lex_less, uniform_population, violation


@struct.dataclass
class SOState:
    """Population state (fitness minimised; ``cv`` = total constraint violation)."""

    population: jax.Array  # [P, D] in [0, 1]
    fitness: jax.Array  # [P]
    cv: jax.Array  # [P]
    best_genome: jax.Array  # [D] best ever (Deb's rule)
    best_fitness: jax.Array  # []
    best_cv: jax.Array  # []
    generation: jax.Array  # [] int32, number of tells so far
    params: object


class Algorithm(Hashable, Protocol):
    """What :func:`fishjax.search.run` drives: pure ``init`` / ``ask`` / ``tell`` over a
    pytree state (DE, GA, HillClimber, NSGA2, EvosaxStrategy, or a user's own).
    Multi-objective algorithms also have ``num_objectives`` (their ``tell`` takes fitness
    ``[P, M]``, else ``[P]``). Hashable: the driver caches its compiled generations per
    algorithm (equal settings, equal hash)."""

    @property
    def population_size(self) -> int: ...

    @property
    def num_dims(self) -> int: ...

    def init(self, key: jax.Array, params: Any = None) -> Any: ...

    def ask(self, key: jax.Array, state: Any) -> tuple[jax.Array, Any]: ...

    def tell(self, state: Any, genomes: jax.Array, fitness: jax.Array,
             constraints: jax.Array | None = None) -> Any: ...


def so_init(key, population_size: int, num_dims: int, params) -> SOState:
    p, d = population_size, num_dims
    return SOState(
        population=uniform_population(key, p, d),
        fitness=jnp.full((p,), jnp.inf, jnp.float32),
        cv=jnp.full((p,), jnp.inf, jnp.float32),
        best_genome=jnp.full((d,), 0.5, jnp.float32),
        best_fitness=jnp.asarray(jnp.inf, jnp.float32),
        best_cv=jnp.asarray(jnp.inf, jnp.float32),
        generation=jnp.asarray(0, jnp.int32),
        params=params,
    )


def evaluated(genomes, fitness, constraints):
    """(genomes float32, fitness [P] NaN->inf, cv [P])."""
    genomes = jnp.asarray(genomes, jnp.float32)
    n = genomes.shape[0]
    return genomes, as_single_objective(fitness, n), violation(constraints, n)


def so_finish(state: SOState, population, fitness, cv) -> SOState:
    """Store the new population and update the best-ever member."""
    i = lex_argmin(fitness, cv)
    improve = lex_less(fitness[i], cv[i], state.best_fitness, state.best_cv) | (state.generation == 0)
    return state.replace(
        population=population,
        fitness=fitness,
        cv=cv,
        best_genome=jnp.where(improve, population[i], state.best_genome),
        best_fitness=jnp.where(improve, fitness[i], state.best_fitness),
        best_cv=jnp.where(improve, cv[i], state.best_cv),
        generation=state.generation + 1,
    )


def greedy_tell(state: SOState, genomes, fitness, constraints=None) -> SOState:
    """Member-wise greedy replacement: the new genome wins unless strictly worse."""
    x, f, cv = evaluated(genomes, fitness, constraints)
    keep_old = lex_less(state.fitness, state.cv, f, cv)
    pop = jnp.where(keep_old[:, None], state.population, x)
    return so_finish(state, pop, jnp.where(keep_old, state.fitness, f), jnp.where(keep_old, state.cv, cv))
