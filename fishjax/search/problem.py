"""Problem interface and standard test problems.

Conventions
-----------
* Genomes are ``[P, D]`` arrays in [0, 1]; a problem decodes them linearly to
  ``[lower, upper]`` before calling its function.
* ``fn(x)`` takes the decoded batch ``[P, D]`` and returns objectives ``[P, M]`` (or
  ``[P]``), optionally with constraints ``[P, C]`` as a tuple ``(objectives, constraints)``.
* Constraints: ``g <= 0`` is feasible; the violation is ``sum(max(0, g))``.
* ``space`` (a :class:`fishjax.genes.GeneSpace`, optional) names the genes and their units
  for a problem whose ``fn`` decodes genes itself (bounds 0..1, e.g.
  :func:`fishjax.fish_problem`): :meth:`Problem.values` and a ``RunResult``'s answer are then
  in the space's units.
* ``maximize`` (bool or one bool per objective) states the sense of each objective.
  Algorithms always minimise: :meth:`Problem.fitness` negates maximised objectives and
  maps NaN to +inf (the worst value).
"""
from __future__ import annotations

import functools
import inspect
from dataclasses import dataclass, field
from typing import Callable, TypeVar, cast

import jax
import jax.numpy as jnp

from ..genes import GeneSpace
from .operators import check_int, sanitize


@dataclass(frozen=True, eq=False)
class Problem:
    """A batch objective over genomes in [0, 1] (see module docstring)."""

    name: str
    num_dims: int
    fn: Callable
    num_objectives: int = 1
    num_constraints: int = 0
    lower: float | tuple = 0.0
    upper: float | tuple = 1.0
    maximize: bool | tuple = False
    info: dict = field(default_factory=dict)
    space: GeneSpace | None = None

    def __post_init__(self):
        check_int("num_dims", self.num_dims, 1)
        check_int("num_objectives", self.num_objectives, 1)
        check_int("num_constraints", self.num_constraints, 0)
        lo = jnp.broadcast_to(jnp.asarray(self.lower, jnp.float32), (self.num_dims,))
        hi = jnp.broadcast_to(jnp.asarray(self.upper, jnp.float32), (self.num_dims,))
        if not bool(jnp.all(hi > lo)):
            raise ValueError(f"upper must exceed lower for every variable of {self.name}")
        mx = self.maximize
        mx = (bool(mx),) * self.num_objectives if isinstance(mx, (bool, int)) else tuple(map(bool, mx))
        if len(mx) != self.num_objectives:
            raise ValueError(f"maximize needs {self.num_objectives} entries, got {len(mx)}")
        object.__setattr__(self, "_lo", lo)
        object.__setattr__(self, "_hi", hi)
        object.__setattr__(self, "_sign", jnp.asarray([-1.0 if m else 1.0 for m in mx], jnp.float32))
        object.__setattr__(self, "maximize_flags", mx)
        if self.space is not None:
            if not isinstance(self.space, GeneSpace) or self.space.size != self.num_dims:
                raise ValueError(f"space of {self.name} must be a GeneSpace of num_dims={self.num_dims} genes, "
                                 f"got {self.space!r}")
            if not (bool(jnp.all(lo == 0.0)) and bool(jnp.all(hi == 1.0))):
                raise ValueError(f"{self.name}: a problem with a space decodes its genes itself, so lower and upper "
                                 "must stay 0 and 1")

    @property
    def names(self) -> tuple[str, ...]:
        """The design variables' names (the space's genes, else ``x0, x1, ...``)."""
        return self.space.names if self.space is not None else tuple(f"x{i}" for i in range(self.num_dims))

    @property
    def units(self) -> tuple[str, ...]:
        return self.space.units if self.space is not None else ("",) * self.num_dims

    def values(self, genomes) -> jax.Array:
        """[P, D] genes in [0, 1] -> the design values ``[P, D]`` in the problem's units (the
        space's decode if it has one, else :meth:`decode`)."""
        return self.space.values(genomes) if self.space is not None else self.decode(genomes)

    def decode(self, genomes: jax.typing.ArrayLike) -> jax.Array:
        """[P, D] genes in [0, 1] -> physical values in [lower, upper]."""
        return self._lo + jnp.asarray(genomes, jnp.float32) * (self._hi - self._lo)

    def evaluate(self, genomes: jax.typing.ArrayLike) -> tuple[jax.Array, jax.Array]:
        """Objectives ``[P, M]`` (problem's own sense) and constraints ``[P, C]``."""
        genomes = jnp.asarray(genomes, jnp.float32)
        if genomes.ndim != 2 or genomes.shape[1] != self.num_dims:
            raise ValueError(f"{self.name}: genomes must be [P, {self.num_dims}], got {genomes.shape}")
        out = self.fn(self.decode(genomes))
        f, g = out if isinstance(out, tuple) else (out, None)
        p = genomes.shape[0]
        f = jnp.asarray(f, jnp.float32).reshape(p, self.num_objectives)
        g = jnp.zeros((p, 0), jnp.float32) if g is None else jnp.asarray(g, jnp.float32).reshape(p, self.num_constraints)
        return f, g

    def to_minimization(self, objectives: jax.typing.ArrayLike) -> jax.Array:
        """Problem-sense objectives -> minimisation form (maximised ones negated)."""
        return objectives * self._sign

    def from_minimization(self, fitness: jax.typing.ArrayLike) -> jax.Array:
        return fitness * self._sign

    def fitness(self, genomes: jax.typing.ArrayLike) -> tuple[jax.Array, jax.Array]:
        """Minimisation-form fitness ``[P, M]`` (NaN -> +inf) and constraints ``[P, C]``."""
        f, g = self.evaluate(genomes)
        return sanitize(self.to_minimization(f)), g


