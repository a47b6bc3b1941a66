"""Run an algorithm on a problem for G generations and R replicates.

One generation = ``ask`` -> ``problem.fitness`` -> ``tell``; the step is ``jit``-compiled
and ``vmap``-ed over replicates (for a simulator objective behind a ``pure_callback``, as
three jitted calls, so the simulator gets every core: see ``_compiled_step``). Generation g of replicate r uses the key
``fold_in(run_key_r, g)``, so results do not depend on how the run is chunked: a run
resumed from a checkpoint is bit-identical to an uninterrupted one.

:func:`run` drives the step from Python (tqdm progress, history, checkpoints);
:func:`run_scan` compiles the whole run into one ``lax.scan`` (fastest, no checkpoints).
Recorded metrics are in the problem's own sense (maximised objectives stay maximised)."""
from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from typing import Any, Sequence

import jax
import jax.extend.core as jax_core
import jax.numpy as jnp
import numpy as np

from .hypervolume import hypervolume, hypervolume_2d
from .operators import check_int, sanitize
from .problem import Problem


@dataclass
class RunResult:
    best: np.ndarray  # [G, R, M] best member per objective (feasible ones when any)
    median: np.ndarray  # [G, R, M] population median per objective
    feasible_fraction: np.ndarray  # [G, R]
    hypervolume: np.ndarray | None  # [G, R] of the feasible population, if hv_ref given
    history_generations: np.ndarray  # [H]
    history_genomes: np.ndarray | None  # [H, R, P, D] every individual evaluated at those gens
    history_objectives: np.ndarray | None  # [H, R, P, M] problem sense
    history_constraints: np.ndarray | None  # [H, R, P, C]
    state: Any  # final algorithm state, leading axis R
    num_generations: int


def _raw_keys(key, num_replicates):
    key = jnp.asarray(key) if not isinstance(key, jax.Array) else key
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.key_data(key)
    if key.ndim == 1:
        return jax.random.split(key, num_replicates)
    if key.shape[0] != num_replicates:
        raise ValueError(f"got {key.shape[0]} replicate keys for num_replicates={num_replicates}")
    return key


def _check(algo, problem: Problem, hv_ref):
    if algo.num_dims != problem.num_dims:
        raise ValueError(f"algorithm num_dims={algo.num_dims} but problem {problem.name} has {problem.num_dims}")
    m_algo = getattr(algo, "num_objectives", 1)
    if m_algo != problem.num_objectives:
        raise ValueError(
            f"{type(algo).__name__} handles num_objectives={m_algo}, problem {problem.name} has {problem.num_objectives}"
        )
    if hv_ref is not None and len(np.atleast_1d(hv_ref)) != problem.num_objectives:
        raise ValueError(f"hv_ref needs {problem.num_objectives} entries")


def _hv(fit, ref, feasible):
    if fit.shape[1] == 2:
        return hypervolume_2d(fit, ref, feasible)

    def cb(f, r, m):
        return np.float32(hypervolume(f, r, m))

    return jax.pure_callback(cb, jax.ShapeDtypeStruct((), jnp.float32), fit, ref, feasible, vmap_method="sequential")


def _phases(algo, problem: Problem, hv_ref=None):
    """Single-replicate generation in three parts: ``ask(state, key) -> (genomes, state)``,
    ``problem.evaluate(genomes) -> (obj, con)``, ``tell(state, genomes, obj, con) ->
    (state, metrics, batch)``."""
    m = problem.num_objectives
    ref = None if hv_ref is None else problem.to_minimization(jnp.asarray(hv_ref, jnp.float32))
    single = not hasattr(algo, "num_objectives")  # single-objective algorithms take fitness [P]

    def ask(state, key):
        return algo.ask(key, state)

    def tell(state, genomes, obj, con):
        fit = sanitize(problem.to_minimization(obj))
        state = algo.tell(state, genomes, fit[:, 0] if single else fit, con)
        pf = state.fitness.reshape(-1, m)
        feas = state.cv <= 0.0
        pool = feas | ~jnp.any(feas)
        metrics = {
            "best": problem.from_minimization(jnp.min(jnp.where(pool[:, None], pf, jnp.inf), axis=0)),
            "median": problem.from_minimization(jnp.median(pf, axis=0)),
            "feasible_fraction": jnp.mean(feas.astype(jnp.float32)),
        }
        if ref is not None:
            metrics["hypervolume"] = _hv(pf, ref, feas)
        return state, metrics, (genomes, obj, con)

    return ask, problem.evaluate, tell


