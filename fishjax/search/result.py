"""What a search run returns: its curves and its answer.

``RunResult`` keeps every generation's records (best, median, feasible fraction,
hypervolume, the history) and the final algorithm state, and reads the answer off them in
the problem's own units and sense, in the names pymoo users know:

- ``X`` the design values, ``F`` the objectives, ``G`` the constraints (``g <= 0`` feasible),
  ``CV`` the total violation ``sum(max(0, g))``;
- single-objective run: per replicate, its best-ever design by Deb's rule (feasible first,
  then the best objective): ``X [R, D]``, ``F [R, M]``, ``G [R, C]``, ``CV [R]``;
- multi-objective run: per replicate, the non-dominated front of its final population (the
  feasible members when any, duplicates dropped): tuples of R arrays ``[K_r, ...]``;
- :meth:`RunResult.front` gives one replicate's answer as a :class:`Designs`,
  :meth:`RunResult.best_design` the overall best single-objective design as ``{name: value}``.

``X``, ``F`` and ``CV`` are the values the search itself recorded (no new evaluation); ``G``
is not kept in the search state, so it is evaluated once for the answer's designs when first
read (for a simulator problem: one batch of swims; nothing for an unconstrained problem).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import jax.numpy as jnp
import numpy as np

from .nsga2 import constrained_dominance
from .problem import Problem


@dataclass(frozen=True)
class Designs:
    """Designs of one replicate, rows aligned: ``X [K, D]`` values in the problem's units,
    ``F [K, M]`` objectives (problem sense), ``G [K, C]`` constraints, ``CV [K]`` violation,
    ``genomes [K, D]`` in [0, 1]; ``names`` / ``units`` of X's columns."""

    X: np.ndarray
    F: np.ndarray
    G: np.ndarray
    CV: np.ndarray
    genomes: np.ndarray
    names: tuple
    units: tuple

    def __len__(self) -> int:
        return len(self.X)

    def as_dicts(self) -> list[dict]:
        """One ``{name: value}`` per design (values in their units)."""
        return [dict(zip(self.names, map(float, row))) for row in self.X]


def first_front(fitness, cv) -> np.ndarray:
    """Indices of the members no other constraint-dominates (NSGA-II's rule,
    :func:`~fishjax.search.nsga2.constrained_dominance`: the non-dominated feasible ones, or
    the least violating ones when none is feasible), in minimisation form ``fitness [P, M]``,
    NaN the worst; duplicates of one objective vector kept once (the first)."""
    f = np.asarray(fitness, np.float32)
    dominated = np.any(np.asarray(constrained_dominance(jnp.asarray(f), jnp.asarray(cv, jnp.float32))), axis=0)
    keep = np.flatnonzero(~dominated)
    _, first = np.unique(np.where(np.isnan(f[keep]), np.inf, f[keep]), axis=0, return_index=True)
    return keep[np.sort(first)]


