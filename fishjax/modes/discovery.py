"""The Mode Discovery Algorithm (dissertation section 7.2.4, Fig. 7.5) with pluggable
scenario selection (boundary, section 7.3.1; volume, section 7.3.3).

    S = {base scenario}
    repeat ``iterations`` times:
        (from the second iteration) add one scenario to S, chosen by the selection method
        evolve the controller genes for ``generations`` DE/best/2/bin generations,
        fitness = mean over S (or a random subset of ``max_scenarios``) of the tracking cost

The pieces are plain functions and small objects, so other robot, scenario or controller
families plug in: ``space`` (a ``ScenarioSpace``), ``cost(genes [M, D], rows [M, k]) -> [M]``
(NaN = diverged, the worst fitness), ``feasible(rows [n, k]) -> bool [n]``. The chapter-7
instances are ``Chapter7Tracking`` and ``fin_feasibility``.

All replicate runs advance together: each generation's (run, member, scenario) triples are
one ``cost`` call. When S changes, the population is re-scored on the new S before the next
generation (fitness values on different sets are not comparable). Run r uses only keys and
NumPy generators derived from ``fold_in(key, r)``, so it is the same whatever the number of
runs; a checkpoint (``checkpoint=path``, ``fishjax.search.checkpoint``) is written after every
generation and a run resumed from it continues bit-identically.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from ..control.mfac import decode_ch7, mfac_init
from ..control.references import FourSegment, four_segment_reference
from ..loops.speed import track
from ..search import DE
from ..search.checkpoint import CheckpointError, legacy, reprs, restore, save_checkpoint
from ..units import CM
from .feasibility import SEGMENTS, loop_amplitude, scenario_feasibility
from .space import CHAPTER7, ScenarioSpace, contiguous_span, reference_args

FULL_SCALE = 20.0 * CM  # m/s: MAE in % is 100 x MAE / 20 cm/s (Table 7.3's top reference speed)


def scenario_reference(t, args: FourSegment):
    """r(t) [m/s] of a chapter-7 reference (``args`` from ``reference_args``)."""
    return four_segment_reference(args, t)


def repeated_reference(t, args):
    """The same reference restarted every 60 s (the 120 s damage run of Fig. 7.9)."""
    return scenario_reference(jnp.mod(t, 60.0), args)


@dataclass(frozen=True)
class Chapter7Tracking:
    """Cost of chapter-7 MFAC genes (``decode_ch7``, Table 7.1) on chapter-7 scenarios: the
    mean |r - y| (m/s) of a ``duration`` s closed speed loop on ``robots.chapter7_fish`` with
    the scenario's fin and reference (NCO at ``feasibility.loop_amplitude()``, tail frequency 0-3.5 Hz, RK4 at ``dt``).
    Every controller starts from the initial weights of ``weight_seed`` (``mfac_init``).
    With ``amplitude_range`` (low, high) rad, a tenth gene in [0, 1] sets each controller's
    NCO amplitude (a new gait, as the recovery loop may evolve) instead of ``amplitude``."""

    weight_seed: int = 0
    duration: float = 60.0
    dt: float = 2e-3
    n_segments: int = SEGMENTS
    amplitude: float | None = None  # rad; None: feasibility.loop_amplitude()
    backend: str | None = None
    amplitude_range: tuple | None = None

    @property
    def num_dims(self) -> int:
        """Genes per controller: Table 7.1's 9 (+ the amplitude gene with ``amplitude_range``)."""
        return 9 if self.amplitude_range is None else 10

    def run(self, genes, rows, *, fish_after_rows=None, switch_time=math.inf, freeze_after_switch=False,
            reference=scenario_reference, duration=None, **track_kw):
        """``track`` output for controllers ``genes`` [M, 9] on scenario ``rows`` [M, 8]; from
        ``switch_time`` s on the fin of ``fish_after_rows`` (damage) and, with
        ``freeze_after_switch``, eta = 0 (the MFAC stops learning: a non-adaptive contrast)."""
        from .. import robots

        genes = jnp.asarray(np.asarray(genes, float), jnp.result_type(float))
        if genes.ndim != 2 or genes.shape[1] != self.num_dims:
            raise ValueError(f"genes must have shape [M, {self.num_dims}] for this cost, got {genes.shape}")
        amplitude = loop_amplitude() if self.amplitude is None else self.amplitude
        if self.amplitude_range is not None:
            lo, hi = self.amplitude_range
            amplitude, genes = lo + (hi - lo) * jnp.clip(genes[:, 9], 0.0, 1.0), genes[:, :9]
        rows = CHAPTER7.check(rows)
        fish = lambda r: robots.chapter7_fish(*(jnp.asarray(r[:, j]) for j in range(3)), self.n_segments)
        params = decode_ch7(genes)
        key = jax.random.key(self.weight_seed)
        state = jax.vmap(lambda p: mfac_init(key, p))(params)
        after = None if fish_after_rows is None else fish(CHAPTER7.check(fish_after_rows))
        frozen = params.replace(eta=jnp.zeros_like(params.eta)) if freeze_after_switch else None
        return track(fish(rows), params, state, reference, self.duration if duration is None else duration,
                     reference_args=FourSegment(*(jnp.asarray(c) for c in reference_args(rows).T)), fish_after=after,
                     controller_params_after=frozen, switch_time=switch_time,
                     amplitude=amplitude, dt=self.dt, backend=self.backend, **track_kw)

    def __call__(self, genes, rows):
        """MAE [M] m/s (NaN where the loop diverged)."""
        out = self.run(genes, rows, record_dt=self.duration)
        return np.where(np.asarray(out["feasible"]), np.asarray(out["mae"], float), np.nan)


