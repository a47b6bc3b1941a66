"""The run queue on a Dask cluster (``scripts/run_all.py --cluster``): each experiment a task,
after the ones it reads. docs/distributed.md."""
from __future__ import annotations

from pathlib import Path

from ..cluster import ClusterError


def _experiment_task(eid, out, quick, seed, overrides, *_after):
    """One experiment as a cluster task (``_after``: the tasks it must follow)."""
    import time

    from . import run_experiment

    t0 = time.time()
    s = run_experiment(eid, out, quick=quick, seed=seed, resume=True, progress=False, **overrides)
    return s, time.time() - t0


def run_experiments(client, todo, *, quick=False, seed=0, finished=None):
    """Run experiments as Dask tasks on ``client``, each after the ones it reads
    (``register(requires=...)``): ``todo`` holds (id, output dir, mode, overrides) in queue
    order; ``finished(id, out, mode, summary, seconds)`` is called here as each completes.
    Runs write to their output dirs on the workers, so a cluster of several machines needs
    them on a shared file system (docs/distributed.md). Returns {id: summary}."""
    from dask.distributed import as_completed

    from . import get

    futures, by_id, summaries = {}, {}, {}
    for eid, out, mode, over in todo:
        after = [by_id[r] for r in get(eid).requires if r in by_id]
        f = client.submit(_experiment_task, eid, str(Path(out).resolve()), quick, seed, over, *after,
                          key=f"fishjax-{eid}-{mode}-{Path(out).resolve()}", pure=False)
        futures[f], by_id[eid] = (eid, out, mode), f
    try:
        for f in as_completed(list(futures)):
            eid, out, mode = futures[f]
            s, seconds = f.result()
            summaries[eid] = s
            if finished is not None:
                finished(eid, out, mode, s, seconds)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"lost the Dask scheduler while running {sorted(set(by_id) - set(summaries))}: {exc} "
                           "(finished runs are written; rerun to resume the others from their checkpoints)") from exc
    return summaries