@dataclass
class RunResult:
    best: np.ndarray  # [G, R, M] best member per objective (feasible ones when any)
    median: np.ndarray  # [G, R, M] population median per objective
    feasible_fraction: np.ndarray  # [G, R]
    hypervolume: np.ndarray | None  # [G, R] of the feasible population, if hv_ref given
    history_generations: np.ndarray  # [H]
    history_genomes: np.ndarray | None  # [H, R, P, D] every individual evaluated at those gens
    history_objectives: np.ndarray | None  # [H, R, P, M] problem sense
    history_constraints: np.ndarray | None  # [H, R, P, C]
    state: Any  # final algorithm state, leading axis R
    num_generations: int
    problem: Problem | None = None  # the problem searched (the answer's units, sense and G)

    @property
    def num_replicates(self) -> int:
        return int(self.feasible_fraction.shape[1])

    @property
    def multi_objective(self) -> bool:
        """Whether the answer is a front (a population state without a best-ever member)."""
        return not hasattr(self.state, "best_genome")

    def _problem(self) -> Problem:
        if self.problem is None:
            raise ValueError("this RunResult does not know its problem (built by hand?): pass problem= to read "
                             "its answer")
        return self.problem

    def _answer_genomes(self, r: int):
        """(genomes [K, D], minimisation-form fitness [K, M], cv [K]) of replicate r's answer."""
        st, m = self.state, self._problem().num_objectives
        if not self.multi_objective:
            return (np.asarray(st.best_genome[r], np.float32)[None], np.asarray(st.best_fitness[r]).reshape(1, m),
                    np.asarray(st.best_cv[r]).reshape(1))
        pop, fit, cv = (np.asarray(st.population[r], np.float32), np.asarray(st.fitness[r]).reshape(-1, m),
                        np.asarray(st.cv[r]).reshape(-1))
        i = first_front(fit, cv)
        return pop[i], fit[i], cv[i]

    @functools.cached_property
    def _answers(self) -> tuple:
        prob = self._problem()
        parts = [self._answer_genomes(r) for r in range(self.num_replicates)]
        # every replicate's designs decoded in one call
        values = np.asarray(prob.values(np.concatenate([g for g, _, _ in parts])), np.float64)
        rows = np.split(values, np.cumsum([len(g) for g, _, _ in parts])[:-1])
        return tuple(Designs(X=x, F=np.asarray(prob.from_minimization(fit), np.float32), G=None,
                             CV=cv.astype(np.float32), genomes=g, names=prob.names, units=prob.units)
                     for x, (g, fit, cv) in zip(rows, parts))

    @functools.cached_property
    def _constraints(self) -> tuple:
        """G of every replicate's answer, from one evaluation of all their genomes."""
        prob, ans = self._problem(), self._answers
        if prob.num_constraints == 0:
            return tuple(np.zeros((len(a), 0), np.float32) for a in ans)
        genomes = np.concatenate([a.genomes for a in ans])
        _, g = prob.evaluate(genomes)
        return tuple(np.split(np.asarray(g, np.float32), np.cumsum([len(a) for a in ans])[:-1]))

    def front(self, replicate: int = 0) -> Designs:
        """Replicate ``replicate``'s answer (its best design, or its non-dominated front)."""
        r = int(replicate)
        if not 0 <= r < self.num_replicates:
            raise ValueError(f"replicate must lie in [0, {self.num_replicates - 1}], got {replicate!r}")
        a = self._answers[r]
        return Designs(X=a.X, F=a.F, G=self._constraints[r], CV=a.CV, genomes=a.genomes, names=a.names,
                       units=a.units)

    def _per_replicate(self, field: str):
        rows = [getattr(self.front(r), field) for r in range(self.num_replicates)]
        return tuple(rows) if self.multi_objective else np.concatenate(rows)

    @property
    def X(self):
        """Design values in the problem's units: ``[R, D]`` (single objective) or R fronts."""
        return self._per_replicate("X")

    @property
    def F(self):
        """Objectives in the problem's sense: ``[R, M]`` or R fronts ``[K_r, M]``."""
        return self._per_replicate("F")

    @property
    def G(self):
        """Constraints (``g <= 0`` feasible): ``[R, C]`` or R fronts ``[K_r, C]``."""
        return self._per_replicate("G")

    @property
    def CV(self):
        """Total violation ``sum(max(0, g))``: ``[R]`` or R fronts ``[K_r]``."""
        return self._per_replicate("CV")

    @property
    def best_replicate(self) -> int:
        """The replicate whose best design is best overall (Deb's rule; single objective)."""
        if self.multi_objective:
            raise ValueError("a multi-objective run has a front per replicate, not one best design: use front(r)")
        fit = np.asarray(self.state.best_fitness, np.float64).reshape(self.num_replicates)
        cv = np.asarray(self.state.best_cv, np.float64).reshape(self.num_replicates)
        fit = np.where(np.isnan(fit), np.inf, fit)
        return int(np.lexsort((fit, cv))[0])

    def best_design(self, replicate: int | None = None) -> dict:
        """``{name: value}`` (the genes' units) of the best design of ``replicate``, or of the
        best replicate (:attr:`best_replicate`) by default."""
        r = self.best_replicate if replicate is None else replicate
        return self.front(r).as_dicts()[0]
