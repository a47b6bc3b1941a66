"""Run an algorithm on a problem for G generations and R replicates.

One generation = ``ask`` -> ``problem.fitness`` -> ``tell``; the step is ``jit``-compiled
(for a simulator objective behind a ``pure_callback``, as three jitted calls, so the
simulator gets every core: see ``_compiled_step``) and the compiled functions are cached
by static configuration (algorithm, problem object, R, shapes), so a second run of the
same configuration compiles nothing: its fixed cost is a few ms
(``benchmarks/search_vs_pymoo.py``). In a cold first call the generation of a pure-JAX
problem compiles in a second thread while the initial population is drawn. The
per-generation records (best, median, feasible fraction, hypervolume) are computed on the
host from the population's fitness, so the compiled step carries no bookkeeping.

Reproducibility (tests/test_search_driver.py, exact equality):

- replicate r's key is ``k_r = fold_in(key, r)`` (for the default threefry
  implementation the same as ``split(key, R)[r]``, but independent of R); it starts from
  ``algo.init(fold_in(k_r, 0))`` and generation g uses ``fold_in(fold_in(k_r, 1), g)``.
  The keys are derived on the host (:mod:`.prng`, the same bits as ``jax.random``), so
  no compiled program carries a threefry just to derive a key;
- replicates run one after the other inside the compiled step (a ``while_loop`` over
  replicates with a run-time trip count and a spare row, not ``vmap``): a replicate's
  computation is the same program whatever R is, so replicate r of an R-replicate run is
  bit-identical to the same key run alone (with ``vmap`` a 1-replicate run and replicate
  0 of 7 differed in the last bits from generation 0, NSGA-II on ZDT1);
- :func:`run` and :func:`run_scan` run the same generation function at the same loop
  depth with the same outputs alive, so they are bit-identical (they differed on DE from
  generation 0); a run resumed from a checkpoint is bit-identical to an uninterrupted one;
- a simulator objective (``pure_callback``) is evaluated on all replicates' genomes in
  one batch: bit-identity across R then also needs the objective to give each member
  the same value whatever batch it is in (the problem's property, not the driver's).

These hold within one installation (jax/jaxlib version, CPU): XLA does not promise the
same bits from another version or machine.

:func:`run` drives the step from Python (tqdm progress, history, checkpoints);
:func:`run_scan` compiles the whole run into one loop (fastest, no checkpoints).
Recorded metrics are in the problem's own sense (maximised objectives stay maximised)."""
from __future__ import annotations

import contextlib
import functools
import os
import threading
from typing import Any, Callable, Sequence

import jax
import jax.extend.core as jax_core
import jax.numpy as jnp
import numpy as np

from . import prng
from .base import Algorithm
from .checkpoint import restore, save_checkpoint
from .hypervolume import hypervolume, hypervolume_2d, hypervolume_2d_np
from .operators import check_int, sanitize
from .problem import Problem
from .result import RunResult


def _raw_keys(key, num_replicates):
    """[R, 2] replicate keys: ``fold_in(key, r)`` for one key (so replicate r does not
    depend on R), or the given ``[R, 2]`` keys."""
    key = jnp.asarray(key) if not isinstance(key, jax.Array) else key
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.key_data(key)
    if key.ndim not in (1, 2) or not jnp.issubdtype(key.dtype, jnp.unsignedinteger):
        raise ValueError("key must be a jax.random.key(seed) (or PRNGKey), or [num_replicates, ...] such keys, "
                         f"got {key.dtype}{list(key.shape)}")
    if key.ndim == 1:
        return prng.fold_in(key, np.arange(num_replicates))
    if key.shape[0] != num_replicates:
        raise ValueError(f"got {key.shape[0]} replicate keys for num_replicates={num_replicates}")
    return np.asarray(key)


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


def _metrics_jax(problem, pf, cv, ref):
    """Per-generation records of one replicate, in JAX (for :func:`make_step`)."""
    feas = cv <= 0.0
    pool = feas | ~jnp.any(feas)
    metrics = {
        "best": problem.from_minimization(jnp.min(jnp.where(pool[:, None], pf, jnp.inf), axis=0)),
        "median": problem.from_minimization(jnp.median(pf, axis=0)),
        "feasible_fraction": jnp.mean(feas.astype(jnp.float32)),
    }
    if ref is not None:
        if pf.shape[1] == 2:
            metrics["hypervolume"] = hypervolume_2d(pf, ref, feas)
        else:
            cb = lambda f, r, m: np.float32(hypervolume(f, r, m))
            metrics["hypervolume"] = jax.pure_callback(cb, jax.ShapeDtypeStruct((), jnp.float32), pf, ref, feas,
                                                       vmap_method="sequential")
    return metrics