def make_step(algo, problem: Problem, hv_ref=None):
    """Single-replicate generation: ``step(state, key) -> (state, metrics, batch)``."""
    ask, evaluate, tell = _phases(algo, problem, hv_ref)

    def step(state, key):
        genomes, state = ask(state, key)
        return tell(state, genomes, *evaluate(genomes))

    return step


def _calls_host(fn, *args) -> bool:
    """Whether ``fn(*args)`` traces to a ``pure_callback`` (e.g. a simulator objective)."""

    def walk(jaxpr):
        for eqn in jaxpr.eqns:
            if eqn.primitive.name == "pure_callback":
                return True
            for sub in jax_core.jaxprs_in_params(eqn.params):
                if walk(getattr(sub, "jaxpr", sub)):
                    return True
        return False

    return walk(jax.make_jaxpr(fn)(*args).jaxpr)


@functools.lru_cache(maxsize=32)
def _compiled_step(algo, problem, hv_ref):
    """Jitted replicate-batched step, cached so repeated runs reuse the compilation.

    A pure-JAX problem runs as one fused computation. A problem that calls the host (a
    ``pure_callback`` simulator) runs as three: ask, evaluate, tell. Measured on 2 cores
    (``benchmarks/devices.py``): inside the fused step the simulator callback used one core
    (process CPU / wall 1.00) however many devices it split the swims over; split, the
    same NSGA-II generation on Table 5.1 swims used 1.46 and ran 1.29x faster."""
    ask, evaluate, tell = (jax.vmap(f) for f in _phases(algo, problem, hv_ref))
    keys = lambda run_keys, g: jax.vmap(jax.random.fold_in, in_axes=(0, None))(run_keys, g)
    probe = jnp.zeros((1, algo.population_size, problem.num_dims), jnp.float32)
    if not _calls_host(evaluate, probe):
        step = jax.vmap(make_step(algo, problem, hv_ref))
        return jax.jit(lambda states, run_keys, g: step(states, keys(run_keys, g)))
    jask = jax.jit(lambda states, run_keys, g: ask(states, keys(run_keys, g)))
    jevaluate, jtell = jax.jit(evaluate), jax.jit(tell)

    def vstep(states, run_keys, g):
        genomes, states = jask(states, run_keys, g)
        return jtell(states, genomes, *jevaluate(genomes))

    return vstep


def _history_mask(history, g_total):
    if history is None:
        return np.zeros(g_total, bool)
    if isinstance(history, str):
        if history != "all":
            raise ValueError(f"history must be None, 'all', an int or a list of generations, got {history!r}")
        return np.ones(g_total, bool)
    mask = np.zeros(g_total, bool)
    if isinstance(history, (int, np.integer)):
        check_int("history", history, 1)
        mask[::history] = True
        mask[-1] = True
        return mask
    gens = np.asarray(list(history), int)
    if gens.size and (gens.min() < 0 or gens.max() >= g_total):
        raise ValueError(f"history generations must lie in [0, {g_total - 1}]")
    mask[gens] = True
    return mask


def _fingerprint(algo, problem, r):
    return f"{algo!r}|{problem.name}|{problem.num_dims}|R={r}"


