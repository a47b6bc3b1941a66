"""Shared building blocks: validation, fitness sanitising, Deb's feasibility rule,
tournament selection and the variation operators (all genomes live in [0, 1])."""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp

# ----------------------------------------------------------------- validation


def check_int(name: str, value, low: int, high: int | None = None) -> int:
    """Return ``value`` as int or raise ValueError naming ``name`` and its range."""
    rng = f"[{low}, {'inf' if high is None else high}]"
    if isinstance(value, bool) or not isinstance(value, (int,)) and not (
        hasattr(value, "__index__")
    ):
        raise ValueError(f"{name} must be an integer in {rng}, got {value!r}")
    value = int(value)
    if value < low or (high is not None and value > high):
        raise ValueError(f"{name} must be an integer in {rng}, got {value}")
    return value


def check_float(name: str, value, low: float, high: float, *, low_open=False) -> float:
    """Return ``value`` as float or raise ValueError naming ``name`` and its range."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [{low}, {high}], got {value!r}") from None
    bad = not math.isfinite(v) or v > high or (v <= low if low_open else v < low)
    if bad:
        lb = "(" if low_open else "["
        raise ValueError(f"{name} must be a number in {lb}{low}, {high}], got {value!r}")
    return v


def check_even(name: str, value: int) -> int:
    if value % 2:
        raise ValueError(f"{name} must be even (offspring are made in pairs), got {value}")
    return value


# ------------------------------------------------------------ fitness helpers


def sanitize(fitness: jax.typing.ArrayLike) -> jax.Array:
    """float32 copy with NaN (and -inf is kept) replaced by +inf: NaN is the worst."""
    f = jnp.asarray(fitness, jnp.float32)
    return jnp.where(jnp.isnan(f), jnp.inf, f)


def violation(constraints, n: int) -> jax.Array:
    """Total constraint violation ``sum(max(0, g))`` per row, ``g <= 0`` feasible.

    ``None`` or zero columns -> zeros; NaN constraints -> +inf (infeasible)."""
    if constraints is None:
        return jnp.zeros((n,), jnp.float32)
    g = jnp.asarray(constraints, jnp.float32).reshape(n, -1)
    if g.shape[1] == 0:
        return jnp.zeros((n,), jnp.float32)
    g = jnp.where(jnp.isnan(g), jnp.inf, g)
    return jnp.sum(jnp.maximum(g, 0.0), axis=1)


def as_single_objective(fitness, n: int) -> jax.Array:
    f = sanitize(fitness)
    if f.ndim == 2:
        if f.shape[1] != 1:
            raise ValueError(
                f"single-objective algorithm got fitness of shape {f.shape}; expected [{n}] or [{n}, 1]"
            )
        f = f[:, 0]
    return f


def lex_less(f_a, cv_a, f_b, cv_b):
    """Deb's rule for one objective: a strictly better than b (smaller violation first,
    then smaller fitness)."""
    return (cv_a < cv_b) | ((cv_a == cv_b) & (f_a < f_b))


def lex_argmin(f, cv):
    """Index of the best member by Deb's rule (first on ties)."""
    order = jnp.lexsort((jnp.arange(f.shape[0]), f, cv))
    return order[0]


def lex_order(*keys):
    """Stable ascending order by ``keys`` (first key primary); ties by index."""
    n = keys[0].shape[0]
    return jnp.lexsort((jnp.arange(n),) + tuple(reversed(keys)))


# ------------------------------------------------------------------ selection


def tournament(key, scores: tuple, candidates: jax.Array) -> jax.Array:
    """Winner of each row of ``candidates`` [N, k] (indices), ``scores`` a tuple of
    arrays compared lexicographically, lower better. Ties go to the earlier column.
    (``key`` is unused and kept for a uniform operator signature.)"""
    del key
    win = candidates[:, 0]
    for j in range(1, candidates.shape[1]):
        c = candidates[:, j]
        better = jnp.zeros(win.shape, bool)
        tie = jnp.ones(win.shape, bool)
        for s in scores:
            better = better | (tie & (s[c] < s[win]))
            tie = tie & (s[c] == s[win])
        win = jnp.where(better, c, win)
    return win


# ------------------------------------------------------------------ variation


def uniforms(key, *shapes):
    """Uniform [0, 1) arrays of the given shapes from ONE threefry call (on this CPU
    every separate ``jax.random`` call adds about a second of XLA compile time)."""
    sizes = [math.prod(s) for s in shapes]
    flat = jax.random.uniform(key, (sum(sizes),), jnp.float32)
    out, start = [], 0
    for s, n in zip(shapes, sizes):
        out.append(flat[start : start + n].reshape(s))
        start += n
    return out


def randint_from(u, low, high):
    """Integers uniform in [low, high) from uniforms ``u`` in [0, 1)."""
    return jnp.clip(low + jnp.floor(u * (high - low)).astype(jnp.int32), low, high - 1)


def normal_from(u):
    """Standard normals from uniforms by the inverse CDF."""
    return jax.scipy.special.ndtri(jnp.clip(u, 1e-7, 1.0 - 1e-7))


def uniform_population(key, n: int, d: int) -> jax.Array:
    return jax.random.uniform(key, (n, d), jnp.float32)


def gaussian_mutation(key, x, rate, sigma):
    """Each gene with probability ``rate`` gets ``N(0, sigma^2)`` added; clipped to [0, 1]."""
    u1, u2 = uniforms(key, x.shape, x.shape)
    hit = u1 < rate
    step = sigma * normal_from(u2)
    return jnp.clip(jnp.where(hit, x + step, x), 0.0, 1.0)


