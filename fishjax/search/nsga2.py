"""NSGA-II (Deb et al. 2002), hand-written.

Constraint-domination (Deb): a feasible member beats an infeasible one, of two
infeasible ones the smaller total violation wins, two feasible ones compare by Pareto
domination. Ranks come from peeling a domination-count matrix in a ``lax.while_loop``
(O(N^2) per front, stopping as soon as the survivors are ranked); crowding distance is
normalised by each front's objective range with infinite ends. Parents are picked by
binary tournament on (rank, -crowding), varied by SBX and bounded polynomial mutation.

Defaults (:meth:`NSGA2.default_params`) and their sources:

- crossover probability 0.9 per pair, SBX per-variable probability 0.5: Deb et al. 2002,
  Deb's reference code and pymoo 0.6.2 (``SBX(prob=0.9, prob_var=0.5)``);
- mutation probability per variable ``min(0.5, 1/n)`` for n variables (about one mutated
  gene per child): Deb et al. 2002 recommend p_m = 1/n; pymoo 0.6.2's ``PM`` uses
  per-variable ``min(0.5, 1/n)`` (``Mutation.get_prob_var``);
- each child mutated with probability ``mutation_prob_individual`` = 1.0. pymoo's ``PM``
  mutates a child with probability 0.9 (``PM(prob=0.9)``) and then each of its variables
  with ``min(0.5, 1/n)``: :meth:`NSGA2.pymoo_params` gives that per-individual form;
- distribution indices eta_c = eta_m = 10: the dissertation's ch. 4 settings (pymoo uses
  15 / 20, see :meth:`NSGA2.pymoo_params`).

Before fishjax 0.2 the default mutation probability was the dissertation's ch. 4 value 0.33 per
variable (about 10 mutated genes of a 30-variable child); :meth:`NSGA2.chapter4_params`
keeps it."""
from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from .. import struct
from .operators import (
    check_even,
    check_float,
    check_int,
    first_ask,
    lex_order,
    polynomial_mutation,
    polynomial_mutation_shapes,
    randint_from,
    sanitize,
    sbx,
    sbx_shapes,
    tournament,
    uniform_population,
    uniforms,
    violation,
)


@struct.dataclass
class NSGA2Params:
    """Runtime hyper-parameters (see the module docstring for the defaults' sources;
    ch. 4 uses 0.9 / 0.33 / 10 / 10, ch. 5.1.7 0.9 / 0.2 / 20 / 20)."""

    crossover_prob: float = 0.9  # per pair
    mutation_prob: float | None = None  # per variable (Deb's pmut_real); None -> min(0.5, 1/n) at init
    eta_c: float = 10.0
    eta_m: float = 10.0
    sbx_prob_var: float = 0.5  # per-variable SBX probability inside a crossing pair
    mutation_prob_individual: float = 1.0  # probability that a child is mutated at all (pymoo: 0.9)


@struct.dataclass
class NSGA2State:
    population: jax.Array  # [P, D]
    fitness: jax.Array  # [P, M] minimised
    cv: jax.Array  # [P] total violation
    rank: jax.Array  # [P] int32, 0 = first front
    crowding: jax.Array  # [P]
    generation: jax.Array
    params: NSGA2Params


def constrained_dominance(fitness: jax.Array, cv: jax.Array) -> jax.Array:
    """[N, N] bool, entry (i, j) true when i constraint-dominates j."""
    f, cv = sanitize(fitness), jnp.asarray(cv, jnp.float32)
    le = jnp.all(f[:, None, :] <= f[None, :, :], axis=-1)
    lt = jnp.any(f[:, None, :] < f[None, :, :], axis=-1)
    feas = cv <= 0.0
    fi, fj = feas[:, None], feas[None, :]
    return (fi & ~fj) | (~fi & ~fj & (cv[:, None] < cv[None, :])) | (fi & fj & le & lt)