# ------------------------------------------------------------------------ selection methods


@dataclass(frozen=True)
class BoundarySelection:
    """Section 7.3.1: add the pre-computed boundary scenarios (``boundary_scenarios``) one per
    iteration in a random order (all in use after len(scenarios) iterations)."""

    scenarios: np.ndarray  # [m, k], the base excluded
    name: str = "boundary"

    def select(self, rng, space, current, best_genes, cost, feasible):
        used = {tuple(np.round(r, 12)) for r in current}
        left = [r for r in np.asarray(self.scenarios, float) if tuple(np.round(r, 12)) not in used]
        if not left:
            return None, np.zeros((0, len(space.names))), np.zeros(0, bool)
        return left[int(rng.integers(len(left)))], np.zeros((0, len(space.names))), np.zeros(0, bool)


@dataclass(frozen=True)
class VolumeSelection:
    """Section 7.3.3: draw ``candidates`` random scenarios from the space, keep the feasible
    ones and add the one the current best controller handles worst (largest cost). Every
    candidate is recorded as tested (the mode is built from them)."""

    candidates: int = 25
    name: str = "volume"

    def select(self, rng, space, current, best_genes, cost, feasible):
        cand = space.sample(rng, self.candidates)
        ok = np.asarray(feasible(cand), bool)
        if not ok.any():
            return None, cand, ok
        c = cost(np.repeat(np.asarray(best_genes)[None], ok.sum(), 0), cand[ok])
        c = np.where(np.isfinite(c), c, np.inf)  # a diverged loop is the hardest case
        return cand[ok][int(np.argmax(c))], cand, ok


def boundary_scenarios(space: ScenarioSpace, feasible, steps: dict, keep_aspect=("length", "depth")):
    """Section 7.3.1: from the base, step one fin parameter at a time (``steps`` {name: step})
    down and up to the first infeasible value; while ``length`` shrinks below 3 x the base
    depth, the depth follows (length / 3), as in Table 7.2 (6.0 x 2.0 cm). One ``feasible``
    call for all axes. Returns dict(limits {name: (lo, hi)}, scenarios [m, k] (base first,
    then the distinct min / max scenarios), names [m], axes {name: (values, feasible)},
    tested [n, k] and tested_feasible [n] (every row tried))."""
    base = np.asarray(space.base, float)
    grids, spans = [], {}
    for name, step in steps.items():
        g = space.axis(name, step)
        if name == "length" and "depth" in space.names and keep_aspect:
            jd = space.index("depth")
            g[:, jd] = np.minimum(g[:, jd], g[:, space.index("length")] / 3.0)
        spans[name] = (len(np.concatenate(grids)) if grids else 0, len(g))
        grids.append(g)
    rows = np.concatenate(grids)
    ok = np.asarray(feasible(rows), bool)
    limits, out, names, axes = {}, [base], ["base"], {}
    for name, (s, m) in spans.items():
        j = space.index(name)
        g, f = rows[s:s + m], ok[s:s + m]
        b = int(np.argmin(np.abs(g[:, j] - base[j])))
        axes[name] = (g[:, j], f)
        if not f[b]:
            raise ValueError(f"the base scenario is infeasible along {name}: boundary selection needs a feasible base")
        lo, hi = contiguous_span(f, b)
        limits[name] = (float(g[lo, j]), float(g[hi, j]))
        for i, tag in ((lo, "min"), (hi, "max")):
            if i != b:
                out.append(g[i])
                names.append(f"{name}_{tag}")
    return dict(limits=limits, scenarios=np.asarray(out), names=names, axes=axes, tested=rows, tested_feasible=ok)


