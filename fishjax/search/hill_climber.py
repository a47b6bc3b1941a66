"""Hill climber (dissertation ch. 3.2.1): Gaussian step, keep the better.

``population_size`` independent climbers run side by side (the dissertation used one
climber per run and 100 runs: use ``population_size=1`` and R replicates)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from .. import struct
from .base import SOState, greedy_tell, so_init
from .operators import check_float, check_int, first_ask, normal_from, uniforms


@struct.dataclass
class HillClimberParams:
    # ch. 3.2.1: variance 0.1 GPa^2 on a 0-5 GPa range -> sd sqrt(0.1)/5 in gene units
    sigma: float = math.sqrt(0.1) / 5.0


@dataclass(frozen=True)
class HillClimber:
    population_size: int = 1
    num_dims: int = 1

    def __post_init__(self):
        check_int("population_size", self.population_size, 1)
        check_int("num_dims", self.num_dims, 1)

    def default_params(self, sigma: float = HillClimberParams.sigma) -> HillClimberParams:
        return HillClimberParams(sigma=check_float("sigma", sigma, 0.0, 1e3, low_open=True))

    def init(self, key: jax.Array, params: HillClimberParams | None = None) -> SOState:
        return so_init(key, self.population_size, self.num_dims, params or self.default_params())

    def ask(self, key: jax.Array, state: SOState) -> tuple[jax.Array, SOState]:
        step = state.params.sigma * normal_from(uniforms(key, state.population.shape)[0])
        return first_ask(state, jnp.clip(state.population + step, 0.0, 1.0)), state

    def tell(self, state: SOState, genomes: jax.Array, fitness: jax.Array,
             constraints: jax.Array | None = None) -> SOState:
        return greedy_tell(state, genomes, fitness, constraints)
