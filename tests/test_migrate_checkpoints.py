"""The one-time migration of the EEA and mode-discovery checkpoints of fishjax 0.8 and earlier
(``EEA.migrate_legacy``, ``modes.discovery.migrate_legacy``, ``fishjax.reproduce.migrate``): a
checkpoint in the old layout (written here as the old code wrote it) migrates and then resumes
bit-identically to an uninterrupted run, and a run on an older model is refused, untouched."""
import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fishjax import experiments, modes
from fishjax.experiments.common import identity
from fishjax.modes import discovery
from fishjax.modes.aquatic import AQUATIC
from fishjax.physics import aquatic as aq
from fishjax.reproduce import migrate
from fishjax.search import CheckpointError, eea

pytestmark = pytest.mark.slow  # quick experiments: the fast tier (-m 'not slow') leaves them out

HALF = aq.Morphology(left_flipper_length=0.04)
TINY = eea.EEA(plant=AQUATIC, action_population=3, action_generations=1, model_population=3, model_generations=2,
               max_experiments=3, duration=0.5, dt=0.05, n_samples=2)
DISCOVERY = dict(space=modes.CHAPTER7, selection=modes.VolumeSelection(4), cost=modes.Chapter7Tracking(duration=2.0),
                 feasible=lambda rows: rows[:, 0] >= 3 * rows[:, 1], population=5, generations=1, max_scenarios=2)


def _raw(x):
    """A leaf as the old checkpoints wrote it (a typed key as its key data)."""
    if jnp.issubdtype(getattr(x, "dtype", float), jax.dtypes.prng_key):
        x = jax.random.key_data(x)
    return np.asarray(x)


