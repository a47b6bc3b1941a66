"""Past one machine: batches, searches and run queues on a Dask cluster.

    import fishjax
    with fishjax.distributed("tcp://scheduler:8786"):   # or a Client, or workers=2 (a LocalCluster)
        m = fishjax.evaluate(fish, ctrl, 10.0)          # one batch: member chunks on the workers
        run(algo, problem, key, ...)                    # each generation's swims on the workers

Inside the block every simulation ``engine.run`` executes (open-loop swims, speed loops,
waypoints: every ``Loop``) whose batch is large enough is cut into member chunks; each chunk is
one Dask task that runs the same ``engine.run`` on a worker (the C kernel on the worker's own
cores), and the outputs are gathered in member order. The searches reach the simulator through
their host callbacks, so a search's population spreads over the workers without changing the
search. ``scripts/run_all.py --cluster`` submits the experiments of the queue as tasks (each
after the ones it reads). Parameters go in and metrics (plus the decimated records the caller
asked for) come back; nothing else crosses the wire.

What holds:
- **Same numbers.** Members are independent in both executions, so a chunked batch gives the
  bit-identical result of the whole one on the same backend (tests/test_distributed.py). A
  worker without a C compiler runs the JAX path: equal to float32 rounding, not bit-identical;
  ``distributed`` warns when a worker's backend differs from the client's.
- **Faults.** Tasks are pure: a worker that dies mid-run has its chunks recomputed elsewhere,
  and the result is the same. A scheduler that goes away ends the call with ``ClusterError``;
  the searches' checkpoints are written by the client, so ``--resume`` continues.
- **Mismatches.** An unreachable scheduler, a worker that cannot import fishjax or runs another
  fishjax source (a hash of the package's files) raise ``ClusterError`` naming the address.
Dask (``pip install -e ".[distributed]"``) is only imported here. docs/distributed.md.
"""
from __future__ import annotations

import contextlib
import hashlib
import threading
import warnings
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from . import engine

#: Smallest chunk worth a task (members): below it a batch runs where it is.
MIN_CHUNK = 32
#: Chunks per worker thread: more than one balances uneven workers and bounds what a lost
#: worker costs.
CHUNKS_PER_THREAD = 2


class ClusterError(RuntimeError):
    """The cluster cannot run fishjax: unreachable, lost, or its workers do not match."""


_lock = threading.Lock()


