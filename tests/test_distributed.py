"""fishjax on a Dask cluster (``fishjax.distributed``): a LocalCluster of 2 worker processes.

Every kind of distributed work gives the bit-identical result of the same work on this
process: one large batch (open-loop swims and speed loops), a search whose population is
evaluated on the workers, and an experiment. A killed worker loses no result; an unreachable
scheduler and a mismatched worker are clear errors; the progress bar counts tasks.
"""
import os
import signal
import threading
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("dask.distributed")
from dask.distributed import Client, LocalCluster

import fishjax
from fishjax import cluster, robots
from fishjax.control.mfac import MFACParams, mfac_init
from fishjax.control.signals import Sinusoid
from fishjax.loops.speed import track

pytestmark = pytest.mark.slow  # Dask clusters and experiments on them: the fast tier (-m "not slow") leaves them out


@pytest.fixture(scope="module")
def client():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
            Client(lc) as c:
        yield c


def _swims(n=48):
    E = jnp.linspace(0.5, 3.0, n) * 1e9
    fish = jax.vmap(lambda e: robots.servo_prototype(3, modulus=e))(E)
    return fish, Sinusoid(amplitude=jnp.linspace(0.2, 0.6, n), frequency=jnp.linspace(0.5, 2.0, n))


def _same(a, b):
    """Every output leaf (metrics and records) equal bit for bit."""
    la, lb = jax.tree_util.tree_leaves_with_path(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for (path, x), y in zip(la, lb):
        x, y = np.asarray(x), np.asarray(y)
        assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True), jax.tree_util.keystr(path)


def test_a_batch_of_swims_is_bit_identical_on_the_cluster(client):
    fish, ctrl = _swims()
    here = fishjax.evaluate(fish, ctrl, 1.5, dt=1e-3)
    with fishjax.distributed(client, min_chunk=8) as s:
        assert s.chunks(48) == 4 and s.describe()["workers"] == 2
        there = fishjax.evaluate(fish, ctrl, 1.5, dt=1e-3)
    _same(here, there)


def test_a_batch_of_speed_loops_is_bit_identical_on_the_cluster(client):
    n = 24
    fish = jax.vmap(lambda e: robots.mfac_fish(3, modulus=e))(jnp.linspace(1.5, 3.0, n) * 1e9)
    params = jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), MFACParams.typical())
    state = jax.vmap(lambda p: mfac_init(jax.random.key(0), p))(params)
    run = lambda: track(fish, params, state, None, 3.0, reference_args=0.1, dt=2e-3)
    here = run()
    with fishjax.distributed(client, min_chunk=6):
        there = run()
    _same(here, there)


def test_an_eea_round_on_the_aquatic_robot_runs_on_the_cluster_bit_identically(client):
    """7.7's plant on its host path: every exploration and estimation generation's batch of
    aquatic-robot simulations goes to the workers; the round's state is the same bit for bit."""
    from fishjax.experiments.chapter7 import e7_7
    from fishjax.modes.aquatic import AQUATIC
    from fishjax.search import eea

    assert not AQUATIC.jittable
    ee = eea.EEA(plant=AQUATIC, action_population=4, action_generations=2, model_population=6,
                 model_generations=3, max_experiments=2)
    run = lambda: ee.round(ee.init(jax.random.key(3), e7_7.TARGET))
    here = run()
    with fishjax.distributed(client, min_chunk=6) as s:
        assert s.chunks(ee.batch) > 1
        there = run()
    _same(here.replace(key=0), there.replace(key=0))
    assert np.array_equal(jax.random.key_data(here.key), jax.random.key_data(there.key))


def test_an_experiment_whose_searches_run_on_the_cluster_is_bit_identical(client, tmp_path):
    """3.3 quick: a GA whose generations' swims (2 runs x 16) go to the workers from the
    search's host callback; the summary is the same number for number."""
    from fishjax.experiments import run_experiment

    here = run_experiment("3.3", tmp_path / "here", quick=True, progress=False)
    with fishjax.distributed(client, min_chunk=4):
        there = run_experiment("3.3", tmp_path / "there", quick=True, progress=False)
    assert there["cluster"]["workers"] == 2 and "cluster" not in here
    assert [r["fishjax"] for r in here["rows"]] == [r["fishjax"] for r in there["rows"]]
    assert here["best_modulus_gpa"] == there["best_modulus_gpa"]


def test_a_killed_worker_loses_no_result():
    """SIGKILL one worker process while its chunks run: the nanny restarts it, the scheduler
    recomputes the lost chunks, and the result is bit-identical."""
    fish, ctrl = _swims(64)
    here = fishjax.evaluate(fish, ctrl, 4.0, dt=1e-3)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc, \
            Client(lc) as c:
        pids = c.run(os.getpid)
        victim = next(iter(pids.values()))

        def kill_when_busy():
            for _ in range(600):
                if any(c.processing().values()):
                    time.sleep(0.3)
                    os.kill(victim, signal.SIGKILL)
                    return
                time.sleep(0.05)

        killer = threading.Thread(target=kill_when_busy)
        with fishjax.distributed(c, min_chunk=4):
            killer.start()
            there = fishjax.evaluate(fish, ctrl, 4.0, dt=1e-3)
        killer.join()
        c.wait_for_workers(2, timeout=60)
        assert victim not in c.run(os.getpid).values()  # the worker really died (a new one replaced it)
    _same(here, there)


def test_an_unreachable_scheduler_is_a_clear_error_not_a_hang():
    t0 = time.time()
    with pytest.raises(cluster.ClusterError, match="cannot reach a Dask scheduler at 'tcp://127.0.0.1:9'"):
        with fishjax.distributed("tcp://127.0.0.1:9", timeout=2):
            pass
    assert time.time() - t0 < 30
    with pytest.raises(ValueError, match="workers must be a positive"):
        with fishjax.distributed(workers=0):
            pass


def test_a_worker_with_another_fishjax_source_is_refused(client, monkeypatch):
    monkeypatch.setattr(cluster, "source_hash", lambda: "not-the-workers")
    with pytest.raises(cluster.ClusterError, match="runs another fishjax source"):
        with fishjax.distributed(client):
            pass
    assert cluster.active() is None  # nothing left active after the refusal


def test_progress_counts_the_tasks(client, capfd):
    fish, ctrl = _swims(16)
    with fishjax.distributed(client, min_chunk=4, progress=True):
        fishjax.evaluate(fish, ctrl, 0.5, dt=1e-3)
    assert "4/4" in capfd.readouterr().err


def test_experiments_submitted_as_tasks_are_bit_identical(client, tmp_path):
    """The run queue on the cluster (``run_all.py --cluster``: ``experiments.cluster_queue.run_experiments``):
    3.3 quick as a task after 3.1 quick, each summary's numbers those of the same run here."""
    from fishjax.experiments import run_experiment
    from fishjax.experiments.cluster_queue import run_experiments

    todo = [(e, tmp_path / "there" / f"{e}-quick", "quick", {}) for e in ("3.1", "3.3")]
    seen = []
    done = run_experiments(client, todo, quick=True, finished=lambda eid, *_: seen.append(eid))
    assert sorted(seen) == ["3.1", "3.3"]
    for eid, there in done.items():
        here = run_experiment(eid, tmp_path / "here" / eid, quick=True, progress=False)
        assert [r["fishjax"] for r in here["rows"]] == [r["fishjax"] for r in there["rows"]], eid
