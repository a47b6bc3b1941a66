"""NSGA-II: sort and crowding vs brute force; ZDT1/ZDT2 vs pymoo; constrained BNH."""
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


def _pymoo_median_hv(name, seeds=(0, 1, 2)):
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize
    from pymoo.problems import get_problem

    hv = [
        fs.hypervolume(minimize(get_problem(name), NSGA2(pop_size=100), ("n_gen", 250), seed=s).F, [1.1, 1.1])
        for s in seeds
    ]
    return float(np.median(hv))


@pytest.mark.parametrize("name", ["zdt1", "zdt2"])
def test_nsga2_zdt_matches_pymoo(name):
    problem = getattr(fs, name)(30)
    algo = fs.NSGA2(100, 30)
    # pymoo's defaults (SBX eta 15 p 0.9, PM eta 20 p 1/n) so that the machinery is compared
    params = algo.default_params(crossover_prob=0.9, mutation_prob=1 / 30, eta_c=15, eta_m=20)
    res = fs.run_scan(algo, problem, jax.random.PRNGKey(0), 250, 3, params=params, hv_ref=[1.1, 1.1])
    ours = float(np.median(res.hypervolume[-1]))
    ref = _pymoo_median_hv(name)
    print(f"{name}: ours {ours:.4f} pymoo {ref:.4f} ratio {ours / ref:.4f}")
    assert ours >= 0.99 * ref


def test_nsga2_constrained_bnh_front():
    from pymoo.problems import get_problem

    front = get_problem("bnh").pareto_front()
    algo = fs.NSGA2(100, 2)
    res = fs.run_scan(algo, fs.bnh(), jax.random.PRNGKey(3), 100, 2, params=algo.chapter5_params(), hv_ref=[140.0, 50.0])
    scale = front.max(0) - front.min(0)
    hv_front = fs.hypervolume(front, [140.0, 50.0])
    for r in range(2):
        st = jax.tree_util.tree_map(lambda x: x[r], res.state)
        assert np.all(np.asarray(st.cv) <= 0)  # whole final population feasible
        f = np.asarray(st.fitness)[np.asarray(st.rank) == 0]
        # generational distance to the analytic front, normalised by its extent
        gd = np.mean(np.min(np.linalg.norm((f[:, None] - front[None]) / scale, axis=-1), axis=1))
        assert gd < 0.01, gd
        assert res.hypervolume[-1, r] >= 0.98 * hv_front