def nondominated_rank(fitness: jax.Array, cv: jax.Array | None = None, n_stop: int | None = None,
                      present: jax.Array | None = None) -> jax.Array:
    """Front index of each row (0 = non-dominated). Peeling stops once at least
    ``n_stop`` rows are ranked; the rest get rank N. Rows with ``present`` false (bool
    [N]) take no part: they dominate nobody and keep rank N."""
    n = fitness.shape[0]
    cv = jnp.zeros((n,), jnp.float32) if cv is None else cv
    n_stop = n if n_stop is None else n_stop
    dom = constrained_dominance(fitness, cv)
    if present is not None:
        dom = dom & present[:, None]
    dom = dom.astype(jnp.float32)
    count = jnp.sum(dom, axis=0)
    if present is not None:
        count = jnp.where(present, count, jnp.inf)  # never reaches 0: never ranked

    def cond(c):
        k, _, _, done = c
        return (done < n_stop) & (k < n)

    def body(c):
        k, rank, count, done = c
        front = (count == 0) & (rank == n)
        rank = jnp.where(front, k, rank)
        count = count - front.astype(jnp.float32) @ dom
        return k + 1, rank, count, done + jnp.sum(front)

    init = (jnp.int32(0), jnp.full((n,), n, jnp.int32), count, jnp.int32(0))
    return jax.lax.while_loop(cond, body, init)[1]


def crowding_distance(fitness: jax.Array, rank: jax.Array) -> jax.Array:
    """Crowding distance within each front (rows sharing a rank). Per objective, rows
    are sorted by (value, index); the ends get +inf, the others the gap between their
    neighbours over the front's range (0 where the range is 0)."""
    f = sanitize(fitness)
    n, m = f.shape
    idx = jnp.arange(n)
    dist = jnp.zeros((n,), jnp.float32)
    for j in range(m):
        col = f[:, j]
        order = jnp.lexsort((idx, col, rank))
        v, r = col[order], rank[order]
        lo = jax.ops.segment_min(col, rank, num_segments=n + 1)[r]
        hi = jax.ops.segment_max(col, rank, num_segments=n + 1)[r]
        inner = jnp.concatenate([jnp.array([False]), r[1:] == r[:-1]]) & jnp.concatenate(
            [r[:-1] == r[1:], jnp.array([False])]
        )
        gap = jnp.concatenate([v[2:] - v[:-2]], axis=0)
        gap = jnp.concatenate([jnp.zeros(1), gap, jnp.zeros(1)])
        span = hi - lo
        d = jnp.where(span > 0, gap / jnp.where(span > 0, span, 1.0), 0.0)
        d = jnp.where(jnp.isnan(d), 0.0, d)
        d = jnp.where(inner, d, jnp.inf)
        dist = dist.at[order].add(d)
    return dist


def rank_and_crowd(fitness, cv, n_stop, present=None):
    rank = nondominated_rank(fitness, cv, n_stop, present)
    return rank, crowding_distance(fitness, rank)