def _metrics(problem, fitness, cv, hv_ref):
    """Per-generation records from the population's minimisation-form fitness
    ``[..., P]`` or ``[..., P, M]`` and violation ``[..., P]`` (NumPy, on the host, so the
    compiled step carries no bookkeeping): best member per objective (over the feasible
    ones when any), population median, feasible fraction, hypervolume of the feasible
    members (``hv_ref`` in the problem's sense). Problem sense, float32."""
    m = problem.num_objectives
    cv = np.asarray(cv)
    f = np.asarray(fitness, np.float32).reshape(cv.shape + (m,))
    sign = np.asarray(problem._sign, np.float32)
    feas = cv <= 0.0
    pool = feas | ~np.any(feas, axis=-1, keepdims=True)
    out = {
        "best": sign * np.min(np.where(pool[..., None], f, np.float32(np.inf)), axis=-2),
        "median": sign * np.median(f, axis=-2).astype(np.float32),
        "feasible_fraction": np.mean(feas, axis=-1, dtype=np.float32),
    }
    if hv_ref is not None:
        ref = np.asarray(hv_ref, np.float64) * sign
        if m == 2:
            out["hypervolume"] = hypervolume_2d_np(f, ref, feas).astype(np.float32)
        else:
            flat_f, flat_m = f.reshape(-1, f.shape[-2], m), feas.reshape(-1, feas.shape[-1])
            hv = [hypervolume(x, ref, k) for x, k in zip(flat_f, flat_m)]
            out["hypervolume"] = np.asarray(hv, np.float32).reshape(cv.shape[:-1])
    return out


def _phases(algo, problem: Problem):
    """Single-replicate generation in three parts: ``ask(state, key) -> (genomes, state)``,
    ``problem.evaluate(genomes) -> (obj, con)``, ``tell(state, genomes, obj, con) ->
    state``."""
    single = not hasattr(algo, "num_objectives")  # single-objective algorithms take fitness [P]

    def ask(state, key):
        return algo.ask(key, state)

    def tell(state, genomes, obj, con):
        fit = sanitize(problem.to_minimization(obj))
        return algo.tell(state, genomes, fit[:, 0] if single else fit, con)

    return ask, problem.evaluate, tell


def make_step(algo: Algorithm, problem: Problem,
              hv_ref: Sequence[float] | None = None) -> Callable[[Any, jax.Array], tuple]:
    """Single-replicate generation: ``step(state, key) -> (state, metrics, batch)``, the
    metrics (best, median, feasible fraction, hypervolume if ``hv_ref``) computed in JAX.
    (The driver records the same metrics on the host instead.)"""
    ask, evaluate, tell = _phases(algo, problem)
    m = problem.num_objectives
    ref = None if hv_ref is None else problem.to_minimization(jnp.asarray(hv_ref, jnp.float32))

    def step(state, key):
        genomes, state = ask(state, key)
        obj, con = evaluate(genomes)
        state = tell(state, genomes, obj, con)
        return state, _metrics_jax(problem, state.fitness.reshape(-1, m), state.cv, ref), (genomes, obj, con)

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


def _pad(tree):
    """One spare row on the replicate axis (see :func:`_each_replicate`)."""
    return jax.tree_util.tree_map(lambda a: jnp.concatenate([a, jnp.zeros((1,) + a.shape[1:], a.dtype)]), tree)


def _unpad(tree, r, axis=0):
    return jax.tree_util.tree_map(lambda a: jax.lax.slice_in_dim(a, 0, r, axis=axis), tree)


def _like(tree, drop_lead=0):
    return jax.tree_util.tree_map(lambda a: jax.ShapeDtypeStruct(a.shape[drop_lead:], a.dtype), tree)


