"""Driver: bit-identical replicates and run/run_scan, compile cache, checkpoint/resume and corrupt
checkpoints, history; hypervolume; bad input."""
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


def _same_result(a, b):
    """Exact equality of everything two runs record."""
    for name in ("best", "median", "feasible_fraction", "hypervolume", "history_genomes", "history_objectives",
                 "history_constraints"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)
    _same(a.state, b.state)


def _replicate(res, r):
    """Replicate r of a run as a one-replicate run's records."""
    pick = lambda x: None if x is None else x[:, r : r + 1]
    return fs.RunResult(best=pick(res.best), median=pick(res.median), feasible_fraction=pick(res.feasible_fraction),
                        hypervolume=pick(res.hypervolume), history_generations=res.history_generations,
                        history_genomes=pick(res.history_genomes), history_objectives=pick(res.history_objectives),
                        history_constraints=pick(res.history_constraints),
                        state=jax.tree_util.tree_map(lambda x: x[r : r + 1], res.state), num_generations=res.num_generations)


def _host_sphere(x):
    """A pure_callback objective like the simulator problems (batched over replicates)."""
    def cb(v):
        v = np.asarray(v, np.float64)
        return np.sum(v**2 - np.cos(3 * v), axis=-1).astype(np.float32)

    return jax.pure_callback(cb, jax.ShapeDtypeStruct(x.shape[:-1], jnp.float32), x, vmap_method="expand_dims")


HOST5 = fs.Problem("host-sphere", 5, _host_sphere, lower=-2.0, upper=2.0)
# ZDT1 with 30 variables: with vmapped replicates a 1-replicate run differed from replicate 0
# of a 7-replicate one from generation 0; DE on sphere-10 differed between run and run_scan
CASES = {
    "nsga2-zdt1": (fs.NSGA2(20, 30), fs.zdt1(), [1.1, 1.1]),
    "nsga2-bnh": (fs.NSGA2(12, 2), fs.bnh(), [140.0, 55.0]),
    "de-sphere10": (fs.DE(50, 10), fs.sphere(10), None),
    "de-host": (fs.DE(10, 5), HOST5, None),
    "ga-rosenbrock": (fs.GA(20, 4), fs.rosenbrock(4), None),
}


@pytest.mark.parametrize("case", list(CASES))
def test_replicates_and_run_scan_are_bit_identical(case):
    """Exact equality: a 1-replicate run = replicate 0 of the same key with 7 replicates;
    replicate r of a 7-replicate run = its own key run alone; run = run_scan (with and
    without history); same key -> same run."""
    algo, problem, hv = CASES[case]
    g = 8
    seven = fs.run(algo, problem, KEY, g, 7, hv_ref=hv, history="all", progress=False)
    one = fs.run(algo, problem, KEY, g, 1, hv_ref=hv, history="all", progress=False)
    _same_result(one, _replicate(seven, 0))
    alone = fs.run(algo, problem, jax.random.fold_in(KEY, 4)[None], g, 1, hv_ref=hv, history="all", progress=False)
    _same_result(alone, _replicate(seven, 4))
    scan = fs.run_scan(algo, problem, KEY, g, 7, hv_ref=hv, history_all=True)
    _same_result(seven, scan)
    bare = fs.run_scan(algo, problem, KEY, g, 7, hv_ref=hv)
    np.testing.assert_array_equal(bare.best, seven.best)
    np.testing.assert_array_equal(bare.median, seven.median)
    _same(bare.state, seven.state)
    again = fs.run(algo, problem, KEY, g, 7, hv_ref=hv, history="all", progress=False)
    _same_result(again, seven)
    other = fs.run(algo, problem, jax.random.PRNGKey(1), g, 7, progress=False)
    assert not np.array_equal(other.best, seven.best)


def test_replicate_keys_do_not_depend_on_their_number():
    from fishjax.search.driver import _raw_keys

    seven = np.asarray(_raw_keys(KEY, 7))
    np.testing.assert_array_equal(np.asarray(_raw_keys(KEY, 1)), seven[:1])
    np.testing.assert_array_equal(seven, np.asarray(jax.random.split(KEY, 7)))  # default threefry: same as split
    np.testing.assert_array_equal(np.asarray(_raw_keys(jax.random.key(42), 7)), seven)  # typed keys