# ------------------------------------------------------------------------ the algorithm


def _run_key(key, r):
    return jax.random.fold_in(key, r)


def _rng(key, r, it, purpose):
    data = np.asarray(jax.random.key_data(jax.random.fold_in(jax.random.fold_in(_run_key(key, r), 1000 + it),
                                                             purpose)))
    return np.random.default_rng(data.astype(np.uint64).tolist())


@dataclass
class Discovery:
    """Result of ``discover``: per run the final DE state, the scenario sets and every tested
    scenario; ``best_genes`` [R, D] and ``best_cost`` [R] on each run's final set."""

    best_genes: np.ndarray
    best_cost: np.ndarray
    scenario_sets: list  # R arrays [s_r, k]
    tested: list  # R arrays [t_r, k]
    tested_feasible: list  # R bool arrays [t_r]
    best_per_generation: np.ndarray  # [G_total, R] best cost of the population on the current set
    selection: str
    info: dict = field(default_factory=dict)

    def mode(self, space: ScenarioSpace, weight_seed=None, tested=None, tested_feasible=None):
        """The discovered mode: every run's tested scenarios and scenario set (feasible by
        construction), plus ``tested`` rows, with the best run's controller."""
        from .mode import Mode

        b = int(np.nanargmin(self.best_cost))
        extra = [] if tested is None else [np.asarray(tested, float)]
        extra_ok = [] if tested is None else [np.asarray(tested_feasible, bool)]
        rows = np.concatenate(extra + self.tested + self.scenario_sets)
        ok = np.concatenate(extra_ok + self.tested_feasible + [np.ones(len(s), bool) for s in self.scenario_sets])
        return Mode(space, rows, ok, self.best_genes[b], weight_seed,
                    info=dict(selection=self.selection, best_run=b, best_cost=float(self.best_cost[b]), **self.info))


