"""NSGA-II: sort and crowding vs brute force; defaults and hypervolume vs pymoo on ZDT1-4, ZDT6,
BNH and SRN; polynomial mutation in float32; constrained BNH front."""
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax.search as fs


def brute_cdom(fa, ca, fb, cb):
    if ca <= 0 and cb > 0:
        return True
    if ca > 0 and cb > 0:
        return ca < cb
    if ca > 0:
        return False
    return all(x <= y for x, y in zip(fa, fb)) and any(x < y for x, y in zip(fa, fb))


def brute_rank(f, cv):
    n = len(f)
    rank = [-1] * n
    left, k = set(range(n)), 0
    while left:
        front = [i for i in left if not any(brute_cdom(f[j], cv[j], f[i], cv[i]) for j in left if j != i)]
        for i in front:
            rank[i] = k
        left -= set(front)
        k += 1
    return np.array(rank)


def brute_crowding(f, rank):
    n, m = f.shape
    d = np.zeros(n)
    for r in set(rank.tolist()):
        idx = [i for i in range(n) if rank[i] == r]
        for j in range(m):
            s = sorted(idx, key=lambda i: (f[i, j], i))
            span = f[s[-1], j] - f[s[0], j]
            d[s[0]] = d[s[-1]] = np.inf
            for a in range(1, len(s) - 1):
                if span > 0:
                    d[s[a]] += (f[s[a + 1], j] - f[s[a - 1], j]) / span
    return d