def _leaves_equal(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(_raw(jnp.asarray(x)), _raw(jnp.asarray(y)))


def legacy_eea(path, state):
    """The EEA checkpoint of fishjax 0.8 (``eea.save_state``): the state's leaves, in order."""
    np.savez(path, **{f"leaf_{i}": _raw(x) for i, x in enumerate(jax.tree.leaves(state))})


def legacy_discovery(path, new_path, key, runs, generations, selection, cost, max_scenarios, population):
    """The mode-discovery checkpoint of fishjax 0.8 (``discovery._save``: ``meta`` JSON with the
    settings and key; each DE state leaf stacked over the runs) holding what the checkpoint at
    ``new_path`` (this format) holds."""
    with np.load(new_path) as z:
        d = {k: z[k] for k in z.files}
    paths = d["leaf_paths"].tolist()
    fields = [p.split("]", 1)[1] for p in paths if p.startswith("[0]")]
    arrays = {f"state_{j}": np.stack([d[f"leaf_{paths.index(f'[{r}]{f}')}"] for r in range(runs)])
              for j, f in enumerate(fields)}
    for name in ("sets", "sets_n", "tested", "tested_n", "tested_ok", "tested_ok_n", "history", "subsets"):
        arrays[name] = d[f"rec_{name}"]
    done = int(d["generation"])
    settings = dict(selection=repr(selection)[:2000], cost=repr(cost)[:2000], population=population,
                    generations=generations, runs=runs, max_scenarios=max_scenarios, num_dims=9,
                    differential_weight=0.8, crossover_rate=0.7, space=list(modes.CHAPTER7.names),
                    key=np.asarray(jax.random.key_data(key)).tolist())
    meta = dict(it=done // generations, gen=done % generations, n_subsets=d["rec_subsets_n"].tolist(), settings=settings)
    np.savez(path, meta=np.asarray(json.dumps(meta)), **arrays)


def test_a_legacy_eea_checkpoint_migrates_and_resumes_bit_identically(tmp_path):
    key, path = jax.random.key(1), tmp_path / "eea.npz"
    whole = TINY.run(key, HALF, 3)
    legacy_eea(path, TINY.run(key, HALF, 2))  # "killed" after 2 rounds, by the old code
    with pytest.raises(CheckpointError, match="older fishjax.*migrate"):
        TINY.run(key, HALF, 3, checkpoint=str(path), identity="model revision 3; settings x")
    with pytest.raises(CheckpointError, match="does not match"):  # an EEA of other settings
        dataclasses.replace(TINY, model_population=4).migrate_legacy(path, "model revision 3; settings x")
    assert TINY.migrate_legacy(path, "model revision 3; settings x")
    assert not TINY.migrate_legacy(path, "model revision 3; settings x")  # in the format already: untouched
    with pytest.raises(CheckpointError, match="identity: saved 'model revision 3; settings x'"):
        TINY.run(key, HALF, 3, checkpoint=str(path), identity="model revision 3; settings y")
    with pytest.raises(CheckpointError, match="keys differ"):
        TINY.run(jax.random.key(2), HALF, 3, checkpoint=str(path), identity="model revision 3; settings x")
    resumed = TINY.run(key, HALF, 3, checkpoint=str(path), identity="model revision 3; settings x")
    _leaves_equal(resumed, whole)


def test_a_legacy_discovery_checkpoint_migrates_and_resumes_bit_identically(tmp_path):
    key, ident = jax.random.key(5), "model revision 3; settings x"
    whole = modes.discover(key, iterations=3, runs=2, **DISCOVERY)
    new, old = tmp_path / "new.npz", tmp_path / "ck.npz"
    modes.discover(key, iterations=2, runs=2, checkpoint=str(new), **DISCOVERY)  # "killed" after 2 iterations
    legacy_discovery(old, new, key, 2, 1, DISCOVERY["selection"], DISCOVERY["cost"], 2, 5)
    with pytest.raises(CheckpointError, match="older fishjax"):
        modes.discover(key, iterations=3, runs=2, checkpoint=str(old), identity=ident, **DISCOVERY)
    assert discovery.migrate_legacy(old, ident) and not discovery.migrate_legacy(old, ident)
    resumed = modes.discover(key, iterations=3, runs=2, checkpoint=str(old), identity=ident, **DISCOVERY)
    np.testing.assert_array_equal(resumed.best_genes, whole.best_genes)
    np.testing.assert_array_equal(resumed.best_cost, whole.best_cost)
    np.testing.assert_array_equal(resumed.best_per_generation, whole.best_per_generation)
    for name in ("scenario_sets", "tested", "tested_feasible"):
        for a, b in zip(getattr(resumed, name), getattr(whole, name), strict=True):
            np.testing.assert_array_equal(a, b)


def _published(directory, eid, revision, **extra):
    exp = experiments.get(eid)
    cfg = dict(exp.settings(True), resume=True, progress=False, quick_mode=True)
    summary = dict(id=eid, mode="quick", overrides={}, seed=0, model_revision=revision,
                   config={k: v for k, v in cfg.items() if not k.startswith("from_")}, **extra)
    directory.mkdir()
    (directory / "summary.json").write_text(json.dumps(summary))
    return cfg


def test_a_run_is_stamped_with_the_identity_a_resumed_run_computes_and_refused_on_an_older_model(tmp_path):
    """7.4 is unaffected by revision 3 (chapter 3-5's servo and coil) but not by revision 2: a
    run of revision 2 is stamped with what ``fishjax run 7.4 --quick --resume`` computes, one of
    revision 1 is refused and its checkpoint left as it was."""
    key = jax.random.key(0)
    new = tmp_path / "new.npz"
    modes.discover(key, iterations=1, runs=1, checkpoint=str(new), **DISCOVERY)
    for revision in (1, 2):
        d = tmp_path / f"revision{revision}"
        cfg = _published(d, "7.4", revision)
        legacy_discovery(d / "checkpoint_volume.npz", new, key, 1, 1, DISCOVERY["selection"], DISCOVERY["cost"], 2, 5)
    before = (tmp_path / "revision1" / "checkpoint_volume.npz").read_bytes()
    with pytest.raises(migrate.MigrationRefused, match="7.4 was computed on model revision 1, and revision 2 changed"):
        migrate.migrate_run(tmp_path / "revision1")
    assert (tmp_path / "revision1" / "checkpoint_volume.npz").read_bytes() == before
    assert migrate.main([str(tmp_path / "revision1")]) == 1
    done, left = migrate.migrate_run(tmp_path / "revision2")
    assert [k for _, k in done] == ["discovery"] and not left
    with np.load(tmp_path / "revision2" / "checkpoint_volume.npz") as z:
        assert json.loads(str(z["fingerprint_parts"]))["identity"] == identity(cfg)
    assert migrate.migrate_run(tmp_path / "revision2") == ([], [])  # once
    resumed = modes.discover(key, iterations=2, runs=1, checkpoint=str(tmp_path / "revision2" / "checkpoint_volume.npz"),
                             identity=identity(cfg), **DISCOVERY)
    np.testing.assert_array_equal(resumed.best_genes, modes.discover(key, iterations=2, runs=1, **DISCOVERY).best_genes)


def test_an_eea_checkpoint_is_stamped_only_if_its_best_model_is_the_published_one(tmp_path):
    """7.7: a checkpoint's best model must be its run's published best genes (data.npz), else
    none of the run's is migrated. An experiment whose EEA the migration does not know is
    refused."""
    from fishjax.experiments.chapter7 import e7_7

    d = tmp_path / "7.7"
    cfg = _published(d, "7.7", 2)
    ee = e7_7.eea_settings(cfg, "known")
    state = ee.run(jax.random.key(3), e7_7.TARGET, int(cfg["rounds"]))
    best = np.asarray(state.models.population[jnp.argmin(state.models.fitness)])
    for r in range(2):
        legacy_eea(d / f"checkpoint_known_{r}.npz", state)
    np.savez(d / "data.npz", best_genes_known=np.stack([best, best[::-1]]))
    before = {p.name: p.read_bytes() for p in d.glob("checkpoint_*.npz")}
    with pytest.raises(migrate.MigrationRefused, match="checkpoint_known_1.npz: its best model is not"):
        migrate.migrate_run(d)
    assert {p.name: p.read_bytes() for p in d.glob("checkpoint_*.npz")} == before
    np.savez(d / "data.npz", best_genes_known=np.stack([best, best]))
    done, left = migrate.migrate_run(d)
    assert sorted(p.name for p, _ in done) == ["checkpoint_known_0.npz", "checkpoint_known_1.npz"] and not left
    resumed = ee.run(jax.random.key(3), e7_7.TARGET, int(cfg["rounds"]), checkpoint=str(d / "checkpoint_known_0.npz"),
                     identity=identity(cfg))
    _leaves_equal(resumed, state)
    other = tmp_path / "7.5"
    _published(other, "7.5", 2)
    legacy_eea(other / "checkpoint_x.npz", state)
    with pytest.raises(migrate.MigrationRefused, match="EEA settings this migration does not know"):
        migrate.migrate_run(other)


def _strip_identity(path):
    """The driver checkpoint at ``path`` as the driver wrote it before checkpoints recorded an
    identity: the fingerprint ``<algorithm>|<problem>|<dimensions>|R=<replicates>``, no parts."""
    with np.load(path) as z:
        d = {k: z[k] for k in z.files if k != "fingerprint_parts"}
    d["fingerprint"] = np.str_(str(d["fingerprint"]).rsplit("|", 1)[0])
    np.savez(path, **d)


def test_an_identity_less_driver_checkpoint_is_stamped_and_resumes_bit_identically(tmp_path):
    """3.3 (revision 3, the current model for it): a driver checkpoint without an identity is
    refused by a resumed run, stamped with the identity ``fishjax run 3.3 --quick --resume``
    computes (its arrays kept), and then resumes bit-identically; one of a run on revision 2
    (which revision 3 changed) is refused, untouched."""
    from fishjax import search

    algo, problem, key = search.GA(6, 3), search.sphere(3), jax.random.key(4)
    whole = search.run(algo, problem, key, 4, 2, progress=False)
    for revision in (2, 3):
        d = tmp_path / f"revision{revision}"
        cfg = _published(d, "3.3", revision)
        path = d / "checkpoint_modulus.npz"
        search.run(algo, problem, key, 2, 2, checkpoint_path=str(path), identity=identity(cfg), progress=False)
        _strip_identity(path)
    path = tmp_path / "revision3" / "checkpoint_modulus.npz"
    with pytest.raises(CheckpointError, match="belongs to another run.*records no identity"):
        search.run(algo, problem, key, 4, 2, checkpoint_path=str(path), identity=identity(cfg), progress=False)
    old = tmp_path / "revision2" / "checkpoint_modulus.npz"
    before = old.read_bytes()
    with pytest.raises(migrate.MigrationRefused, match="3.3 was computed on model revision 2, and revision 3 changed"):
        migrate.migrate_run(old.parent)
    assert old.read_bytes() == before
    with np.load(path) as z:
        kept = {k: z[k] for k in z.files if k != "fingerprint"}
    assert migrate.migrate_run(path.parent, dry_run=True) == ([(path, "driver")], [])
    assert migrate.migrate_run(path.parent) == ([(path, "driver")], [])
    assert migrate.migrate_run(path.parent) == ([], [])  # once
    with np.load(path) as z:
        assert str(z["fingerprint"]) == "|".join([repr(algo), problem.name, "3", "R=2", identity(cfg)])
        assert json.loads(str(z["fingerprint_parts"]))["identity"] == identity(cfg)
        for k, v in kept.items():
            np.testing.assert_array_equal(z[k], v)
    resumed = search.run(algo, problem, key, 4, 2, checkpoint_path=str(path), identity=identity(cfg), progress=False)
    for name in ("best", "median", "feasible_fraction"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(whole, name))
    _leaves_equal(resumed.state, whole.state)