def _each_replicate(f, n, *xs, out_like=None):
    """``f`` applied to row i < ``n`` of each pytree in ``xs`` (leading axis R + 1),
    outputs stacked likewise. The replicates run in a ``while_loop`` whose trip count ``n``
    (= R) is a run-time value, over buffers with one spare row that is never computed, so
    the body -- one replicate's computation -- is the same program whatever R is (a
    static-length loop of 1 would be inlined by XLA, a dynamic index into an axis of size
    1 is known to be 0 and dropped, and ``vmap`` specialises the batch size: each changed
    how XLA compiled the body, and so the last bits, e.g. NSGA-II on ZDT1 from
    generation 0). ``out_like``: the shapes of one output of ``f`` if known (saves a
    trace of ``f``)."""
    rows = jax.tree_util.tree_leaves(xs)[0].shape[0]
    take = lambda i: jax.tree_util.tree_map(lambda a: jax.lax.dynamic_index_in_dim(a, i, keepdims=False), xs)
    out0 = _zeros(jax.eval_shape(f, *_like(xs, 1)) if out_like is None else out_like, (rows,))

    def body(i, out):
        return jax.tree_util.tree_map(lambda o, v: jax.lax.dynamic_update_index_in_dim(o, v, i, 0), out, f(*take(i)))

    return jax.lax.fori_loop(0, n, body, out0)


@functools.lru_cache(maxsize=32)
def _generation(algo, problem):
    """``(step, ask, evaluate, tell)`` over replicates.

    ``step(states, keys, n) -> (states, (fitness, cv), batch)`` works on padded arrays
    (R + 1 rows, :func:`_pad`; ``keys`` [R + 1, 2] are the generation's keys, see
    :func:`_generation_keys`); ``ask(states, keys, n) -> (genomes, states)``,
    ``evaluate(genomes) -> (obj, con)`` and ``tell(states, genomes, obj, con, n) ->
    (states, (fitness, cv), batch)`` on plain ones (R rows). A pure-JAX problem is
    evaluated inside each replicate's body (``ask`` / ``tell`` are then None); one that
    calls the host is evaluated on all replicates' genomes in one batch."""
    ask1, evaluate1, tell1 = _phases(algo, problem)
    evaluate = jax.vmap(evaluate1)
    p, m = algo.population_size, problem.num_objectives
    probe = jnp.zeros((1, p, problem.num_dims), jnp.float32)
    f32 = lambda *shape: jax.ShapeDtypeStruct(shape, jnp.float32)
    batch_like = (f32(p, problem.num_dims), f32(p, m), f32(p, problem.num_constraints))

    def out(state, genomes, obj, con):
        return state, (state.fitness, state.cv), (genomes, obj, con)

    def out_like(states):  # shapes of one replicate's ``out`` (the state keeps its own)
        st = _like(states, 1)
        return st, (st.fitness, st.cv), batch_like

    def ask_p(states, keys, n):
        return _each_replicate(ask1, n, states, keys, out_like=(batch_like[0], _like(states, 1)))

    def tell_p(states, genomes, obj, con, n):
        return _each_replicate(lambda st, x, o, c: out(tell1(st, x, o, c), x, o, c), n, states, genomes, obj, con,
                               out_like=out_like(states))

    if not _calls_host(evaluate, probe):
        def step1(state, key):
            genomes, state = ask1(state, key)
            obj, con = evaluate1(genomes)
            return out(tell1(state, genomes, obj, con), genomes, obj, con)

        def step(states, keys, n):
            return _each_replicate(step1, n, states, keys, out_like=out_like(states))

        step.out_like = out_like
        return step, None, evaluate, None

    def step(states, keys, n):
        r = keys.shape[0] - 1
        genomes, states = ask_p(states, keys, n)
        obj, con = _pad(evaluate(_unpad(genomes, r)))
        return tell_p(states, genomes, obj, con, n)

    step.out_like = out_like

    def ask(states, keys, n):
        return _unpad(ask_p(*_pad((states, keys)), n), keys.shape[0])

    def tell(states, genomes, obj, con, n):
        return _unpad(tell_p(*_pad((states, genomes, obj, con)), n), genomes.shape[0])

    return step, ask, evaluate, tell


def _zeros(shapes, lead=()):
    return jax.tree_util.tree_map(lambda sd: jnp.zeros(tuple(lead) + sd.shape, sd.dtype), shapes)