def test_host_key_derivation_matches_jax_random():
    """prng.fold_in (NumPy threefry) gives jax.random.fold_in's bits, and a run's initial
    state and generation keys are the documented fold_in chain (checked through the
    initial population and a one-generation run_scan against algo.ask by hand)."""
    from fishjax.search import prng

    rng = np.random.default_rng(0)
    keys = rng.integers(0, 2**32, (40, 2), dtype=np.uint64).astype(np.uint32)
    data = rng.integers(0, 2**32, 40, dtype=np.uint64)
    want = np.stack([np.asarray(jax.random.fold_in(k, int(d))) for k, d in zip(keys, data)])
    np.testing.assert_array_equal(prng.fold_in(keys, data), want)
    with pytest.raises(ValueError, match="fold_in data"):
        prng.fold_in(keys[0], 2**32)
    algo = fs.GA(6, 3)
    k_r = jax.random.fold_in(KEY, 2)
    res = fs.run_scan(algo, fs.sphere(3), k_r[None], 2, 1, history_all=True)
    init = algo.init(jax.random.fold_in(k_r, 0))
    np.testing.assert_array_equal(res.history_genomes[0, 0], np.asarray(init.population))
    g0 = algo.tell(init, init.population, fs.sphere(3).fitness(init.population)[0][:, 0])
    kids, _ = algo.ask(jax.random.fold_in(jax.random.fold_in(k_r, 1), 1), g0)
    np.testing.assert_array_equal(res.history_genomes[1, 0], np.asarray(kids))


def test_second_run_compiles_nothing(caplog):
    """Compiled functions are cached by static configuration: a second run of the same
    algorithm and problem (the factories return one shared Problem), new key and new
    parameter values, compiles nothing; its fixed cost is well under the 50 ms target
    (measured in benchmarks/search_vs_pymoo.py)."""
    import logging
    import time

    algo = fs.NSGA2(20, 30)
    fs.run(algo, fs.zdt1(), KEY, 3, 2, hv_ref=[1.1, 1.1], progress=False)
    fs.run(algo, fs.zdt1(), KEY, 3, 2, params=algo.pymoo_params(), hv_ref=[1.1, 1.1], progress=False)
    with jax.log_compiles(True), caplog.at_level(logging.WARNING):
        caplog.clear()
        t = time.perf_counter()
        fs.run(algo, fs.zdt1(), jax.random.PRNGKey(9), 2, 2, params=algo.default_params(eta_c=5.0),
               hv_ref=[1.1, 1.1], progress=False)
        elapsed = time.perf_counter() - t
    compiles = [r.getMessage() for r in caplog.records if "Compiling" in r.getMessage()]
    assert not compiles, compiles
    assert elapsed < 1.0  # generous: a shared 2-core machine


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
    with pytest.raises(ValueError, match="belongs to another run"):
        fs.run(algo, problem, jax.random.PRNGKey(0), 12, 2, hv_ref=hv, checkpoint_path=path, progress=False)


def _checkpoint(tmp_path):
    path = str(tmp_path / "ck.npz")
    fs.run(DE5, SPHERE5, KEY, 4, 2, checkpoint_path=path, progress=False)
    return path