@pytest.mark.parametrize("seed", range(6))
def test_sort_and_crowding_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    n, m = 40, [2, 3][seed % 2]
    f = rng.integers(0, 6, (n, m)).astype(np.float32)  # many ties
    f[n // 2 :] = f[: n // 2][rng.integers(0, n // 2, n - n // 2)]  # duplicates
    cv = np.where(rng.random(n) < 0.3, rng.integers(1, 4, n), 0).astype(np.float32)
    if seed == 0:
        cv[:] = 0
    rank = np.asarray(fs.nondominated_rank(jnp.asarray(f), jnp.asarray(cv)))
    np.testing.assert_array_equal(rank, brute_rank(f, cv))
    crowd = np.asarray(fs.crowding_distance(jnp.asarray(f), jnp.asarray(rank)))
    np.testing.assert_allclose(crowd, brute_crowding(f, rank), rtol=1e-6)


def test_partial_ranking_stops_early_but_ranks_enough():
    f = jnp.asarray(np.random.default_rng(0).random((60, 2)), jnp.float32)
    full = np.asarray(fs.nondominated_rank(f))
    part = np.asarray(fs.nondominated_rank(f, None, 10))
    done = part < 60
    assert done.sum() >= 10
    np.testing.assert_array_equal(part[done], full[done])
    assert np.all(full[~done] > part[done].max())


def test_absent_rows_take_no_part_in_ranking():
    f = jnp.asarray(np.random.default_rng(1).random((30, 2)), jnp.float32)
    cv = jnp.where(jnp.arange(30) % 7 == 0, 1.0, 0.0)
    present = jnp.arange(30) >= 10
    rank = np.asarray(fs.nondominated_rank(f, cv, None, present))
    assert np.all(rank[:10] == 30)
    np.testing.assert_array_equal(rank[10:], np.asarray(fs.nondominated_rank(f[10:], cv[10:])))


def test_default_and_pymoo_params():
    """Defaults: mutation min(0.5, 1/n) per variable for every child (Deb 2002; pymoo's PM
    per-variable default); pymoo_params: pymoo 0.6.2's NSGA2 operators (read from its source
    in the venv: SBX(eta=15, prob=0.9, prob_var=0.5), PM(eta=20, prob=0.9) with per-variable
    min(0.5, 1/n)); chapter4_params keeps the old 0.33 default."""
    from pymoo.algorithms.moo.nsga2 import NSGA2 as PymooNSGA2
    from pymoo.problems import get_problem

    for n, expect in [(1, 0.5), (2, 0.5), (6, 1 / 6), (30, 1 / 30)]:
        prm = fs.NSGA2(10, n).default_params()
        assert prm.mutation_prob == pytest.approx(expect)
        assert (prm.crossover_prob, prm.eta_c, prm.eta_m, prm.sbx_prob_var, prm.mutation_prob_individual) == (
            0.9, 10.0, 10.0, 0.5, 1.0)
    algo = fs.NSGA2(10, 30)
    assert float(algo.init(jax.random.PRNGKey(0)).params.mutation_prob) == pytest.approx(1 / 30)
    assert float(algo.init(jax.random.PRNGKey(0), fs.NSGA2Params()).params.mutation_prob) == pytest.approx(1 / 30)
    pm = algo.pymoo_params()
    ref = PymooNSGA2()
    problem = get_problem("zdt1")
    assert pm.eta_c == ref.mating.crossover.eta.value and pm.crossover_prob == ref.mating.crossover.prob.value
    assert pm.sbx_prob_var == ref.mating.crossover.prob_var.value
    assert pm.eta_m == ref.mating.mutation.eta.value
    assert pm.mutation_prob_individual == ref.mating.mutation.prob.value
    assert pm.mutation_prob == pytest.approx(ref.mating.mutation.get_prob_var(problem))
    assert algo.chapter4_params().mutation_prob == pytest.approx(0.33)


def test_per_individual_mutation_rate():
    """prob_individual=0.9: 90 % of the children are mutated at all (pymoo's PM(prob=0.9));
    1.0 gives exactly the per-variable form (same stream)."""
    x = jax.random.uniform(jax.random.PRNGKey(2), (20000, 4))
    key = jax.random.PRNGKey(3)
    y = fs.operators.polynomial_mutation(key, x, 1.0, 20.0, 0.9)
    assert np.mean(np.any(np.asarray(y) != np.asarray(x), axis=1)) == pytest.approx(0.9, abs=0.01)
    np.testing.assert_array_equal(fs.operators.polynomial_mutation(key, x, 0.3, 20.0, 1.0),
                                  fs.operators.polynomial_mutation(key, x, 0.3, 20.0))


@pytest.mark.parametrize("eta", [10.0, 20.0])
def test_polynomial_mutation_float32_accuracy(eta):
    """Deb's bounded polynomial mutation, float64 reference on the same uniforms: within
    float32 rounding everywhere, and steps towards the lower bound accurate to a small
    fraction of x even for x ~ 1e-14 (the textbook float32 form cannot step by less than
    about 1e-7 there: it stalled ZDT6, see test_nsga2_matches_pymoo_hypervolume)."""
    ops = fs.operators
    key = jax.random.PRNGKey(7)
    x = np.array(jax.random.uniform(jax.random.PRNGKey(1), (4000, 6)), np.float32)
    x[:, 0] = np.logspace(-14, -1, 4000)
    x[:, 1] = 1 - np.logspace(-7, -1, 4000).astype(np.float32)
    x[:10, 2], x[10:20, 2] = 0.0, 1.0
    y = np.asarray(ops.polynomial_mutation(key, jnp.asarray(x), 1.0, eta), np.float64)
    u = np.asarray(ops.uniforms(key, *ops.polynomial_mutation_shapes(x.shape))[1], np.float64)
    xd, p = x.astype(np.float64), 1.0 / (eta + 1.0)
    lo = 2 * u + (1 - 2 * u) * (1 - xd) ** (eta + 1)
    hi = 2 * (1 - u) + 2 * (u - 0.5) * xd ** (eta + 1)
    ref = np.clip(xd + np.where(u < 0.5, lo**p - 1, 1 - hi**p), 0, 1)
    assert np.all((y >= 0) & (y <= 1))
    assert np.max(np.abs(y - ref)) <= 2e-7
    small = (xd > 0) & (xd < 1e-6) & (u < 0.5)
    assert small.sum() > 1000
    err = np.abs(y - ref)[small]
    assert np.all(err <= 1e-2 * xd[small])  # worst measured: 0.6 % of x at x ~ 1e-14
    assert np.median(err / np.abs(ref - xd)[small]) < 1e-5  # typical step: float32 rounding


#: name: (variables, hypervolume reference point, generations); pop 100, pymoo's analytic
#: problems only (TNK, OSY, ... download their fronts and fail offline)
PYMOO_CASES = {
    "zdt1": (30, (1.1, 1.1), 250), "zdt2": (30, (1.1, 1.1), 250), "zdt3": (30, (1.1, 1.1), 250),
    "zdt4": (10, (1.1, 1.1), 250), "zdt6": (10, (1.1, 1.1), 250),
    "bnh": (2, (140.0, 55.0), 100), "srn": (2, (230.0, 0.0), 100),
}
SEEDS = 3
#: ours (median of 3 seeds) >= 98 % of pymoo's median. Measured (5 seeds, 250 gens): defaults
#: 0.9966 (ZDT4) to 1.0014 (ZDT6); the old default 0.33 per variable: ZDT1 0.963, ZDT2 0.877,
#: ZDT3 0.959, ZDT4 0.0 (never inside the reference point), ZDT6 0.975, BNH / SRN 0.999.
HV_RATIO = 0.98


@functools.lru_cache(maxsize=None)
def _pymoo_median_hv(name):
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem

    _, ref, gens = PYMOO_CASES[name]
    hv = [fs.hypervolume(minimize(get_problem(name), NSGA2(pop_size=100), ("n_gen", gens), seed=s).F, ref)
          for s in range(SEEDS)]
    return float(np.median(hv))


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
@pytest.mark.parametrize("name", list(PYMOO_CASES))
def test_nsga2_matches_pymoo_hypervolume(name):
    """Final hypervolume, same problem and budget as pymoo's NSGA2 (its defaults), 3 seeds
    each: our defaults and our pymoo-form parameters reach >= 98 % of pymoo's median. On
    the 30-variable ZDT1 and ZDT3 the old default (mutation 0.33 per variable) must fail
    the same bound, so the test tells the two apart."""
    n, ref, gens = PYMOO_CASES[name]
    problem, algo = getattr(fs, name)(), fs.NSGA2(100, n)
    assert problem.num_dims == n
    pymoo = _pymoo_median_hv(name)
    settings = {"default": algo.default_params(), "pymoo_form": algo.pymoo_params()}
    if name in ("zdt1", "zdt3"):
        settings["old_0.33"] = algo.chapter4_params()
    ratio = {}
    for label, params in settings.items():
        res = fs.run_scan(algo, problem, jax.random.PRNGKey(0), gens, SEEDS, params=params, hv_ref=list(ref))
        ratio[label] = float(np.median(res.hypervolume[-1])) / pymoo
    print(f"{name}: pymoo median {pymoo:.4f}; ours / pymoo {ratio}")
    assert ratio["default"] >= HV_RATIO
    assert ratio["pymoo_form"] >= HV_RATIO
    if "old_0.33" in ratio:
        assert ratio["old_0.33"] < HV_RATIO


def test_problems_match_pymoo_definitions():
    from pymoo.problems import get_problem

    rng = np.random.default_rng(0)
    for name in PYMOO_CASES:
        ours, ref = getattr(fs, name)(), get_problem(name)
        np.testing.assert_allclose(np.asarray(ours.decode(np.zeros((1, ours.num_dims))))[0], ref.xl)
        np.testing.assert_allclose(np.asarray(ours.decode(np.ones((1, ours.num_dims))))[0], ref.xu)
        g = rng.random((64, ours.num_dims)).astype(np.float32)
        x = np.asarray(ours.decode(g), np.float64)
        f, c = ours.evaluate(g)
        if ours.num_constraints:
            F, G = ref.evaluate(x, return_values_of=["F", "G"])
            np.testing.assert_allclose(np.asarray(c), G, rtol=1e-5, atol=1e-4 * np.abs(G).max())
        else:
            F = ref.evaluate(x, return_values_of=["F"])
        np.testing.assert_allclose(np.asarray(f), F, rtol=1e-5, atol=1e-5 * np.abs(F).max())


def test_nsga2_constrained_bnh_front():
    from pymoo.problems import get_problem

    front = get_problem("bnh").pareto_front()
    algo = fs.NSGA2(100, 2)
    res = fs.run_scan(algo, fs.bnh(), jax.random.PRNGKey(3), 100, 2, params=algo.chapter5_params(), hv_ref=[140.0, 50.0])
    scale = front.max(0) - front.min(0)
    hv_front = fs.hypervolume(front, [140.0, 50.0])
    for r in range(2):
        st = jax.tree_util.tree_map(lambda x, r=r: x[r], res.state)
        assert np.all(np.asarray(st.cv) <= 0)  # whole final population feasible
        f = np.asarray(st.fitness)[np.asarray(st.rank) == 0]
        # generational distance to the analytic front, normalised by its extent
        gd = np.mean(np.min(np.linalg.norm((f[:, None] - front[None]) / scale, axis=-1), axis=1))
        assert gd < 0.01, gd
        assert res.hypervolume[-1, r] >= 0.98 * hv_front
