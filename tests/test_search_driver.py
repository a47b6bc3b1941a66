"""Driver: replicates, determinism, checkpoint/resume, history; hypervolume; bad input."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax.search as fs

KEY = jax.random.PRNGKey(42)
DE5 = fs.DE(10, 5)
SPHERE5 = fs.sphere(5)


def _leaves(state):
    return [np.asarray(x) for x in jax.tree_util.tree_leaves(state)]


def _same(a, b):
    for x, y in zip(_leaves(a), _leaves(b)):
        np.testing.assert_array_equal(x, y)


def test_vmapped_replicates_equal_separate_runs_and_same_key_same_run():
    keys = jax.random.split(KEY, 3)
    batch = fs.run(DE5, SPHERE5, keys, 15, 3, progress=False)
    again = fs.run(DE5, SPHERE5, keys, 15, 3, progress=False)
    _same(batch.state, again.state)
    for r in range(3):
        one = fs.run(DE5, SPHERE5, keys[r : r + 1], 15, 1, progress=False)
        np.testing.assert_array_equal(one.best[:, 0], batch.best[:, r])
        _same(one.state, jax.tree_util.tree_map(lambda x: x[r : r + 1], batch.state))
    other = fs.run(DE5, SPHERE5, jax.random.split(jax.random.PRNGKey(1), 3), 15, 3, progress=False)
    assert not np.array_equal(other.best, batch.best)


def test_scan_path_matches_python_loop():
    a = fs.run(DE5, SPHERE5, KEY, 15, 2, progress=False)
    b = fs.run_scan(DE5, SPHERE5, KEY, 15, 2)
    np.testing.assert_allclose(a.best, b.best, rtol=1e-5)


@pytest.mark.parametrize("algo,problem", [(fs.NSGA2(12, 2), fs.bnh()), (DE5, SPHERE5)])
def test_resume_from_checkpoint_is_bit_identical(tmp_path, algo, problem):
    hv = [140.0, 50.0] if problem.num_objectives == 2 else None
    full = fs.run(algo, problem, KEY, 12, 2, hv_ref=hv, history="all", progress=False)
    path = str(tmp_path / "ck.npz")
    fs.run(algo, problem, KEY, 7, 2, hv_ref=hv, history="all", checkpoint_path=path, checkpoint_every=3, progress=False)
    resumed = fs.run(algo, problem, KEY, 12, 2, hv_ref=hv, history="all", checkpoint_path=path, checkpoint_every=3,
                     progress=False)
    _same(full.state, resumed.state)
    np.testing.assert_array_equal(full.best, resumed.best)
    np.testing.assert_array_equal(full.history_genomes, resumed.history_genomes)
    if hv:
        np.testing.assert_array_equal(full.hypervolume, resumed.hypervolume)
    with pytest.raises(ValueError, match="different run"):
        fs.run(algo, problem, jax.random.PRNGKey(0), 12, 2, hv_ref=hv, checkpoint_path=path, progress=False)


def test_history_records_every_evaluated_individual():
    res = fs.run(DE5, SPHERE5, KEY, 6, 2, history=[0, 5], progress=False)
    assert res.history_genomes.shape == (2, 2, 10, 5)
    x = jnp.asarray(res.history_genomes[1, 0])
    np.testing.assert_allclose(res.history_objectives[1, 0], SPHERE5.evaluate(x)[0], rtol=1e-6)


@pytest.mark.parametrize("seed", range(3))
def test_hypervolume_2d_matches_moocore(seed):
    import moocore

    pts = np.random.default_rng(seed).random((60, 2)).astype(np.float32) * 1.3
    pts[:10] = pts[10:20]  # duplicates
    ref = np.array([1.1, 1.1])
    np.testing.assert_allclose(float(fs.hypervolume_2d(pts, ref)), moocore.hypervolume(pts, ref=ref), rtol=1e-5)
    p3 = np.random.default_rng(seed).random((30, 3))
    np.testing.assert_allclose(fs.hypervolume(p3, [1.1] * 3), moocore.hypervolume(p3, ref=[1.1] * 3))


def test_maximize_and_nan_are_worst():
    prob = fs.Problem("nanmax", 2, lambda x: jnp.where(x[:, 0] > 0.5, jnp.nan, x[:, 0] + x[:, 1]), maximize=True)
    res = fs.run_scan(fs.GA(20, 2), prob, KEY, 30, 2)
    assert np.all(np.isfinite(res.best))
    assert np.all(res.best[-1, :, 0] > 1.3)  # about 0.5 + 1 reached without ever taking NaN
    s = fs.NSGA2(4, 1, 2).init(KEY)
    s = fs.NSGA2(4, 1, 2).tell(s, jnp.zeros((4, 1)), jnp.array([[0.0, 1.0], [np.nan, 0.0], [1.0, 0.0], [2, 2]]))
    assert np.asarray(s.rank).tolist() == [0, 1, 0, 1]


@pytest.mark.parametrize(
    "make,match",
    [
        (lambda: fs.DE(4, 3), r"population_size must be an integer in \[5, inf\]"),
        (lambda: fs.NSGA2(11, 3), "population_size must be even"),
        (lambda: fs.NSGA2(2, 3), r"population_size must be an integer in \[4"),
        (lambda: fs.GA(10, 0), r"num_dims must be an integer in \[1"),
        (lambda: fs.HillClimber(1, 0), "num_dims"),
        (lambda: fs.GA(10, 2, tournament_size=9, radius=2), r"tournament_size must be an integer in \[1, 5\]"),
        (lambda: fs.DE(10, 2, bound_handling="wrap"), "bound_handling"),
        (lambda: fs.DE(10, 2).default_params(crossover_rate=1.5), r"crossover_rate must be a number in \[0.0, 1.0\]"),
        (lambda: fs.NSGA2(10, 2).default_params(mutation_prob=float("nan")), "mutation_prob"),
        (lambda: fs.Problem("p", 0, lambda x: x), "num_dims"),
        (lambda: fs.run(fs.DE(10, 3), fs.sphere(4), KEY, 5, progress=False), "num_dims"),
        (lambda: fs.run(fs.DE(10, 30), fs.zdt1(), KEY, 5, progress=False), "num_objectives"),
        (lambda: fs.run(DE5, SPHERE5, KEY, 0, progress=False), "num_generations"),
    ],
)
def test_bad_configuration_raises_clear_value_error(make, match):
    with pytest.raises(ValueError, match=match):
        make()