def discover(key, *, space: ScenarioSpace, selection, cost, feasible=None, num_dims: int = 9,
             population: int = 90, iterations: int = 10, generations: int = 10, runs: int = 1,
             max_scenarios: int | None = None, differential_weight=0.8, crossover_rate=0.7,
             checkpoint: str | None = None, identity: str = "", progress: bool = False) -> Discovery:
    """Run the Mode Discovery Algorithm ``runs`` times (module docstring). ``feasible``
    defaults to the chapter-7 fin test on ``space``; ``max_scenarios``: at most this many
    scenarios of S (a random subset per iteration) in each fitness evaluation (volume
    selection: 5). A ``checkpoint`` is resumed only by a run of the same settings, key and
    ``identity`` (what else the run depends on, e.g. the model's revision and settings; more
    ``iterations`` may extend it), else ``CheckpointError``."""
    from tqdm.auto import tqdm

    if feasible is None:
        feasible = lambda rows: scenario_feasibility(space, rows)["feasible"]
    algo = DE(population, num_dims)
    params = algo.default_params(differential_weight, crossover_rate)
    ask, tell = jax.jit(algo.ask), jax.jit(algo.tell)
    R, k = runs, len(space.names)
    base = np.asarray(space.base, float)[None]
    st = dict(it=0, gen=0, sets=[base.copy() for _ in range(R)], tested=[np.zeros((0, k)) for _ in range(R)],
              tested_ok=[np.zeros(0, bool) for _ in range(R)], history=[], subsets=None,
              states=[algo.init(jax.random.fold_in(_run_key(key, r), 0), params) for r in range(R)])
    fingerprint = _fingerprint(reprs(selection), reprs(cost), population, generations, runs, max_scenarios, num_dims,
                               differential_weight, crossover_rate, space.names, identity)
    run_keys = np.asarray(jax.random.key_data(key))
    if checkpoint and os.path.exists(checkpoint):
        st = _restore(checkpoint, st, fingerprint, run_keys, generations)

    def fitness(genomes, subsets):
        """Mean cost of each run's genomes [P, D] over its subset [s_r, k]: one cost call."""
        n = [len(sub) for sub in subsets]  # members ordered (run, member, scenario)
        rr = np.repeat(np.arange(R), [population * k for k in n])
        pp = np.concatenate([np.repeat(np.arange(population), k) for k in n])
        genes = np.concatenate([np.asarray(x, float)[np.repeat(np.arange(population), k)] for x, k in zip(genomes, n)])
        rows = np.concatenate([sub[np.tile(np.arange(k), population)] for sub, k in zip(subsets, n)])
        c = np.asarray(cost(genes, rows), float)
        c = np.where(np.isfinite(c), c, np.nan)
        out = np.zeros((R, population))
        np.add.at(out, (rr, pp), c)  # NaN (diverged) anywhere -> NaN -> the worst fitness
        return out / np.asarray([len(s) for s in subsets])[:, None]

    def subsets_for(it):
        out = []
        for r, s in enumerate(st["sets"]):
            if max_scenarios is not None and len(s) > max_scenarios:
                pick = _rng(key, r, it, 2).choice(len(s), max_scenarios, replace=False)
                s = s[np.sort(pick)]
            out.append(s)
        return out

    total = iterations * generations
    bar = tqdm(total=total, initial=st["it"] * generations + st["gen"], disable=not progress,
               desc=f"mode discovery ({selection.name}, {R} runs)")
    while st["it"] < iterations:
        it = st["it"]
        if st["gen"] == 0:
            if it > 0:  # grow S, then re-score the population on the new set
                for r in range(R):
                    s_r = st["states"][r]
                    best = np.asarray(s_r.population[int(np.nanargmin(np.asarray(s_r.fitness)))])
                    new, tested, ok = selection.select(_rng(key, r, it, 1), space, st["sets"][r], best, cost, feasible)
                    st["tested"][r] = np.concatenate([st["tested"][r], tested])
                    st["tested_ok"][r] = np.concatenate([st["tested_ok"][r], ok])
                    if new is not None:
                        st["sets"][r] = np.concatenate([st["sets"][r], np.asarray(new)[None]])
            st["subsets"] = subsets_for(it)
            if it > 0:
                f = fitness([s.population for s in st["states"]], st["subsets"])
                st["states"] = [_rescore(s, f[r]) for r, s in enumerate(st["states"])]
        keys = [jax.random.fold_in(_run_key(key, r), 1 + it * generations + st["gen"]) for r in range(R)]
        asked = [ask(kk, s)[0] for kk, s in zip(keys, st["states"])]
        f = fitness(asked, st["subsets"])
        st["states"] = [tell(s, a, jnp.asarray(f[r], jnp.float32)) for r, (s, a) in enumerate(zip(st["states"], asked))]
        st["history"].append([float(np.nanmin(np.where(np.isfinite(np.asarray(s.fitness)), s.fitness, np.nan)))
                              if np.isfinite(np.asarray(s.fitness)).any() else np.nan for s in st["states"]])
        st["gen"] += 1
        if st["gen"] == generations:
            st["it"], st["gen"] = it + 1, 0
        if checkpoint:
            _save(checkpoint, st, generations, fingerprint, run_keys)
        bar.update(1)
    bar.close()
    best_idx = [int(np.argmin(np.where(np.isfinite(np.asarray(s.fitness)), s.fitness, np.inf))) for s in st["states"]]
    return Discovery(
        best_genes=np.stack([np.asarray(s.population[i], float) for s, i in zip(st["states"], best_idx)]),
        best_cost=np.asarray([float(s.fitness[i]) for s, i in zip(st["states"], best_idx)]),
        scenario_sets=st["sets"], tested=st["tested"], tested_feasible=st["tested_ok"],
        best_per_generation=np.asarray(st["history"], float), selection=selection.name,
        info=dict(population=population, iterations=iterations, generations=generations, runs=R,
                  max_scenarios=max_scenarios))


def _rescore(state, fitness):
    """The population's fitness on a new scenario set; the best-ever is reset to this set."""
    f = jnp.asarray(np.where(np.isfinite(fitness), fitness, np.inf), jnp.float32)
    i = int(jnp.argmin(f))
    return state.replace(fitness=f, cv=jnp.zeros_like(f), best_genome=state.population[i], best_fitness=f[i],
                         best_cv=jnp.zeros((), jnp.float32))