def single_point_crossover(key, a, b, rate):
    """Rows of ``a`` [N, D] take genes ``cut:`` from ``b`` with probability ``rate``;
    the cut is uniform in 1..D-1 (no-op for D = 1)."""
    n, d = a.shape
    u1, u2 = uniforms(key, (n, 1), (n, 1))
    do = u1 < rate
    cut = randint_from(u2, 1, max(d, 2))
    take_b = (jnp.arange(d)[None, :] >= cut) & do
    return jnp.where(take_b, b, a)


def sbx_shapes(n, d):
    """Shapes of the uniforms :func:`sbx` draws for ``n`` pairs of ``d`` variables."""
    return (n, 1), (n, d), (n, d), (n, d)


def sbx(key, a, b, prob, eta, prob_var=0.5, u=None):
    """Deb's bounded simulated binary crossover on [0, 1]; returns two children.

    Pairs cross with probability ``prob``, each variable with ``prob_var``; the two
    children are swapped per variable with probability 1/2 (as in Deb's code). (``u``:
    the uniforms of shapes :func:`sbx_shapes` may be given instead of drawing them.)"""
    n, d = a.shape
    up, uv, u, us = uniforms(key, *sbx_shapes(n, d)) if u is None else u
    do = (up < prob) & (uv < prob_var)
    y1, y2 = jnp.minimum(a, b), jnp.maximum(a, b)
    diff = y2 - y1
    do = do & (diff > 1e-14)
    safe = jnp.where(do, diff, 1.0)
    e1 = 1.0 / (eta + 1.0)

    def betaq(beta):  # one power of the selected base (fewer transcendentals to compile)
        alpha = 2.0 - jnp.power(beta, -(eta + 1.0))
        base = jnp.where(u <= 1.0 / alpha, u * alpha, 1.0 / jnp.maximum(2.0 - u * alpha, 1e-30))
        return jnp.power(base, e1)

    c1 = 0.5 * (y1 + y2 - betaq(1.0 + 2.0 * y1 / safe) * diff)
    c2 = 0.5 * (y1 + y2 + betaq(1.0 + 2.0 * (1.0 - y2) / safe) * diff)
    c1, c2 = jnp.clip(c1, 0.0, 1.0), jnp.clip(c2, 0.0, 1.0)
    swap = us < 0.5
    c1, c2 = jnp.where(swap, c2, c1), jnp.where(swap, c1, c2)
    return jnp.where(do, c1, a), jnp.where(do, c2, b)


def polynomial_mutation_shapes(shape):
    """Shapes of the uniforms :func:`polynomial_mutation` draws for ``x`` of ``shape``."""
    return tuple(shape), tuple(shape), tuple(shape[:-1]) + (1,)


def polynomial_mutation(key, x, prob, eta, prob_individual=1.0, u=None):
    """Deb's bounded polynomial mutation on [0, 1]: each row (child) is mutated with
    probability ``prob_individual`` and then each of its variables with probability
    ``prob`` (pymoo's ``PM(prob=prob_individual)`` with ``prob_var=prob``). The row draws
    come after the per-variable ones in the same stream, so ``prob_individual=1`` gives
    exactly the per-variable form.

    The step is Deb's ``dq = lo^(1/(eta+1)) - 1`` (u < 1/2) or ``1 - hi^(1/(eta+1))`` with
    ``lo = 2u + (1-2u)(1-x)^(eta+1)``, ``hi = 2(1-u) + (2u-1) x^(eta+1)``, evaluated as
    ``expm1(log(lo) / (eta+1))`` with ``log(lo) = log1p(lo - 1)``, ``lo - 1 = -(1-2u)(1 -
    (1-x)^(eta+1))`` from ``expm1``/``log1p`` while lo is near 1: in float32 the textbook
    form cannot step by less than about 1e-7 (it subtracts numbers near 1), which stalled
    ZDT6, whose optimum needs genes within about 1e-12 of a bound (hypervolume 94 % of
    pymoo's with the textbook form, 100 % with this one; tests/test_search_nsga2.py). (``u``: the uniforms of shapes
    :func:`polynomial_mutation_shapes` may be given instead of drawing them.)"""
    uh, u, ui = uniforms(key, *polynomial_mutation_shapes(x.shape)) if u is None else u
    hit = (uh < prob) & (ui < prob_individual)
    p = 1.0 / (eta + 1.0)

    # both branches as one: lo (u < 1/2) and hi are b = (1 - c) + c a with c = |1 - 2u|,
    # a = (1 - d)^(eta+1) and d the distance to the bound the step moves towards (x or
    # 1 - x); the step is expm1(log(b) / (eta+1)), log(b) from log1p(b - 1) with
    # b - 1 = -c (1 - a) = c expm1((eta+1) log1p(-d)) while b is near 1 and from b itself
    # (no cancellation: a sum of non-negative terms) otherwise
    down = u < 0.5
    d = jnp.where(down, x, 1.0 - x)
    c = jnp.abs(1.0 - 2.0 * u)
    t = (eta + 1.0) * jnp.log1p(-d)
    b_m1 = c * jnp.expm1(t)
    log_b = jnp.where(b_m1 > -0.5, jnp.log1p(b_m1), jnp.log((1.0 - c) + c * jnp.exp(t)))
    step = jnp.expm1(p * log_b)
    dq = jnp.where(down, step, -step)
    return jnp.where(hit, jnp.clip(x + dq, 0.0, 1.0), x)


def first_ask(state, offspring):
    """Generation 0 asks for the initial population itself (so it gets evaluated)."""
    return jnp.where(state.generation == 0, state.population, offspring)
