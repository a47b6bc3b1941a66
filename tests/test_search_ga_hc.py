"""GA (trivial geography) and hill climber."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax.search as fs

KEY = jax.random.PRNGKey(5)
# smooth 1-D landscape with its maximum at x* = 0.3 * 5 = 1.5 (think "stiffness in GPa")
PEAK = fs.Problem("peak1d", 1, lambda x: jnp.exp(-((x[:, 0] - 1.5) ** 2)), lower=0.0, upper=5.0, maximize=True)


@pytest.mark.parametrize("make", [lambda: fs.GA(30, 1), lambda: fs.HillClimber(1, 1)])
def test_finds_optimum_of_smooth_1d_problem(make):
    algo = make()
    res = fs.run_scan(algo, PEAK, KEY, 100, 8)
    x = np.asarray(PEAK.decode(res.state.best_genome))[:, 0]
    np.testing.assert_allclose(x, 1.5, atol=0.05)
    best = res.best[:, :, 0]
    assert np.all(best[-1] >= best[0])  # maximised: improves


def test_improves_rastrigin_like_landscape_and_elitism_keeps_best():
    prob = fs.Problem(
        "rastrigin", 5, lambda x: jnp.sum(x**2 - 3 * jnp.cos(2 * jnp.pi * x) + 3, axis=1), lower=-5.12, upper=5.12
    )
    res = fs.run_scan(fs.GA(60, 5), prob, KEY, 60, 4, history_all=True)
    best = res.best[:, :, 0]
    assert np.all(np.diff(best, axis=0) <= 0)  # elitism: population best never gets worse
    assert np.all(best[-1] < 0.3 * best[0])
    # the elite is really carried over: each generation's evaluated batch contains the
    # previous generation's best genome
    g = res.history_genomes  # [G, R, P, D]
    f = res.history_objectives[..., 0]
    for t in range(1, 60):
        prev = g[t - 1, np.arange(4), np.argmin(f[t - 1], axis=1)]
        assert np.all(np.any(np.all(g[t] == prev[:, None, :], axis=-1), axis=1))


def test_hill_climber_keeps_the_better():
    hc = fs.HillClimber(16, 3)
    s = hc.init(KEY)
    x0, s = hc.ask(KEY, s)
    s = hc.tell(s, x0, jnp.sum(x0, 1))
    x1, _ = hc.ask(jax.random.PRNGKey(9), s)
    s1 = hc.tell(s, x1, jnp.sum(x1, 1))
    better = np.asarray(jnp.sum(x1, 1) <= jnp.sum(x0, 1))
    np.testing.assert_array_equal(np.asarray(s1.population), np.where(better[:, None], x1, x0))
    assert np.all(np.asarray(s1.fitness) <= np.asarray(s.fitness))


def test_ga_parents_come_from_the_neighbourhood():
    ga = fs.GA(40, 4, radius=2, num_elites=0)
    s = ga.init(KEY, ga.default_params(crossover_rate=0.0, mutation_rate=0.0))
    pop = jnp.repeat(jnp.linspace(0, 1, 40)[:, None], 4, axis=1)
    s = ga.tell(s, pop, jnp.arange(40.0))
    kids, _ = ga.ask(KEY, s)
    src = np.rint(np.asarray(kids[:, 0]) * 39).astype(int)  # which member was copied
    dist = np.minimum((src - np.arange(40)) % 40, (np.arange(40) - src) % 40)
    assert np.all(dist <= 2)
    assert np.any(dist > 0)