# ----------------------------------------------------------- standard problems
# Each factory returns one shared (frozen) Problem per argument tuple, so repeated
# ``run(algo, fs.zdt1(), ...)`` calls hit the driver's compile cache.


_Factory = TypeVar("_Factory", bound=Callable[..., Problem])


def _shared(factory: _Factory) -> _Factory:
    """Memoise a problem factory on its bound arguments (``zdt1()`` is ``zdt1(30)``)."""
    sig = inspect.signature(factory)
    cached = functools.lru_cache(maxsize=None)(factory)

    @functools.wraps(factory)
    def make(*args, **kwargs):
        bound = sig.bind(*args, **kwargs)
        bound.apply_defaults()
        try:
            hash(bound.args)
        except TypeError:  # e.g. an array argument: a new problem each call
            return factory(*bound.args)
        return cached(*bound.args)

    return cast(_Factory, make)



@_shared
def sphere(num_dims: int = 10, bound: float = 5.12) -> Problem:
    return Problem("sphere", num_dims, lambda x: jnp.sum(x**2, axis=1), lower=-bound, upper=bound)


@_shared
def rosenbrock(num_dims: int = 10, lower: float = -2.048, upper: float = 2.048) -> Problem:
    def fn(x):
        return jnp.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1.0 - x[:, :-1]) ** 2, axis=1)

    return Problem("rosenbrock", num_dims, fn, lower=lower, upper=upper)


def _zdt(x, h):
    f1 = x[:, 0]
    g = 1.0 + 9.0 * jnp.mean(x[:, 1:], axis=1)
    return jnp.stack([f1, g * h(f1 / g, f1)], axis=1)


@_shared
def zdt1(num_dims: int = 30) -> Problem:
    """ZDT1 (Zitzler, Deb & Thiele 2000), as pymoo's ``ZDT1``: convex front f2 = 1 - sqrt(f1)."""
    check_int("num_dims", num_dims, 2)
    return Problem("zdt1", num_dims, lambda x: _zdt(x, lambda r, f1: 1.0 - jnp.sqrt(r)), num_objectives=2)


@_shared
def zdt2(num_dims: int = 30) -> Problem:
    """ZDT2, as pymoo's ``ZDT2``: concave front f2 = 1 - f1^2."""
    check_int("num_dims", num_dims, 2)
    return Problem("zdt2", num_dims, lambda x: _zdt(x, lambda r, f1: 1.0 - r**2), num_objectives=2)