@dataclass(frozen=True)
class NSGA2:
    population_size: int
    num_dims: int
    num_objectives: int = 2

    def __post_init__(self):
        check_even("population_size", check_int("population_size", self.population_size, 4))
        check_int("num_dims", self.num_dims, 1)
        check_int("num_objectives", self.num_objectives, 1)

    @property
    def default_mutation_prob(self) -> float:
        """Per-variable mutation probability ``min(0.5, 1/num_dims)`` (pymoo's ``PM``)."""
        return min(0.5, 1.0 / self.num_dims)

    def default_params(self, crossover_prob: float = 0.9, mutation_prob: float | None = None, eta_c: float = 10.0,
                       eta_m: float = 10.0, sbx_prob_var: float = 0.5,
                       mutation_prob_individual: float = 1.0) -> NSGA2Params:
        """Hyper-parameters, validated. Defaults: crossover 0.9 per pair, mutation
        ``min(0.5, 1/num_dims)`` per variable (``mutation_prob=None``) applied to every child
        (``mutation_prob_individual=1``), eta_c = eta_m = 10, SBX per-variable probability
        0.5. Sources in the module docstring; pymoo's settings are :meth:`pymoo_params`."""
        mp = self.default_mutation_prob if mutation_prob is None else mutation_prob
        return NSGA2Params(
            crossover_prob=check_float("crossover_prob", crossover_prob, 0.0, 1.0),
            mutation_prob=check_float("mutation_prob", mp, 0.0, 1.0),
            eta_c=check_float("eta_c", eta_c, 0.0, 1e4),
            eta_m=check_float("eta_m", eta_m, 0.0, 1e4),
            sbx_prob_var=check_float("sbx_prob_var", sbx_prob_var, 0.0, 1.0),
            mutation_prob_individual=check_float("mutation_prob_individual", mutation_prob_individual, 0.0, 1.0),
        )

    def pymoo_params(self) -> NSGA2Params:
        """pymoo 0.6.2's NSGA-II operators: ``SBX(eta=15, prob=0.9, prob_var=0.5)`` and
        ``PM(eta=20, prob=0.9)`` — each child mutated with probability 0.9, then each of its
        variables with ``min(0.5, 1/n)``."""
        return self.default_params(0.9, None, 15.0, 20.0, 0.5, mutation_prob_individual=0.9)

    def chapter4_params(self) -> NSGA2Params:
        """Dissertation ch. 4: crossover 0.9, mutation 0.33 per variable, eta_c = eta_m = 10
        (the library default before the default mutation became ``min(0.5, 1/n)``)."""
        return self.default_params(0.9, 0.33, 10.0, 10.0)

    def chapter5_params(self) -> NSGA2Params:
        """Dissertation ch. 5.1.7: 0.9 / 0.2 / 20 / 20."""
        return self.default_params(0.9, 0.2, 20.0, 20.0)

    def init(self, key: jax.Array, params: NSGA2Params | None = None) -> NSGA2State:
        p, m = self.population_size, self.num_objectives
        params = params or self.default_params()
        if params.mutation_prob is None:
            params = params.replace(mutation_prob=self.default_mutation_prob)
        return NSGA2State(
            population=uniform_population(key, p, self.num_dims),
            fitness=jnp.full((p, m), jnp.inf, jnp.float32),
            cv=jnp.zeros((p,), jnp.float32),
            rank=jnp.zeros((p,), jnp.int32),
            crowding=jnp.zeros((p,), jnp.float32),
            generation=jnp.asarray(0, jnp.int32),
            params=params,
        )

    def ask(self, key: jax.Array, state: NSGA2State) -> tuple[jax.Array, NSGA2State]:
        p, d = self.population_size, self.num_dims
        # every uniform of the generation from one threefry call (each separate call
        # costs compile time): tournament, SBX, polynomial mutation
        u = uniforms(key, (p, 2), *sbx_shapes(p // 2, d), *polynomial_mutation_shapes((p, d)))
        cand = randint_from(u[0], 0, p)
        par = tournament(None, (state.rank, -state.crowding), cand)
        a, b = state.population[par[: p // 2]], state.population[par[p // 2 :]]
        prm = state.params
        c1, c2 = sbx(None, a, b, prm.crossover_prob, prm.eta_c, prm.sbx_prob_var, u=u[1:5])
        kids = polynomial_mutation(None, jnp.concatenate([c1, c2]), prm.mutation_prob, prm.eta_m,
                                   prm.mutation_prob_individual, u=u[5:])
        return first_ask(state, kids), state

    def tell(self, state: NSGA2State, genomes: jax.Array, fitness: jax.Array,
             constraints: jax.Array | None = None) -> NSGA2State:
        """Survival: rank and crowd the previous population and the offspring together
        and keep the best P by (rank, -crowding), ties by position (previous population
        first). In generation 0 there is no previous population: its slots take no part
        (they dominate nobody and are never ranked), so the evaluated initial population
        survives whole, sorted."""
        p = self.population_size
        x = jnp.asarray(genomes, jnp.float32)
        f = sanitize(fitness).reshape(p, self.num_objectives)
        cv = violation(constraints, p)
        xx = jnp.concatenate([state.population, x])
        ff = jnp.concatenate([state.fitness, f])
        cc = jnp.concatenate([state.cv, cv])
        present = jnp.concatenate([jnp.full((p,), state.generation > 0), jnp.ones((p,), bool)])
        rank, crowd = rank_and_crowd(ff, cc, p, present)
        keep = lex_order(rank, -crowd)[:p]
        return state.replace(population=xx[keep], fitness=ff[keep], cv=cc[keep], rank=rank[keep], crowding=crowd[keep],
                             generation=state.generation + 1)
