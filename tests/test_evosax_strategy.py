"""EvosaxStrategy: evosax strategies through fishjax.search.run -- bit-identical to
evosax's own ask/tell loop with the driver's keys, CMA-ES and SNES converge, checkpoint /
resume, replicates and run_scan are bit-identical, the bounds maps, the fitness told and
configuration checks."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax.search as fs
from fishjax.search.driver import FUSED_COMPILER_OPTIONS
from fishjax.search.evosax_strategy import _told_fitness, reflect

KEY = jax.random.PRNGKey(7)


def _leaves(tree):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(tree)]


def _host_sphere(x):
    """The sphere behind a pure_callback, like the simulator objectives."""
    cb = lambda v: np.sum(np.asarray(v, np.float64) ** 2, axis=-1).astype(np.float32)
    return jax.pure_callback(cb, jax.ShapeDtypeStruct(x.shape[:-1], jnp.float32), x, vmap_method="expand_dims")


HOST3 = fs.Problem("host-sphere3", 3, _host_sphere, lower=-2.0, upper=2.0)


def _evosax_loop(algo, problem, key, g_total, r):
    """evosax's own loop (its public init / ask / tell, each jitted by evosax) for
    replicate r, keys derived as the driver does: k_r = fold_in(key, r); init key
    fold_in(k_r, 0) split into (start, init); generation g's key fold_in(fold_in(k_r, 1), g)
    split into (ask, tell). The objective is compiled as the driver compiles a pure-JAX
    generation (same XLA options), so the two evaluate the same bits."""
    es, params = algo.strategy, algo.default_params()
    p, d = algo.population_size, algo.num_dims
    fitness = jax.jit(lambda g: problem.fitness(g)[0][:, 0], compiler_options=FUSED_COMPILER_OPTIONS)
    genome = (lambda x: reflect(x)) if algo.bounds == "reflect" else (lambda x: jnp.clip(x, 0.0, 1.0))
    k_r = jax.random.fold_in(key, r)
    k_start, k_init = jax.random.split(jax.random.fold_in(k_r, 0))
    k_run = jax.random.fold_in(k_r, 1)
    if algo.population_based:
        x = jax.random.uniform(k_start, (p, d), jnp.float32)
    else:
        st = es.init(k_init, jax.random.uniform(k_start, (d,), jnp.float32), params)
    genomes, best = [], []
    for g in range(g_total):
        k_ask, k_tell = jax.random.split(jax.random.fold_in(k_run, g))
        if not (algo.population_based and g == 0):
            x, st = es.ask(k_ask, st, params)
        gen = genome(x)
        told = x if algo.bounds == "reflect" else gen  # clip tells the repaired genomes
        f = fitness(gen)
        if algo.population_based and g == 0:
            st = es.init(k_tell, told, f, params)  # population-based: init from the evaluated population
        else:
            st, _ = es.tell(k_tell, told, f, st, params)
        genomes.append(np.asarray(gen))
        best.append(np.min(np.asarray(f)))
    return np.stack(genomes), np.float32(best), st


def _exact_case(name, bounds="clip"):
    return fs.EvosaxStrategy(name, 6, 3, bounds=bounds, std_init=1.0)


@pytest.mark.parametrize("name,problem,bounds", [("CMA_ES", fs.sphere(3), "clip"), ("SNES", HOST3, "reflect"),
                                                 ("DifferentialEvolution", fs.sphere(3), "clip")],
                         ids=["CMA_ES-sphere-clip", "SNES-callback-reflect", "DE-sphere-clip"])
def test_run_is_bit_identical_to_evosax_own_loop(name, problem, bounds):
    """Every evaluated genome, every generation's best and the final evosax state of both
    replicates, exactly (a pure-JAX objective and a pure_callback one; a
    distribution-based and a population-based strategy; both bounds maps). The std starts
    at 1.0 (evosax's default) so that samples leave the box and the maps are exercised."""
    algo = _exact_case(name, bounds)
    g = 10
    res = fs.run(algo, problem, KEY, g, 2, history="all", progress=False)
    for r in range(2):
        genomes, best, st = _evosax_loop(algo, problem, KEY, g, r)
        np.testing.assert_array_equal(res.history_genomes[:, r], genomes)
        np.testing.assert_array_equal(res.best[:, r, 0], best)
        mine = jax.tree_util.tree_map(lambda a, r=r: a[r], res.state.strategy_state)
        assert jax.tree_util.tree_structure(mine) == jax.tree_util.tree_structure(st)
        for a, b in zip(_leaves(mine), _leaves(st)):
            np.testing.assert_array_equal(a, b)
    assert not np.array_equal(res.best[:, 0], res.best[:, 1])  # replicates differ


@pytest.mark.parametrize("name,problem,g,factor", [("CMA_ES", fs.sphere(5), 40, 1e-3), ("SNES", fs.sphere(5), 40, 1e-2),
                                                  ("CMA_ES", fs.rosenbrock(4), 80, 0.1)],
                         ids=["CMA_ES-sphere", "SNES-sphere", "CMA_ES-rosenbrock"])
def test_cma_es_and_snes_minimise(name, problem, g, factor):
    """Three replicates each (P 10, default clip bounds): the best of the last generation
    is below ``factor`` times the best of generation 0 (samples around a random start;
    measured on 8 seeds the largest ratios were 1e-4 / 2e-3 on the sphere and 0.015 for CMA-ES
    on Rosenbrock), every genome stays in [0, 1], and the best-ever record is the minimum
    over the generations."""
    algo = fs.EvosaxStrategy(name, 10, problem.num_dims)
    res = fs.run(algo, problem, KEY, g, 3, history=[0, g - 1], progress=False)
    first, last = res.best[0, :, 0], res.best[-1, :, 0]
    assert np.all(last < factor * first), (first, last)
    assert np.all((res.history_genomes >= 0.0) & (res.history_genomes <= 1.0))
    np.testing.assert_array_equal(np.asarray(res.state.best_fitness), res.best[:, :, 0].min(axis=0))
    mean = np.asarray(algo.mean(res.state))
    assert mean.shape == (3, problem.num_dims) and np.all((mean >= 0) & (mean <= 1))


@pytest.mark.parametrize("algo,problem", [(fs.EvosaxStrategy("CMA_ES", 10, 5), fs.sphere(5)),
                                          (_exact_case("DifferentialEvolution"), fs.sphere(3))],
                         ids=["CMA_ES", "DE"])
def test_resume_from_checkpoint_is_bit_identical(tmp_path, algo, problem):
    """As tests/test_search_driver.py does for DE: 7 generations with checkpoints every 3,
    resumed to 12 = 12 uninterrupted (state, records, history); another key is refused.
    (A distribution-based and a population-based strategy; configurations of the tests
    above, so the driver's compile cache serves them.)"""
    r = 3 if algo.strategy_class.__name__ == "CMA_ES" else 2
    full = fs.run(algo, problem, KEY, 12, r, history="all", progress=False)
    path = str(tmp_path / "ck.npz")
    fs.run(algo, problem, KEY, 7, r, history="all", checkpoint_path=path, checkpoint_every=3, progress=False)
    resumed = fs.run(algo, problem, KEY, 12, r, history="all", checkpoint_path=path, checkpoint_every=3,
                     progress=False)
    for a, b in zip(_leaves(full.state), _leaves(resumed.state)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(full.best, resumed.best)
    np.testing.assert_array_equal(full.median, resumed.median)
    np.testing.assert_array_equal(full.history_genomes, resumed.history_genomes)
    with pytest.raises(fs.CheckpointError, match="belongs to another run"):
        fs.run(algo, problem, jax.random.PRNGKey(0), 12, r, checkpoint_path=path, progress=False)


def test_replicates_and_run_scan_are_bit_identical():
    """As for the project's algorithms: replicate 2 of a 3-replicate run = its key run
    alone, and run = run_scan (records, history, state)."""
    algo, problem = fs.EvosaxStrategy("CMA_ES", 10, 5), fs.sphere(5)
    three = fs.run(algo, problem, KEY, 12, 3, history="all", progress=False)
    one = fs.run(algo, problem, jax.random.fold_in(KEY, 2)[None], 12, 1, history="all", progress=False)
    np.testing.assert_array_equal(one.best[:, 0], three.best[:, 2])
    np.testing.assert_array_equal(one.history_genomes[:, 0], three.history_genomes[:, 2])
    for a, b in zip(_leaves(one.state), _leaves(three.state)):
        np.testing.assert_array_equal(a[0], b[2])
    scan = fs.run_scan(algo, problem, KEY, 12, 3, history_all=True)
    np.testing.assert_array_equal(scan.best, three.best)
    np.testing.assert_array_equal(scan.history_genomes, three.history_genomes)
    for a, b in zip(_leaves(scan.state), _leaves(three.state)):
        np.testing.assert_array_equal(a, b)


def test_bounds_maps_and_told_fitness():
    x = jnp.asarray([-0.3, 0.0, 0.2, 1.0, 1.2, 2.5, -1.5, 3.0], jnp.float32)
    np.testing.assert_allclose(np.asarray(jax.jit(reflect)(x)), [0.3, 0.0, 0.2, 1.0, 0.8, 0.5, 0.5, 1.0], atol=1e-6)
    inside = jnp.asarray([1e-9, 0.3, 1 - 1e-7], jnp.float32)
    np.testing.assert_array_equal(np.asarray(jax.jit(reflect)(inside)), np.asarray(inside))  # exactly itself
    clip = _exact_case("CMA_ES")
    to_genomes = jax.jit(clip.to_genomes)
    np.testing.assert_array_equal(np.asarray(to_genomes(x)), np.clip(np.asarray(x), 0, 1))
    np.testing.assert_array_equal(np.asarray(to_genomes(jnp.asarray([jnp.nan, jnp.inf, -jnp.inf]))), [0.5] * 3)
    # Deb's rule as one number: feasible by fitness, then infeasible by violation, inf last
    told_fitness = jax.jit(_told_fitness)
    f = jnp.asarray([3.0, 1.0, 0.5, 2.0, jnp.inf], jnp.float32)
    cv = jnp.asarray([0.0, 0.0, 2.0, 0.5, 0.0], jnp.float32)
    told = np.asarray(told_fitness(f, cv))
    np.testing.assert_array_equal(np.argsort(told, kind="stable"), [1, 0, 3, 2, 4])
    assert np.all(np.isfinite(told))
    np.testing.assert_array_equal(np.asarray(told_fitness(f.at[4].set(0.0), jnp.zeros(5))),
                                  np.asarray(f.at[4].set(0.0)))  # unconstrained and finite: as is


def test_constrained_problem_runs_feasible():
    """BNH's objective 1 with its two constraints (single objective): the final best is
    feasible."""
    bnh = fs.bnh()
    prob = fs.Problem("bnh-f1", 2, lambda x: (lambda f, g: (f[:, 0], g))(*bnh.fn(x)), num_constraints=2,
                      lower=(0.0, 0.0), upper=(5.0, 3.0))
    res = fs.run(fs.EvosaxStrategy("CMA_ES", 8, 2), prob, KEY, 30, 2, progress=False)
    assert np.all(np.asarray(res.state.best_cv) == 0.0)
    assert np.all(res.feasible_fraction[-1] > 0.5)


def test_configuration():
    a, b = fs.EvosaxStrategy("CMA_ES", 8, 3), fs.EvosaxStrategy("CMA_ES", 8, 3)
    assert a == b and hash(a) == hash(b) and a != fs.EvosaxStrategy("CMA_ES", 8, 3, std_init=0.1)
    import evosax.algorithms as ea
    from evosax.core.fitness_shaping import centered_rank_fitness_shaping_fn

    c = fs.EvosaxStrategy(ea.SNES, 8, 3, fitness_shaping_fn=centered_rank_fitness_shaping_fn)
    assert "0x" not in repr(c) and "centered_rank_fitness_shaping_fn" in repr(c)  # no address in the fingerprint
    assert float(a.default_params().std_init) == pytest.approx(0.3)
    assert float(fs.EvosaxStrategy("CMA_ES", 8, 3, std_init=None).default_params().std_init) == 1.0
    with pytest.raises(ValueError, match="unknown evosax strategy"):
        fs.EvosaxStrategy("NoSuchES", 8, 3)
    with pytest.raises(ValueError, match="Open_ES"):
        fs.EvosaxStrategy("Open_ES", 7, 3)  # evosax asserts an even population
    with pytest.raises(ValueError, match="bounds"):
        fs.EvosaxStrategy("CMA_ES", 8, 3, bounds="wrap")
    with pytest.raises(ValueError, match="mean_init"):
        fs.EvosaxStrategy("CMA_ES", 8, 3, mean_init=(0.5, 2.0, 0.5))
    with pytest.raises(AttributeError):
        a.population_size = 4
    # params through the driver (run-time values: the compiled step of the test above serves)
    algo = _exact_case("CMA_ES")
    res = fs.run(algo, fs.sphere(3), KEY, 2, 2, params=algo.default_params(std_init=0.01), history="all",
                 progress=False)
    spread = res.history_genomes[0] - res.history_genomes[0].mean(axis=1, keepdims=True)
    assert np.all(np.abs(spread) < 0.01 * 12)  # generation 0 drawn with std 0.01, not the default 1.0
    np.testing.assert_array_equal(np.asarray(fs.EvosaxStrategy("CMA_ES", 8, 3, mean_init="center").start(KEY)), [0.5] * 3)
    np.testing.assert_array_equal(np.asarray(fs.EvosaxStrategy("CMA_ES", 8, 3, mean_init=(0.1, 0.2, 0.3)).start(KEY)),
                                  np.float32([0.1, 0.2, 0.3]))