def save_checkpoint(path, state, generation, run_keys, extra: dict, fingerprint: str):
    """Atomic .npz write of the state pytree leaves + generation + keys + records."""
    leaves = jax.tree_util.tree_leaves(state)
    arrays = {f"leaf_{i}": np.asarray(x) for i, x in enumerate(leaves)}
    arrays.update({f"rec_{k}": np.asarray(v) for k, v in extra.items()})
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "wb") as fh:
        np.savez(fh, generation=np.int64(generation), keys=np.asarray(run_keys), fingerprint=np.str_(fingerprint), **arrays)
    os.replace(tmp, path)


def load_checkpoint(path, like_state):
    """Return (state, generation, keys, records, fingerprint) with ``like_state``'s structure."""
    with np.load(path, allow_pickle=False) as z:
        leaves, treedef = jax.tree_util.tree_flatten(like_state)
        new = []
        for i, ref in enumerate(leaves):
            arr = z[f"leaf_{i}"]
            if arr.shape != np.shape(ref):
                raise ValueError(f"checkpoint {path} does not match this run (leaf {i}: {arr.shape} vs {np.shape(ref)})")
            new.append(jnp.asarray(arr, dtype=jnp.asarray(ref).dtype))
        rec = {k[4:]: z[k] for k in z.files if k.startswith("rec_")}
        return jax.tree_util.tree_unflatten(treedef, new), int(z["generation"]), z["keys"], rec, str(z["fingerprint"])


def _init_states(algo, raw_keys, params):
    init_keys = jax.vmap(lambda k: jax.random.split(k)[0])(raw_keys)
    run_keys = jax.vmap(lambda k: jax.random.split(k)[1])(raw_keys)
    if params is None:
        states = jax.jit(jax.vmap(algo.init))(init_keys)
    else:
        states = jax.jit(jax.vmap(algo.init, in_axes=(0, None)))(init_keys, params)
    return states, run_keys


def run(
    algo,
    problem: Problem,
    key,
    num_generations: int,
    num_replicates: int = 1,
    *,
    params=None,
    history=None,
    hv_ref: Sequence[float] | None = None,
    checkpoint_path: str | None = None,
    checkpoint_every: int | None = None,
    resume: bool = True,
    progress: bool = True,
) -> RunResult:
    """Run ``num_generations`` generations (the first evaluates the initial population)
    of ``num_replicates`` replicates. ``key`` is one key (split into replicates) or
    ``[R, 2]`` replicate keys. ``history``: None, ``"all"``, every n-th generation (int)
    or a list of generations whose evaluated individuals are kept. With
    ``checkpoint_path`` the run is saved every ``checkpoint_every`` generations and at the
    end, and (``resume=True``) continued from an existing checkpoint."""
    from tqdm.auto import tqdm

    g_total = check_int("num_generations", num_generations, 1)
    r = check_int("num_replicates", num_replicates, 1)
    if checkpoint_every is not None:
        check_int("checkpoint_every", checkpoint_every, 1)
    _check(algo, problem, hv_ref)
    raw = _raw_keys(key, r)
    states, run_keys = _init_states(algo, raw, params)
    m, p = problem.num_objectives, algo.population_size
    recs = {
        "best": np.full((g_total, r, m), np.nan, np.float32),
        "median": np.full((g_total, r, m), np.nan, np.float32),
        "feasible_fraction": np.full((g_total, r), np.nan, np.float32),
    }
    if hv_ref is not None:
        recs["hypervolume"] = np.full((g_total, r), np.nan, np.float32)
    hmask = _history_mask(history, g_total)
    hgens = np.flatnonzero(hmask)
    hist = {
        "genomes": np.zeros((len(hgens), r, p, problem.num_dims), np.float32),
        "objectives": np.zeros((len(hgens), r, p, m), np.float32),
        "constraints": np.zeros((len(hgens), r, p, problem.num_constraints), np.float32),
    }
    slot = {g: i for i, g in enumerate(hgens)}
    fp = _fingerprint(algo, problem, r)
    g0 = 0
    if checkpoint_path and resume and os.path.exists(checkpoint_path):
        states, g0, keys_saved, saved, fp_saved = load_checkpoint(checkpoint_path, states)
        if fp_saved != fp or not np.array_equal(keys_saved, np.asarray(run_keys)):
            raise ValueError(f"checkpoint {checkpoint_path} belongs to a different run configuration or key")
        g0 = min(g0, g_total)
        for k, v in saved.items():
            if k in recs:
                recs[k][: min(len(v), g_total)] = v[:g_total]
            elif k.startswith("hist_") and k[5:] in hist:
                for i, g in enumerate(saved["hist_generations"]):
                    if g in slot:
                        hist[k[5:]][slot[g]] = v[i]

    vstep = _compiled_step(algo, problem, None if hv_ref is None else tuple(map(float, hv_ref)))

    def checkpoint(g_done):
        done = hgens[hgens < g_done]
        extra = {k: v[:g_done] for k, v in recs.items()}
        extra["hist_generations"] = done
        for k, v in hist.items():
            extra[f"hist_{k}"] = v[: len(done)]
        save_checkpoint(checkpoint_path, states, g_done, run_keys, extra, fp)

    bar = tqdm(range(g0, g_total), total=g_total, initial=g0, disable=not progress, desc=f"{type(algo).__name__}/{problem.name}")
    for g in bar:
        states, met, batch = vstep(states, run_keys, jnp.int32(g))
        for k, v in met.items():
            recs[k][g] = np.asarray(v)
        if hmask[g]:
            i = slot[g]
            hist["genomes"][i], hist["objectives"][i], hist["constraints"][i] = (np.asarray(b) for b in batch)
        if progress:
            bar.set_postfix(best=float(np.nanmean(recs["best"][g][:, 0])), refresh=False)
        if checkpoint_path and checkpoint_every and (g + 1) % checkpoint_every == 0:
            checkpoint(g + 1)
    bar.close()
    if checkpoint_path:
        checkpoint(g_total)
    states = jax.block_until_ready(states)
    keep_hist = len(hgens) > 0
    return RunResult(
        best=recs["best"],
        median=recs["median"],
        feasible_fraction=recs["feasible_fraction"],
        hypervolume=recs.get("hypervolume"),
        history_generations=hgens,
        history_genomes=hist["genomes"] if keep_hist else None,
        history_objectives=hist["objectives"] if keep_hist else None,
        history_constraints=hist["constraints"] if keep_hist else None,
        state=states,
        num_generations=g_total,
    )


