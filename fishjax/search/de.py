"""DE/best/2/bin (Storn & Price), dissertation ch. 6-7 (F 0.8, CR 0.7).

v_i = x_best + F (x_r1 - x_r2 + x_r3 - x_r4) with r1..r4 pairwise distinct and != i;
binomial crossover with one forced index j_rand; greedy (ties accepted) selection by
Deb's rule; mutant genes outside [0, 1] are repaired by ``bound_handling``:
``"clip"`` (to the bound), ``"midpoint"`` (half-way between the target gene and the bound)
or ``"random"`` (uniform in [0, 1], as scipy does).

evosax 0.3.2's ``DifferentialEvolution(num_diff=2)`` draws each difference pair
separately (so r1..r4 may repeat across pairs) and never repairs bounds; this module
fixes both (see tests/test_search_de.py)."""
from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from .. import struct
from .base import SOState, greedy_tell, so_init
from .operators import check_float, check_int, first_ask, lex_argmin, randint_from, uniforms

BOUND_HANDLING = ("clip", "midpoint", "random")


@struct.dataclass
class DEParams:
    differential_weight: float = 0.8  # F, ch. 6.1
    crossover_rate: float = 0.7  # CR, ch. 6.1


def sample_distinct(key: jax.Array | None, population_size: int, k: int, u: jax.Array | None = None) -> jax.Array:
    """[P, k] indices; row i holds k pairwise-distinct indices, none equal to i.
    (``u`` [P, k] uniforms may be given instead of drawing them from ``key``.)"""
    p = population_size
    u = uniforms(key, (p, k))[0] if u is None else u
    chosen = jnp.arange(p)[:, None]
    for j in range(k):
        r = randint_from(u[:, j], 0, p - 1 - j)
        for t in range(j + 1):  # walk past the sorted excluded values -> r-th free index
            r = r + (r >= jnp.sort(chosen, axis=1)[:, t])
        chosen = jnp.concatenate([chosen, r[:, None]], axis=1)
    return chosen[:, 1:]


@dataclass(frozen=True)
class DE:
    population_size: int
    num_dims: int
    bound_handling: str = "random"

    def __post_init__(self):
        check_int("population_size", self.population_size, 5)  # i + 4 distinct others
        check_int("num_dims", self.num_dims, 1)
        if self.bound_handling not in BOUND_HANDLING:
            raise ValueError(f"bound_handling must be one of {BOUND_HANDLING}, got {self.bound_handling!r}")

    def default_params(self, differential_weight: float = 0.8, crossover_rate: float = 0.7) -> DEParams:
        return DEParams(
            differential_weight=check_float("differential_weight", differential_weight, 0.0, 2.0, low_open=True),
            crossover_rate=check_float("crossover_rate", crossover_rate, 0.0, 1.0),
        )

    def init(self, key: jax.Array, params: DEParams | None = None) -> SOState:
        return so_init(key, self.population_size, self.num_dims, params or self.default_params())

    def ask(self, key: jax.Array, state: SOState) -> tuple[jax.Array, SOState]:
        p, d = self.population_size, self.num_dims
        u_r, u_cr, u_j, u_b = uniforms(key, (p, 4), (p, d), (p, 1), (p, d))
        x = state.population
        r = sample_distinct(None, p, 4, u_r)
        best = x[lex_argmin(state.fitness, state.cv)]
        v = best + state.params.differential_weight * (x[r[:, 0]] - x[r[:, 1]] + x[r[:, 2]] - x[r[:, 3]])
        j_rand = randint_from(u_j, 0, d)
        cross = (u_cr < state.params.crossover_rate) | (jnp.arange(d) == j_rand)
        u = jnp.where(cross, v, x)
        out = (u < 0.0) | (u > 1.0)
        if self.bound_handling == "clip":
            u = jnp.clip(u, 0.0, 1.0)
        elif self.bound_handling == "midpoint":
            u = jnp.where(u < 0.0, 0.5 * x, jnp.where(u > 1.0, 0.5 * (x + 1.0), u))
        else:
            u = jnp.where(out, u_b, u)
        return first_ask(state, u), state

    def tell(self, state: SOState, genomes: jax.Array, fitness: jax.Array,
             constraints: jax.Array | None = None) -> SOState:
        return greedy_tell(state, genomes, fitness, constraints)
