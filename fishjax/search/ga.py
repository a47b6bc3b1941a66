"""Genetic algorithm of dissertation ch. 3.1.3.

1-D trivial geography (Spector & Klein 2005): member i lives on a ring and both of its
parents are tournament winners drawn (with replacement) from the window
``i-radius .. i+radius``; the child replaces member i (generational). Single-point
crossover with a rate, per-gene Gaussian mutation (variance 0.01) clipped to [0, 1],
and elitism: the ``num_elites`` best members are copied unchanged to their own slots."""
from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from .. import struct
from .base import SOState, evaluated, so_finish, so_init
from .operators import (
    check_float,
    check_int,
    first_ask,
    gaussian_mutation,
    lex_order,
    randint_from,
    single_point_crossover,
    tournament,
    uniforms,
)


@struct.dataclass
class GAParams:
    crossover_rate: float = 0.75  # ch. 7 EEA GA (ch. 3 does not state it)
    mutation_rate: float = 1.0  # per gene; default_params() sets 1/D ("one gene per genome", ch. 7)
    mutation_sigma: float = 0.1  # ch. 3.1.3: variance 0.01


@dataclass(frozen=True)
class GA:
    population_size: int
    num_dims: int
    tournament_size: int = 3  # ch. 3 (2 for the EEA of ch. 7)
    radius: int | None = None  # window half-width; None -> min(5, (P-1)//2) (not in the dissertation)
    num_elites: int = 1

    def __post_init__(self):
        p = check_int("population_size", self.population_size, 2)
        check_int("num_dims", self.num_dims, 1)
        hi = max(1, (p - 1) // 2)
        if self.radius is None:
            object.__setattr__(self, "radius", min(5, hi))
        check_int("radius", self.radius, 1, hi)
        check_int("tournament_size", self.tournament_size, 1, 2 * self.radius + 1)
        check_int("num_elites", self.num_elites, 0, p - 1)

    def default_params(self, crossover_rate: float = 0.75, mutation_rate: float | None = None,
                       mutation_sigma: float = 0.1) -> GAParams:
        mr = 1.0 / self.num_dims if mutation_rate is None else mutation_rate
        return GAParams(
            crossover_rate=check_float("crossover_rate", crossover_rate, 0.0, 1.0),
            mutation_rate=check_float("mutation_rate", mr, 0.0, 1.0),
            mutation_sigma=check_float("mutation_sigma", mutation_sigma, 0.0, 1e3),
        )

    def init(self, key: jax.Array, params: GAParams | None = None) -> SOState:
        return so_init(key, self.population_size, self.num_dims, params or self.default_params())

    def ask(self, key: jax.Array, state: SOState) -> tuple[jax.Array, SOState]:
        p, k, r = self.population_size, self.tournament_size, self.radius
        k_sel, k_x, k_m = jax.random.split(key, 3)
        offsets = randint_from(uniforms(k_sel, (2 * p, k))[0], -r, r + 1)
        home = jnp.tile(jnp.arange(p), 2)[:, None]
        winners = tournament(None, (state.cv, state.fitness), (home + offsets) % p)
        a, b = state.population[winners[:p]], state.population[winners[p:]]
        prm = state.params
        child = single_point_crossover(k_x, a, b, prm.crossover_rate)
        child = gaussian_mutation(k_m, child, prm.mutation_rate, prm.mutation_sigma)
        if self.num_elites:
            elite = lex_order(state.cv, state.fitness)[: self.num_elites]
            child = child.at[elite].set(state.population[elite])
        return first_ask(state, child), state

    def tell(self, state: SOState, genomes: jax.Array, fitness: jax.Array,
             constraints: jax.Array | None = None) -> SOState:
        x, f, cv = evaluated(genomes, fitness, constraints)
        return so_finish(state, x, f, cv)
