"""DE/best/2/bin: index sampling, difference from evosax, quality vs scipy."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax.search as fs


@pytest.mark.parametrize("p", [5, 6, 37])
def test_indices_distinct_and_not_self(p):
    r = np.asarray(jax.vmap(lambda k: fs.sample_distinct(k, p, 4))(jax.random.split(jax.random.PRNGKey(p), 500)))
    i = np.arange(p)[None, :, None]
    assert np.all(r != i) and np.all((r >= 0) & (r < p))
    srt = np.sort(r, axis=-1)
    assert np.all(srt[..., 1:] != srt[..., :-1])
    # uniform over the other members
    counts = np.stack([(r[:, :, 0] == j).mean() for j in range(p)])
    np.testing.assert_allclose(counts, 1.0 / p, atol=0.02)


def _diff_coefficients(mutants, best, pop, F):
    """Population = identity rows, so (v - best) / F gives each member's coefficient."""
    return np.rint((mutants - best) / F).astype(int)


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_differs_from_evosax_indices_and_bounds():
    from evosax.algorithms import DifferentialEvolution

    p, F = 6, 0.8
    pop = jnp.eye(p, dtype=jnp.float32) * 0.5 + 0.25
    fit = jnp.arange(p, dtype=jnp.float32)  # member 0 is best
    ev = DifferentialEvolution(population_size=p, solution=jnp.zeros(p), num_diff=2)
    prm = ev.default_params.replace(crossover_rate=1.0, differential_weight=F)
    keys = jax.random.split(jax.random.PRNGKey(0), 200)
    st = ev.init(keys[0], pop, fit, prm)
    ys = np.asarray(jax.vmap(lambda k: ev.ask(k, st, prm)[0])(keys))
    coef = np.rint((ys - np.asarray(pop[0])) / (F * 0.5)).astype(int)  # [K, P, D]
    # distinct r1..r4 give exactly two +1 and two -1 coefficients; evosax often does not
    ok = (np.sum(coef == 1, -1) == 2) & (np.sum(coef == -1, -1) == 2) & (np.abs(coef).max(-1) == 1)
    assert ok.mean() < 0.9
    assert ((ys < 0) | (ys > 1)).any()  # evosax leaves values outside the box

    # ours: same configuration, draws all distinct and the trial stays inside [0, 1]
    de = fs.DE(p, p)
    s = de.init(keys[0], de.default_params(F, 1.0))
    s = de.tell(s, pop, fit)
    x = np.asarray(jax.vmap(lambda k: de.ask(k, s)[0])(keys))
    assert np.all((x >= 0) & (x <= 1))
    r = np.asarray(jax.vmap(lambda k: fs.sample_distinct(k, p, 4))(keys))
    v = np.asarray(pop[0]) + F * (pop[r[..., 0]] - pop[r[..., 1]] + pop[r[..., 2]] - pop[r[..., 3]])
    c = np.rint((v - np.asarray(pop[0])) / (F * 0.5)).astype(int)
    assert np.all((np.sum(c == 1, -1) == 2) & (np.sum(c == -1, -1) == 2))


def _scipy_best(fn, bound, seeds, maxiter):
    from scipy.optimize import differential_evolution

    return [
        differential_evolution(
            fn, [(-bound, bound)] * 10, strategy="best2bin", popsize=5, maxiter=maxiter, tol=0, atol=0,
            mutation=0.8, recombination=0.7, polish=False, seed=s, init="random",
        ).fun
        for s in seeds
    ]


PROBLEMS = {
    "sphere": (lambda x: float(np.sum(x**2)), 5.12),
    "rosenbrock": (lambda x: float(np.sum(100 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2)), 2.048),
}


@pytest.mark.parametrize("name", ["sphere", "rosenbrock"])
def test_de_vs_scipy_best2bin(name):
    """Same budget (pop 50 x 200 generations = 10,000 evaluations); 25 seeds of ours (one
    vmapped call), 9 of scipy."""
    from scipy.stats import mannwhitneyu

    fn, bound = PROBLEMS[name]
    problem = fs.sphere(10, bound) if name == "sphere" else fs.rosenbrock(10, -bound, bound)
    res = fs.run_scan(fs.DE(50, 10), problem, jax.random.PRNGKey(11), 200, 25)
    ours = res.best[-1, :, 0]
    ref = np.asarray(_scipy_best(fn, bound, range(9), 199))
    print(f"{name}: ours median {np.median(ours):.4g}, scipy median {np.median(ref):.4g}")
    # 'at least as well': no significant evidence that ours is worse, and a median no worse
    # than scipy's beyond seed noise (the two are the same algorithm in distribution)
    assert mannwhitneyu(ours, ref, alternative="greater").pvalue > 0.05
    assert np.median(ours) <= 1.25 * np.median(ref)