def source_hash() -> str:
    """16 hex digits of the SHA-256 of the fishjax package's Python files (what a worker must share)."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _worker_identity():
    from importlib.metadata import PackageNotFoundError, version

    try:
        v = version("fishjax")
    except PackageNotFoundError:
        v = "?"
    return dict(version=v, source=source_hash(), backend=engine.resolve_backend())


class Session:
    """An active cluster: the client, its worker threads and the chunking rule."""

    def __init__(self, client, min_chunk: int = MIN_CHUNK, progress: bool = False):
        self.client, self.min_chunk, self.progress = client, int(min_chunk), progress
        self._sent = {}  # id(loop) -> (loop, its future on every worker)
        info = client.scheduler_info()["workers"]
        self.workers = len(info)
        self.threads = int(sum(w.get("nthreads", 1) for w in info.values()))

    def describe(self) -> dict:
        """What a run's summary records of the cluster it ran on."""
        return dict(scheduler=str(self.client.scheduler.address), workers=self.workers, threads=self.threads)

    def chunks(self, batch: int) -> int:
        """How many member chunks a batch of ``batch`` is cut into (1: run it here)."""
        return max(1, min(batch // self.min_chunk, CHUNKS_PER_THREAD * self.threads))

    def _on_workers(self, loop):
        """The loop as a future held by every worker: sent once per session, so each worker
        keeps one object and its compiled program (cached by the loop's identity) serves
        every later chunk; sending it with each task would recompile per task."""
        sent = self._sent.get(id(loop))
        if sent is None or sent[0] is not loop:
            sent = self._sent[id(loop)] = (loop, self.client.scatter(loop, broadcast=True, hash=False))
        return sent[1]

    def map_members(self, loop, params, batch: int, backend=None, desc: str = "cluster"):
        """``engine.run_here(loop, chunk, size, backend)`` over member chunks of ``params``
        (batch-first leaves) on the workers, outputs concatenated in member order (NumPy)."""
        import jax

        n = self.chunks(batch)
        size = -(-batch // n)  # every chunk the same size (the last padded by repeating the last
        # member), so each worker compiles one shape
        index = np.minimum(np.arange(n * size), batch - 1).reshape(n, size)
        host = jax.tree.map(np.asarray, params)
        try:
            remote = self._on_workers(loop)
            futures = [self.client.submit(engine.run_here, remote, jax.tree.map(lambda x, i=i: x[i], host), size,
                                          backend, pure=False) for i in index]
            if self.progress:
                from dask.distributed import as_completed
                from tqdm.auto import tqdm

                with tqdm(total=len(futures), desc=desc, unit="task") as bar:
                    for _ in as_completed(futures):
                        bar.update()
            outs = self.client.gather(futures)
        except (OSError, TimeoutError) as exc:
            raise ClusterError(f"lost the Dask scheduler at {self.describe()['scheduler']}: {exc}") from exc
        return jax.tree.map(lambda *xs: np.concatenate(xs)[:batch], *outs)


def active() -> Session | None:
    """The active cluster session (None: everything runs on this machine)."""
    return engine.active_cluster()


def connect(cluster=None, workers: int | None = None, timeout: float = 10.0):
    """(client, owned objects to close) for a ``Client``, a scheduler address, or a fresh
    ``LocalCluster`` of ``workers`` processes (one thread each) when ``cluster`` is None."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:
        raise ClusterError('Dask is not installed: pip install -e ".[distributed]"') from exc
    if isinstance(cluster, Client):
        return cluster, []
    if cluster is None:
        if workers is None or int(workers) < 1:
            raise ValueError(f"workers must be a positive number of worker processes, got {workers!r}")
        local = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(local)
        return client, [client, local]
    if not isinstance(cluster, str):
        raise ValueError(f"cluster must be a dask Client or a scheduler address like 'tcp://host:8786', got {cluster!r}")
    try:
        client = Client(cluster, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"cannot reach a Dask scheduler at {cluster!r} within {timeout:g} s ({exc})") from None
    return client, [client]


def check_workers(client) -> None:
    """Every worker imports the same fishjax source as this process; warn where a worker's
    backend (C kernel or JAX) differs. Raises ``ClusterError`` naming the worker."""
    mine = _worker_identity()
    try:
        theirs = client.run(_worker_identity)
    except ModuleNotFoundError as exc:
        raise ClusterError(f"a worker cannot import fishjax ({exc}): install the same checkout on every worker") from None
    if not theirs:
        raise ClusterError("the cluster has no workers")
    for address, ident in theirs.items():
        if ident["source"] != mine["source"]:
            raise ClusterError(f"worker {address} runs another fishjax source (hash {ident['source']}, "
                               f"here {mine['source']}): install the same checkout on every worker")
        if ident["backend"] != mine["backend"]:
            warnings.warn(f"worker {address} runs the {ident['backend']} backend, this process {mine['backend']}: "
                          "results agree to float32 rounding, not bit for bit", stacklevel=3)


@contextlib.contextmanager
def distributed(cluster: Any = None, *, workers: int | None = None, min_chunk: int = MIN_CHUNK,
                progress: bool = False, timeout: float = 10.0) -> Iterator[Session]:
    """Run the simulations inside the block on a Dask cluster (module docstring).

    ``cluster``: a ``dask.distributed.Client``, a scheduler address (``"tcp://host:8786"``), or
    None with ``workers=N`` for a ``LocalCluster`` of N processes on this machine (closed on
    exit). ``min_chunk``: the smallest chunk worth a task (members); ``progress``: a bar over
    each batch's tasks. Yields the ``Session``. Not reentrant."""
    client, owned = connect(cluster, workers, timeout)
    try:
        check_workers(client)
        with _lock:  # a global, not a context variable: the searches reach the simulator from
            # XLA's callback threads
            if engine.active_cluster() is not None:
                raise RuntimeError("fishjax.distributed is already active")
            session = Session(client, min_chunk, progress)
            engine.use_cluster(session)
        try:
            yield session
        finally:
            engine.use_cluster(None)
    finally:
        for obj in owned:
            with contextlib.suppress(Exception):
                obj.close()