def _fingerprint(selection, cost, population, generations, runs, max_scenarios, num_dims, differential_weight,
                 crossover_rate, space_names, identity) -> dict:
    """Checkpoint fingerprint parts of a run (``selection`` / ``cost``: their accepted spellings)."""
    return dict(selection=selection, cost=cost, population=str(population), generations=str(generations),
                runs=str(runs), max_scenarios=str(max_scenarios), num_dims=str(num_dims),
                differential_weight=repr(float(differential_weight)), crossover_rate=repr(float(crossover_rate)),
                space=repr(list(space_names)), identity=identity)


def migrate_legacy(path: str | os.PathLike, identity: str = "") -> bool:
    """Rewrite in place the mode-discovery checkpoint at ``path`` in the format of fishjax 0.8 and
    earlier (``meta`` JSON with its settings and key; ``state_<j>``, each DE state leaf stacked over
    the runs; the scenario sets, tested scenarios, subsets and history) into
    ``fishjax.search.checkpoint``'s, stamped with the settings and key it recorded and
    ``identity``: what :func:`discover` with those settings and ``identity`` resumes. The arrays
    are kept as written. False (untouched) if it is in that format already;
    ``CheckpointError`` if it is neither. Whether the run may be stamped (on the current model,
    with these settings) is the caller's to know (``fishjax.reproduce.migrate``)."""
    z = legacy(path)
    if z is None:
        return False
    try:
        meta = json.loads(str(z["meta"]))
        s = meta["settings"]
        R, generations = int(s["runs"]), int(s["generations"])
        algo = DE(int(s["population"]), int(s["num_dims"]))
        like = algo.init(jax.random.key(0), algo.default_params(s["differential_weight"], s["crossover_rate"]))
        leaves, treedef = jax.tree.flatten(like)
        stacked = [z[f"state_{j}"] for j in range(len(leaves))]
        rec = {name: z[name] for name in ("sets", "sets_n", "tested", "tested_n", "tested_ok", "tested_ok_n",
                                          "history", "subsets")}
        rec["subsets_n"] = np.asarray(meta["n_subsets"], np.int64)
        done, keys = int(meta["it"]) * generations + int(meta["gen"]), np.asarray(s["key"], np.uint32)
        fingerprint = _fingerprint(s["selection"], s["cost"], s["population"], generations, R, s["max_scenarios"],
                                   s["num_dims"], s["differential_weight"], s["crossover_rate"], s["space"], identity)
    except (KeyError, TypeError, ValueError) as e:
        raise CheckpointError(f"checkpoint {path} is not a mode-discovery checkpoint of an older fishjax that recorded "
                              f"its settings ({type(e).__name__}: {e})") from None
    shapes = [(R, *np.shape(x)) for x in leaves]
    if [a.shape for a in stacked] != shapes or any(len(rec[f"{n}_n"]) != R for n in ("sets", "tested", "subsets")):
        raise CheckpointError(f"checkpoint {path} does not hold {R} runs of its settings' DE states (shapes "
                              f"{[a.shape for a in stacked]}, expected {shapes})")
    states = [jax.tree.unflatten(treedef, [a[r] for a in stacked]) for r in range(R)]
    save_checkpoint(path, states, done, keys, rec, fingerprint)
    return True


def _ragged(arrays):
    return np.concatenate(arrays) if arrays else np.zeros((0,)), np.asarray([len(a) for a in arrays])


def _split(flat, counts):
    return list(np.split(flat, np.cumsum(counts)[:-1])) if len(counts) else []


def _save(path, st, generations, fingerprint, run_keys):
    """A checkpoint (``fishjax.search.checkpoint``): the runs' DE states as the state, the
    scenario sets, tested scenarios, subsets and history as records."""
    rec = {}
    for name in ("sets", "tested", "tested_ok", "subsets"):
        rec[name], rec[name + "_n"] = _ragged(st[name])
    rec["history"] = np.asarray(st["history"], float).reshape(len(st["history"]), len(st["states"]))
    save_checkpoint(path, st["states"], st["it"] * generations + st["gen"], run_keys, rec, fingerprint)


def _restore(path, st, fingerprint, run_keys, generations):
    """``st`` continued from the checkpoint at ``path`` (refused unless it is this run's)."""
    states, done, rec = restore(path, st["states"], fingerprint, run_keys)
    k = st["sets"][0].shape[1]
    st = dict(st, states=states, history=rec["history"].tolist(), it=done // generations, gen=done % generations)
    for name in ("sets", "tested", "subsets"):
        st[name] = [x.reshape(-1, k) for x in _split(rec[name], rec[name + "_n"])]
    st["tested_ok"] = [x.astype(bool) for x in _split(rec["tested_ok"], rec["tested_ok_n"])]
    return st