def run_scan(algo, problem: Problem, key, num_generations: int, num_replicates: int = 1, *, params=None,
             hv_ref=None, history_all: bool = False) -> RunResult:
    """Whole run as one jitted ``lax.scan`` over generations, vmapped over replicates.
    Same keys and step as :func:`run`, hence the same results. ``history_all`` keeps
    every evaluated individual."""
    g_total = check_int("num_generations", num_generations, 1)
    r = check_int("num_replicates", num_replicates, 1)
    _check(algo, problem, hv_ref)
    states, run_keys = _init_states(algo, _raw_keys(key, r), params)
    step = make_step(algo, problem, hv_ref)

    def one(state, rk):
        def body(st, g):
            st, met, batch = step(st, jax.random.fold_in(rk, g))
            return st, (met, batch if history_all else None)

        return jax.lax.scan(body, state, jnp.arange(g_total, dtype=jnp.int32))

    states, (met, batch) = jax.jit(jax.vmap(one))(states, run_keys)
    sw = lambda x: np.swapaxes(np.asarray(x), 0, 1)  # [R, G, ...] -> [G, R, ...]
    hist = [sw(b) for b in batch] if history_all else [None] * 3
    return RunResult(
        best=sw(met["best"]),
        median=sw(met["median"]),
        feasible_fraction=sw(met["feasible_fraction"]),
        hypervolume=sw(met["hypervolume"]) if "hypervolume" in met else None,
        history_generations=np.arange(g_total) if history_all else np.zeros(0, int),
        history_genomes=hist[0],
        history_objectives=hist[1],
        history_constraints=hist[2],
        state=states,
        num_generations=g_total,
    )