def _over_generations(step, history_all: bool):
    """``chunk(states, keys, n_gens, n) -> (states, (fitness, cv) [len(keys), R, ...],
    batches [len(keys), R, ...] or None, last batch)``: the generations of ``keys[:n_gens]``
    (``[G, R, 2]``, :func:`_generation_keys`) in a ``while_loop`` with a run-time trip
    count (arrays padded once, outside it).
    :func:`run` calls it with one generation, :func:`run_scan` with all of them: the step
    then sits at the same loop depth, with the same outputs alive, in both (XLA compiled a
    step nested in a loop differently from a top-level one -- it kept a loop-invariant
    array constant as a value and so skipped a constant fold -- and dropping the unused
    batch output changed how it fused the objective; either changed the last bits)."""

    def chunk(states, keys, n_gens, n):
        g_cap, r = keys.shape[:2]
        states = _pad(states)
        keys = jnp.concatenate([keys, jnp.zeros((g_cap, 1) + keys.shape[2:], keys.dtype)], axis=1)
        _, met_like, batch_like = step.out_like(states)  # one replicate's
        rows = r + 1
        init = (states, _zeros(batch_like, (rows,)), _zeros(met_like, (g_cap, rows)),
                _zeros(batch_like, (g_cap, rows)) if history_all else None)

        def body(i, carry):
            st, _, mets, hist = carry
            st, met, batch = step(st, keys[i], n)
            put = lambda buf, v: jax.lax.dynamic_update_index_in_dim(buf, v, i, 0)
            mets = jax.tree_util.tree_map(put, mets, met)
            if history_all:
                hist = jax.tree_util.tree_map(put, hist, batch)
            return st, batch, mets, hist

        states, last, mets, hist = jax.lax.fori_loop(0, n_gens, body, init)
        return _unpad(states, r), _unpad(mets, r, 1), (None if hist is None else _unpad(hist, r, 1)), _unpad(last, r)

    return chunk


def _once(f):
    """``f(*args)`` inside a ``while_loop`` of one run-time iteration (``one`` = 1): the
    split step's ask and tell then sit at the loop depth they have inside
    :func:`run_scan`'s loop over generations."""

    def g(*args, one):
        out0 = _zeros(jax.eval_shape(f, *args))
        return jax.lax.fori_loop(0, one, lambda i, _: f(*args), out0)

    return g


@functools.lru_cache(maxsize=32)
def _compiled_step(algo, problem, hv_ref=None):
    """Jitted step over replicates, ``vstep(states, keys) -> (states, (fitness, cv),
    batch)`` with the generation's keys ``[R, 2]`` (:func:`_generation_keys`), cached so
    repeated runs reuse the compilation (``hv_ref`` is unused: the hypervolume is recorded
    on the host).

    A pure-JAX problem runs as one fused computation. A problem that calls the host (a
    ``pure_callback`` simulator) runs as three: ask, evaluate (all replicates' genomes in
    one batch), tell. Measured on 2 cores (``benchmarks/devices.py``): inside the fused
    step the simulator callback used one core (process CPU / wall 1.00) however many
    devices it split the swims over; split, the same NSGA-II generation on Table 5.1 swims
    used 1.46 and ran 1.29x faster."""
    _, ask, evaluate, tell = _generation(algo, problem)
    one = np.int32(1)
    if ask is None:  # pure JAX: one fused computation
        chunk = _compiled_scan(algo, problem, False)

        def vstep(states, keys):  # host-side arguments: no eager device ops per generation
            states, summary, _, batch = chunk(states, keys[None], np.int32(1), np.int32(keys.shape[0]))
            return states, tuple(np.asarray(a)[0] for a in summary), batch

        return vstep
    jask, jevaluate, jtell = jax.jit(_once(ask)), jax.jit(evaluate), jax.jit(_once(tell))

    def vstep(states, keys):
        n = np.int32(keys.shape[0])
        genomes, states = jask(states, keys, n, one=one)
        return jtell(states, genomes, *jevaluate(genomes), n, one=one)

    return vstep


@functools.lru_cache(maxsize=32)
def _compiled_scan(algo, problem, history_all):
    """Jitted ``chunk(states, keys, n_gens, n)`` of :func:`_over_generations`
    (the whole run of :func:`run_scan`; one generation of :func:`run` for a pure-JAX
    problem)."""
    return jax.jit(_over_generations(_generation(algo, problem)[0], history_all),
                   compiler_options=_fused_compiler_options())