def _corrupt(kind, raw):
    if kind == "empty":
        return b""
    if kind == "truncated":
        return raw[: len(raw) // 2]
    if kind == "tail_cut":
        return raw[:-40]
    if kind == "bytes_flipped":
        return raw[:400] + bytes(b ^ 0xFF for b in raw[400:440]) + raw[440:]
    if kind == "garbage":
        return bytes(range(256)) * 3
    if kind == "pickle":
        import pickle

        return pickle.dumps({"generation": 3})
    raise ValueError(kind)


@pytest.mark.parametrize("kind", ["empty", "truncated", "tail_cut", "bytes_flipped", "garbage", "pickle"])
def test_corrupt_checkpoint_names_the_file(tmp_path, kind):
    path = _checkpoint(tmp_path)
    with open(path, "rb") as fh:
        raw = fh.read()
    with open(path, "wb") as fh:
        fh.write(_corrupt(kind, raw))
    with pytest.raises(fs.CheckpointError) as err:
        fs.run(DE5, SPHERE5, KEY, 6, 2, checkpoint_path=path, progress=False)
    msg = str(err.value)
    assert path in msg and "corrupt" in msg, msg
    assert "allow_pickle" not in msg and "BadZipFile" not in msg and "EOFError" not in msg
    assert isinstance(err.value, ValueError)
    # not resuming overwrites it
    fs.run(DE5, SPHERE5, KEY, 6, 2, checkpoint_path=path, resume=False, progress=False)
    assert fs.load_checkpoint(path, fs.run(DE5, SPHERE5, KEY, 1, 2, progress=False).state)[1] == 6


def test_not_a_checkpoint_and_wrong_state(tmp_path):
    other = str(tmp_path / "other.npz")
    np.savez(other, x=np.arange(3))
    with pytest.raises(fs.CheckpointError, match=r"other\.npz is not a fishjax.search checkpoint"):
        fs.run(DE5, SPHERE5, KEY, 6, 2, checkpoint_path=other, progress=False)
    path = _checkpoint(tmp_path)
    like = fs.run(fs.GA(10, 5), SPHERE5, KEY, 1, 2, progress=False).state
    with pytest.raises(fs.CheckpointError, match="does not match this run"):
        fs.load_checkpoint(path, like)


def test_a_checkpoint_of_another_identity_is_not_resumed(tmp_path):
    """A run that depends on more than its algorithm and problem (the model's revision,
    readings, settings: ``identity``) resumes only its own checkpoint."""
    path = str(tmp_path / "ck.npz")
    fs.run(DE5, SPHERE5, KEY, 4, 2, checkpoint_path=path, identity="model A", progress=False)
    with pytest.raises(fs.CheckpointError, match="belongs to another run.*model A.*model B"):
        fs.run(DE5, SPHERE5, KEY, 6, 2, checkpoint_path=path, identity="model B", progress=False)
    resumed = fs.run(DE5, SPHERE5, KEY, 6, 2, checkpoint_path=path, identity="model A", progress=False)
    np.testing.assert_array_equal(resumed.best, fs.run(DE5, SPHERE5, KEY, 6, 2, progress=False).best)


def test_checkpoint_without_leaf_paths_or_a_later_hyper_parameter_still_loads(tmp_path):
    """A checkpoint written before leaf paths were stored and before
    ``NSGA2Params.mutation_prob_individual`` existed (e.g. docs/results/5.1) resumes: the
    leaves map in order and the missing hyper-parameter is the run's own."""
    algo = fs.NSGA2(12, 2)
    path = str(tmp_path / "ck.npz")
    full = fs.run(algo, fs.bnh(), KEY, 6, 2, progress=False)
    fs.run(algo, fs.bnh(), KEY, 3, 2, checkpoint_path=path, progress=False)
    with np.load(path) as z:
        old = {k: z[k] for k in z.files if k != "leaf_paths"}
    n = sum(k.startswith("leaf_") for k in old)
    del old[f"leaf_{n - 1}"]  # mutation_prob_individual: the last leaf
    np.savez(path, **old)
    resumed = fs.run(algo, fs.bnh(), KEY, 6, 2, checkpoint_path=path, progress=False)
    _same(full.state, resumed.state)
    np.testing.assert_array_equal(full.best, resumed.best)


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
    np.testing.assert_allclose(fs.hypervolume(pts, ref), moocore.hypervolume(pts, ref=ref), rtol=1e-12)
    from fishjax.search.hypervolume import hypervolume_2d_np

    batch = np.stack([pts, pts[::-1] * 0.9])
    mask = np.ones(batch.shape[:2], bool)
    mask[1, :30] = False
    want = [moocore.hypervolume(pts, ref=ref), moocore.hypervolume(batch[1][mask[1]], ref=ref)]
    np.testing.assert_allclose(hypervolume_2d_np(batch, ref, mask), want, rtol=1e-12)
    p3 = np.random.default_rng(seed).random((30, 3))
    np.testing.assert_allclose(fs.hypervolume(p3, [1.1] * 3), moocore.hypervolume(p3, ref=[1.1] * 3))


def test_maximize_and_nan_are_worst():
    prob = fs.Problem("nanmax", 2, lambda x: jnp.where(x[:, 0] > 0.5, jnp.nan, x[:, 0] + x[:, 1]), maximize=True)
    res = fs.run_scan(fs.GA(20, 2), prob, KEY, 30, 2)
    assert np.all(np.isfinite(res.best))
    assert np.all(res.best[-1, :, 0] > 1.3)  # about 0.5 + 1 reached without ever taking NaN
    s = fs.NSGA2(4, 1, 2).init(KEY)
    f = jnp.array([[0.0, 1.0], [np.nan, 0.0], [1.0, 0.0], [2, 2]])
    s = fs.NSGA2(4, 1, 2).tell(s, jnp.arange(4.0)[:, None] / 4, f)
    member = np.rint(np.asarray(s.population)[:, 0] * 4).astype(int)  # which evaluated row survived where
    assert sorted(member.tolist()) == [0, 1, 2, 3]  # generation 0 keeps every evaluated member
    assert dict(zip(member.tolist(), np.asarray(s.rank).tolist())) == {0: 0, 1: 1, 2: 0, 3: 1}  # NaN is the worst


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