@_shared
def zdt3(num_dims: int = 30) -> Problem:
    """ZDT3, as pymoo's ``ZDT3``: five disconnected front pieces,
    f2 = 1 - sqrt(f1) - f1 sin(10 pi f1)."""
    check_int("num_dims", num_dims, 2)
    h = lambda r, f1: 1.0 - jnp.sqrt(r) - r * jnp.sin(10.0 * jnp.pi * f1)
    return Problem("zdt3", num_dims, lambda x: _zdt(x, h), num_objectives=2)


@_shared
def zdt4(num_dims: int = 10) -> Problem:
    """ZDT4, as pymoo's ``ZDT4``: x1 in [0, 1], the others in [-5, 5]; g is Rastrigin-like
    (21^9 local fronts), the true front is ZDT1's."""
    check_int("num_dims", num_dims, 2)

    def fn(x):
        f1, rest = x[:, 0], x[:, 1:]
        g = 1.0 + 10.0 * (num_dims - 1) + jnp.sum(rest**2 - 10.0 * jnp.cos(4.0 * jnp.pi * rest), axis=1)
        return jnp.stack([f1, g * (1.0 - jnp.sqrt(f1 / g))], axis=1)

    lower, upper = (0.0,) + (-5.0,) * (num_dims - 1), (1.0,) + (5.0,) * (num_dims - 1)
    return Problem("zdt4", num_dims, fn, num_objectives=2, lower=lower, upper=upper)


@_shared
def zdt6(num_dims: int = 10) -> Problem:
    """ZDT6, as pymoo's ``ZDT6``: non-uniform density along a concave front,
    f1 = 1 - exp(-4 x1) sin^6(6 pi x1), g = 1 + 9 mean(x2..)^0.25."""
    check_int("num_dims", num_dims, 2)

    def fn(x):
        x1 = x[:, 0]
        f1 = 1.0 - jnp.exp(-4.0 * x1) * jnp.sin(6.0 * jnp.pi * x1) ** 6
        g = 1.0 + 9.0 * jnp.mean(x[:, 1:], axis=1) ** 0.25
        return jnp.stack([f1, g * (1.0 - (f1 / g) ** 2)], axis=1)

    return Problem("zdt6", num_dims, fn, num_objectives=2)


@_shared
def bnh() -> Problem:
    """Binh & Korn: 2 variables, 2 objectives, 2 constraints, exactly as pymoo's ``BNH``
    (its constraints normalised by their constants, g1 / 25 and g2 / 7.7; the feasible
    set and the front are those of the unscaled form, only the violation's scale
    differs)."""

    def fn(x):
        x1, x2 = x[:, 0], x[:, 1]
        f = jnp.stack([4 * x1**2 + 4 * x2**2, (x1 - 5) ** 2 + (x2 - 5) ** 2], axis=1)
        g1 = ((x1 - 5) ** 2 + x2**2 - 25.0) / 25.0
        g2 = -((x1 - 8) ** 2 + (x2 + 3) ** 2 - 7.7) / 7.7
        return f, jnp.stack([g1, g2], axis=1)

    return Problem("bnh", 2, fn, num_objectives=2, num_constraints=2, lower=(0.0, 0.0), upper=(5.0, 3.0))


@_shared
def srn() -> Problem:
    """Srinivas & Deb: 2 variables in [-20, 20], 2 objectives, 2 constraints, exactly as
    pymoo's ``SRN`` (unscaled constraints)."""

    def fn(x):
        x1, x2 = x[:, 0], x[:, 1]
        f = jnp.stack([2 + (x1 - 2) ** 2 + (x2 - 1) ** 2, 9 * x1 - (x2 - 1) ** 2], axis=1)
        g = jnp.stack([x1**2 + x2**2 - 225.0, x1 - 3 * x2 + 10.0], axis=1)
        return f, g

    return Problem("srn", 2, fn, num_objectives=2, num_constraints=2, lower=-20.0, upper=20.0)