#: XLA options of the fused generation of a pure-JAX problem (on CPU). XLA's older loop
#: emitters compile the NSGA-II / ZDT1 generation in 2.1 s instead of 2.9 and run it in
#: 1.9 ms instead of 2.4 (idle, 2 cores; benchmarks/search_vs_pymoo.py). Results are
#: deterministic either way but not the same bits (as with any change of compiled code). For
#: a JAX-path simulator inside the objective the trade reverses (compile 20 % faster, run
#: 15-20 % slower): set this to ``{}`` before the first run to compile with XLA's defaults.
FUSED_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


@functools.lru_cache(maxsize=1)
def _fused_compiler_options():
    """:data:`FUSED_COMPILER_OPTIONS` on CPU if this XLA knows them (tried on a trivial
    function once per process), else None."""
    if not FUSED_COMPILER_OPTIONS or jax.default_backend() != "cpu":
        return None
    try:
        jax.jit(lambda x: x + 1, compiler_options=FUSED_COMPILER_OPTIONS).lower(np.float32(0)).compile()
    except Exception:
        return None
    return dict(FUSED_COMPILER_OPTIONS)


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


def _fingerprint(algo, problem, r, identity=""):
    """The run's checkpoint fingerprint parts (joined: the string checkpoints held before)."""
    parts = dict(algorithm=repr(algo), problem=problem.name, dimensions=str(problem.num_dims), replicates=f"R={r}")
    return parts | ({"identity": identity} if identity else {})


def _generation_keys(run_keys, generations):
    """``[G, R, 2]`` keys of the given generations: generation g of replicate r uses
    ``fold_in(run_keys[r], g)`` (computed on the host: :mod:`.prng`)."""
    g = np.asarray(generations, np.uint32)
    return prng.fold_in(np.asarray(run_keys)[None], g[:, None])


@functools.lru_cache(maxsize=32)
def _compiled_init(algo, with_params: bool):
    """Jitted ``(init_keys, params) -> states``, cached per algorithm (a new ``jax.jit``
    per call recompiled ``init`` every run: 0.5-1.6 s). ``vmap`` is exact here: an initial
    state is random bits and constants, no float arithmetic that XLA could compile
    differently for another R."""

    def init(init_keys, params):
        states = jax.vmap(lambda k: algo.init(k, params) if with_params else algo.init(k))(init_keys)
        # strong types: Python-float hyper-parameters would come out weakly typed, the step's
        # outputs are not, and the step would compile a second time for its own output
        return jax.tree_util.tree_map(lambda a: jax.lax.convert_element_type(a, a.dtype), states)

    return jax.jit(init)


def _init_states(algo, raw_keys, params, problem=None, num_generations=None):
    """``(states, run_keys)``: replicate r starts from ``algo.init(fold_in(raw_keys[r],
    0))`` and runs on ``fold_in(raw_keys[r], 1)`` (for threefry keys the same as the two
    halves of ``split(raw_keys[r])``). Given the ``problem`` of a pure-JAX run, the
    generation chunk (:func:`_compiled_scan`, for ``num_generations`` in one call, else
    one) is compiled in a second thread meanwhile, so the cold first call's two XLA
    compilations run side by side."""
    raw_keys = np.asarray(raw_keys)
    init_keys, run_keys = prng.fold_in(raw_keys, 0), prng.fold_in(raw_keys, 1)
    init = _compiled_init(algo, params is not None)
    worker = None
    if problem is not None and _generation(algo, problem)[1] is None:
        g = 1 if num_generations is None else num_generations
        args = (jax.eval_shape(init, init_keys, params), np.zeros((g,) + run_keys.shape, run_keys.dtype),
                np.int32(g), np.int32(raw_keys.shape[0]))
        worker = threading.Thread(target=_compile_quietly, args=(_compiled_scan(algo, problem, False), args),
                                  daemon=True)
        worker.start()
    states = init(init_keys, params)
    if worker is not None:
        worker.join()
    return states, run_keys


def _compile_quietly(jitted, args):
    """``jitted.lower(*args).compile()``, which fills the compilation cache that the later
    call of ``jitted`` finds; an error is left for that call to raise."""
    with contextlib.suppress(Exception):  # the real call raises it, with its traceback
        jitted.lower(*args).compile()


def run(
    algo: Algorithm,
    problem: Problem,
    key: jax.Array,
    num_generations: int,
    num_replicates: int = 1,
    *,
    params: Any = None,
    history: str | int | Sequence[int] | None = None,
    hv_ref: Sequence[float] | None = None,
    checkpoint_path: str | None = None,
    checkpoint_every: int | None = None,
    resume: bool = True,
    identity: str = "",
    progress: bool = True,
) -> RunResult:
    """Run ``num_generations`` generations (the first evaluates the initial population)
    of ``num_replicates`` replicates. ``key`` is one key (split into replicates) or
    ``[R, 2]`` replicate keys. ``history``: None, ``"all"``, every n-th generation (int)
    or a list of generations whose evaluated individuals are kept. With
    ``checkpoint_path`` the run is saved every ``checkpoint_every`` generations and at the
    end, and (``resume=True``) continued from an existing checkpoint -- only one of the same
    algorithm, problem, replicates, keys and ``identity`` (what else the run depends on, e.g.
    the model's revision and settings), else ``CheckpointError`` (:mod:`.checkpoint`)."""
    from tqdm.auto import tqdm

    g_total = check_int("num_generations", num_generations, 1)
    r = check_int("num_replicates", num_replicates, 1)
    if checkpoint_every is not None:
        check_int("checkpoint_every", checkpoint_every, 1)
    _check(algo, problem, hv_ref)
    raw = _raw_keys(key, r)
    states, run_keys = _init_states(algo, raw, params, problem)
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
    fp = _fingerprint(algo, problem, r, identity)
    g0 = 0
    if checkpoint_path and resume and os.path.exists(checkpoint_path):
        states, g0, saved = restore(checkpoint_path, states, fp, run_keys)
        g0 = min(g0, g_total)
        for k, v in saved.items():
            if k in recs:
                recs[k][: min(len(v), g_total)] = v[:g_total]
            elif k.startswith("hist_") and k[5:] in hist:
                for i, g in enumerate(saved["hist_generations"]):
                    if g in slot:
                        hist[k[5:]][slot[g]] = v[i]

    vstep = _compiled_step(algo, problem)
    hv_key = _hv_key(hv_ref)

    def checkpoint(g_done):
        done = hgens[hgens < g_done]
        extra = {k: v[:g_done] for k, v in recs.items()}
        extra["hist_generations"] = done
        for k, v in hist.items():
            extra[f"hist_{k}"] = v[: len(done)]
        save_checkpoint(checkpoint_path, states, g_done, run_keys, extra, fp)

    bar = tqdm(range(g0, g_total), total=g_total, initial=g0, disable=not progress, desc=f"{type(algo).__name__}/{problem.name}")
    gen_keys = _generation_keys(run_keys, np.arange(g0, g_total))
    for g in bar:
        states, (fit, cv), batch = vstep(states, gen_keys[g - g0])
        for k, v in _metrics(problem, fit, cv, hv_key).items():
            recs[k][g] = v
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
        problem=problem,
    )


def run_scan(algo: Algorithm, problem: Problem, key: jax.Array, num_generations: int, num_replicates: int = 1, *,
             params: Any = None, hv_ref: Sequence[float] | None = None, history_all: bool = False) -> RunResult:
    """Whole run as one jitted loop over generations (replicates in turn inside each
    generation, as in :func:`run`). Same keys and generation function as :func:`run`,
    hence bit-identical results (compiled once per number of generations).
    ``history_all`` keeps every evaluated individual."""
    g_total = check_int("num_generations", num_generations, 1)
    r = check_int("num_replicates", num_replicates, 1)
    _check(algo, problem, hv_ref)
    states, run_keys = _init_states(algo, _raw_keys(key, r), params, None if history_all else problem, g_total)
    whole = _compiled_scan(algo, problem, bool(history_all))
    states, (fit, cv), batch, _ = whole(states, _generation_keys(run_keys, np.arange(g_total)), np.int32(g_total),
                                        np.int32(r))
    met = _metrics(problem, fit, cv, _hv_key(hv_ref))  # [G, R, ...]
    hist = [np.asarray(b) for b in batch] if history_all else [None] * 3  # [G, R, ...]
    return RunResult(
        best=met["best"],
        median=met["median"],
        feasible_fraction=met["feasible_fraction"],
        hypervolume=met.get("hypervolume"),
        history_generations=np.arange(g_total) if history_all else np.zeros(0, int),
        history_genomes=hist[0],
        history_objectives=hist[1],
        history_constraints=hist[2],
        state=states,
        num_generations=g_total,
        problem=problem,
    )


def _hv_key(hv_ref):
    return None if hv_ref is None else tuple(map(float, np.atleast_1d(hv_ref)))
