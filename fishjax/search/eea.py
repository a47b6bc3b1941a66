"""The Estimation-Exploration Algorithm (dissertation section 7.4.2, Fig. 7.11; Bongard &
Lipson) on any :class:`Plant` -- the aquatic robot of ``fishjax.physics.aquatic``
(``AQUATIC``, the default) or the chapter-7 fish (``fishjax.modes.selfmodel.FIN``) -- with the
flipper-position inference of section 7.4.3.

One *round*:

1. exploration -- a GA over actions (``action_population`` x ``action_generations``;
   25 x 25 in the text); an action's fitness is the disagreement among the current model
   hypotheses: the variance over the models of their predicted observations (each
   channel divided by the plant's ``observation_scale``), averaged over channels and samples;
2. the best action is run on the target from a random heading (the target's orientation is
   randomised between actions; the IMU reports it, so models start from it too) and from
   random initial flipper angles; action, heading and response are recorded: an
   *experiment*;
3. estimation -- a GA over models (``model_population`` x ``model_generations``; 25 x 100)
   whose fitness is the mean error (mean squared difference of the observations, each
   channel divided by the plant's ``observation_scale``) reproducing every recorded experiment. The model population carries over between rounds
   and is re-scored when an experiment is added.

Both GAs are ``fishjax.search.GA`` with the text's settings: tournament size 2, crossover
rate 0.75, one mutated gene per genome on average. (The text encodes models as binary
strings; here genes are reals in [0, 1] mapped linearly to ``MODEL_BOUNDS`` / the
``Action`` ranges, with the GA's Gaussian mutation, its 1-D trivial geography and one
elite.)

A plant (:class:`Plant`) says what a model and an action are (named gene bounds), how to
simulate models doing actions, and how many initial-state values an experiment may hide from
the models (the aquatic robot's two flipper angles; none for the fish). Initial flipper
positions, ``positions`` (plants with hidden values only; a plant without them is "known"):

- ``"known"``: the target's initial angles of each experiment are given to the models;
- ``"unknown"``: the models assume both flippers start at 0 rad (horizontal, outward);
- ``"inference"`` (section 7.4.3): as unknown, but every ``inference_every`` estimation
  generations (35 in the text) the estimation pauses and, for every recorded experiment,
  a GA (``inference_population`` x ``inference_generations``, same operators) evolves the
  pair of initial angles that lets the current best model reproduce that experiment best;
  the experiment's assumed angles are replaced by the best pair (the current pair is a
  member of the initial population, so the fit never gets worse) and the model
  population is re-scored.

Pure and resumable: everything a round needs is in :class:`EEAState` (a pytree), every
random draw comes from ``fold_in(state.key, round, ...)``, and ``EEA.run`` checkpoints the
state after every round (``fishjax.search.checkpoint``; a resumed run is bit-identical). All
simulations of a call go to one simulation of a fixed batch (padded; one compilation for a
jittable plant); the host loops over generations (as ``fishjax.modes.discovery`` does).
"""
from __future__ import annotations

import abc
import dataclasses
import functools
import os
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import struct
from .base import SOState
from .checkpoint import CheckpointError, _restore_state, legacy, reprs, restore, save_checkpoint
from .ga import GA
from .operators import check_float, check_int

POSITIONS = ("known", "unknown", "inference")


class Plant(abc.ABC):
    """What the EEA models: a robot family whose models and actions are gene vectors in [0, 1].

    Subclass as a frozen dataclass (instances are hashable: the compiled pieces are cached per
    plant) and set the class attributes ``model_bounds`` / ``action_bounds`` ({name: (low,
    high)}, SI units), ``observation_scale`` (one divisor per observation channel),
    ``n_hidden`` (initial-state values an experiment may hide from the models: angles in rad
    drawn uniformly in [0, 2 pi); 0 for none) and ``jittable`` (``simulate`` is pure JAX and
    may be jitted whole). ``simulate(model_genes [B, Dm], action_genes [B, Da], hidden [B, H],
    headings [B], *, duration, dt, n_samples)`` returns observations [B, n_samples, C], NaN
    where a run diverged.
    """

    model_bounds: dict = {}
    action_bounds: dict = {}
    observation_scale: tuple = ()
    n_hidden: int = 0
    jittable: bool = True

    @abc.abstractmethod
    def decode_model(self, genes):
        """See the class docstring."""

    @abc.abstractmethod
    def encode_model(self, model):
        """See the class docstring."""

    @abc.abstractmethod
    def simulate(self, model_genes, action_genes, hidden, headings, *, duration, dt, n_samples):
        """See the class docstring."""

    def check_clock(self, duration, dt, n_samples):  # noqa: B027  (a hook: a plant without clock limits keeps it)
        """Raise a ``ParameterError`` for a clock the plant cannot simulate."""


def observation_error(predicted, observed, scale):
    """Mean squared difference of observations [..., S, C] in units of ``scale`` (one entry
    per channel: a plant's ``observation_scale``) (dimensionless; NaN where either diverged)."""
    d = (predicted - observed) / jnp.asarray(scale)
    return jnp.mean(d * d, axis=(-2, -1))


def disagreement(predicted, scale):
    """Variance over the models (axis -3) of scaled observations [..., H, S, C], averaged
    over samples and channels (dimensionless)."""
    x = predicted / jnp.asarray(scale)
    return jnp.mean(jnp.var(x, axis=-3), axis=(-2, -1))


@struct.dataclass
class EEAState:
    """Everything a run carries between rounds (E = ``max_experiments``)."""

    key: jax.Array
    round: jax.Array  # [] int32, rounds done = experiments recorded
    models: SOState  # the model GA's population [P, Dm] and its fitness on the experiments
    target: object  # the (damaged) robot being modelled (the plant's model, e.g. a physics.aquatic.Morphology)
    actions: jax.Array  # [E, Da] action genes of each experiment
    headings: jax.Array  # [E] rad, the target's initial yaw
    true_angles: jax.Array  # [E, H] rad, the target's hidden initial values (hidden unless "known")
    assumed_angles: jax.Array  # [E, H] rad, the initial values the models use
    observed: jax.Array  # [E, S, C] the target's recorded observations
    best_error: jax.Array  # [E] best model's error on the recorded experiments after each round
    best_model: jax.Array  # [E, Dm] that model's genes


@dataclass(frozen=True)
class EEA:
    """Settings of one EEA run (defaults: the text's sizes); see the module docstring."""

    action_population: int = 25
    action_generations: int = 25
    model_population: int = 25
    model_generations: int = 100
    max_experiments: int = 25  # = the number of rounds a run can hold (25 in the text)
    positions: str = "known"
    n_hypotheses: int | None = None  # models whose disagreement scores an action; None: all
    inference_every: int = 35
    inference_population: int = 10
    inference_generations: int = 10
    crossover_rate: float = 0.75
    tournament_size: int = 2
    duration: float = 4.0  # s, one action
    dt: float = 0.02  # s (the aquatic robot's default step, physics.aquatic.DEFAULT_DT)
    n_samples: int = 8  # observations per action
    plant: Plant | None = None  # required: e.g. fishjax.modes.aquatic.AQUATIC or modes.selfmodel.FIN

    def __post_init__(self):
        for name in ("action_population", "model_population", "inference_population"):
            check_int(name, getattr(self, name), 3)
        for name in ("action_generations", "model_generations", "max_experiments", "inference_every",
                     "inference_generations"):
            check_int(name, getattr(self, name), 1)
        if self.positions not in POSITIONS:
            raise ValueError(f"positions must be one of {POSITIONS}, got {self.positions!r}")
        if self.n_hypotheses is not None:
            check_int("n_hypotheses", self.n_hypotheses, 2, self.model_population)
        check_float("crossover_rate", self.crossover_rate, 0.0, 1.0)
        if not isinstance(self.plant, Plant):
            raise TypeError("plant must be a fishjax.search.eea.Plant (the aquatic robot: fishjax.modes.aquatic.AQUATIC; "
                            f"the fish's fin: fishjax.modes.selfmodel.FIN), got {type(self.plant).__name__}")
        if self.plant.n_hidden == 0 and self.positions != "known":
            raise ValueError(f"positions={self.positions!r} needs a plant with hidden initial values; "
                             f"{type(self.plant).__name__} has none (use 'known')")
        self.plant.check_clock(self.duration, self.dt, self.n_samples)

    # ------------------------------------------------------------------ pieces
    # Every generation is three calls of fixed shapes: a jitted ask that also lays out the
    # simulations (padded to ``batch``), one simulation of ``batch`` robots (compiled whole
    # for a jittable plant), and a jitted scoring + tell. Experiments live in fixed [E]
    # arrays with a mask.

    @property
    def batch(self) -> int:
        """Simulations per compiled call (the largest a generation needs)."""
        E = self.max_experiments
        return max(self.action_population * self._h, self.model_population * E, self.inference_population * E)

    @property
    def _h(self) -> int:
        return self.n_hypotheses or self.model_population

    @property
    def _fn(self):
        # shared by every EEA with the same sizes and clock (positions and generation counts
        # do not change the compiled functions)
        return _compiled(dataclasses.replace(self, positions="known", action_generations=1, model_generations=1,
                                             inference_every=1, inference_generations=1))

    def _build(self):
        plant = self.plant
        Dm, Da, Hd, C = (len(plant.model_bounds), len(plant.action_bounds), plant.n_hidden,
                         len(plant.observation_scale))
        mk = lambda p, d: GA(p, d, tournament_size=self.tournament_size)
        ga = dict(action=mk(self.action_population, Da), model=mk(self.model_population, Dm))
        if Hd:
            ga["angles"] = mk(self.inference_population, Hd)
        params = {k: g.default_params(crossover_rate=self.crossover_rate) for k, g in ga.items()}
        B, S, E = self.batch, self.n_samples, self.max_experiments
        scale = plant.observation_scale
        Pa, Pm, Pi, H = self.action_population, self.model_population, self.inference_population, self._h

        def pad(mg, ag, an, hd):
            n = mg.shape[0]
            fill = lambda x: jnp.concatenate([x, jnp.repeat(x[:1], B - n, 0)]) if B > n else x
            return tuple(fill(jnp.asarray(x, jnp.float32)) for x in (mg, ag, an, hd))

        def sim(mg, ag, an, hd):
            return plant.simulate(mg, ag, an, hd, duration=self.duration, dt=self.dt, n_samples=self.n_samples)

        def model_layout(genes, actions, angles, headings):  # [P, 6] x experiments [E] -> [P E]
            p = genes.shape[0]
            rep = lambda x: jnp.tile(x, (p,) + (1,) * (x.ndim - 1))
            return pad(jnp.repeat(genes, E, 0), rep(actions), rep(angles), rep(headings))

        def model_score(obs, observed, mask):  # -> [P] masked mean error
            err = observation_error(obs[:Pm * E].reshape(Pm, E, S, C), observed, scale)
            err = jnp.where(mask, err, 0.0)
            return jnp.sum(err, 1) / jnp.maximum(jnp.sum(mask), 1)

        def explore_ask(key, st, hyp, angles):
            genomes, st = ga["action"].ask(key, st)
            inputs = pad(jnp.tile(hyp, (Pa, 1)), jnp.repeat(genomes, H, 0), jnp.tile(angles, (Pa * H, 1)),
                         jnp.zeros(Pa * H))
            return genomes, st, inputs

        def explore_tell(st, genomes, obs):
            return ga["action"].tell(st, genomes, -disagreement(obs[:Pa * H].reshape(Pa, H, S, C), scale))

        def model_ask(key, st, actions, angles, headings):
            genomes, st = ga["model"].ask(key, st)
            return genomes, st, model_layout(genomes, actions, angles, headings)

        def model_tell(st, genomes, obs, observed, mask):
            return ga["model"].tell(st, genomes, model_score(obs, observed, mask))

        def angles_init(key, current):  # one GA per experiment, its current pair as member 0
            st = jax.vmap(lambda k: ga["angles"].init(k, params["angles"]))(jax.random.split(key, E))
            return st.replace(population=st.population.at[:, 0].set(jnp.mod(current, 2 * jnp.pi) / (2 * jnp.pi)))

        def angles_ask(key, st, best, actions, headings):
            genomes, st = jax.vmap(ga["angles"].ask)(jax.random.split(key, E), st)
            inputs = pad(jnp.tile(best, (E * Pi, 1)), jnp.repeat(actions, Pi, 0), 2 * jnp.pi * genomes.reshape(-1, Hd),
                         jnp.repeat(headings, Pi))
            return genomes, st, inputs

        def angles_tell(st, genomes, obs, observed):
            err = observation_error(obs[:E * Pi].reshape(E, Pi, S, C), observed[:, None], scale)
            return jax.vmap(ga["angles"].tell)(st, genomes, err)

        def rescore(st, obs, observed, mask):
            f = model_score(obs, observed, mask)
            f = jnp.where(jnp.isnan(f), jnp.inf, f).astype(jnp.float32)
            i = jnp.argmin(f)
            return st.replace(fitness=f, cv=jnp.zeros_like(f), best_genome=st.population[i], best_fitness=f[i],
                              best_cv=jnp.zeros((), jnp.float32), generation=jnp.maximum(st.generation, 1))

        jit = jax.jit
        out = dict(
            ga=ga, params=params, pad=jit(pad), sim=jit(sim) if plant.jittable else sim,
            model_layout=jit(model_layout), rescore=jit(rescore),
            explore_ask=jit(explore_ask), explore_tell=jit(explore_tell), model_ask=jit(model_ask),
            model_tell=jit(model_tell), model_score=jit(model_score),
            action_init=jit(lambda k: ga["action"].init(k, params["action"])),
        )
        if Hd:
            out.update(angles_init=jit(angles_init), angles_ask=jit(angles_ask), angles_tell=jit(angles_tell))
        return out

    def predict(self, model_genes, action_genes, angles, headings):
        """Observations [n, S, C] of models [n, Dm] (genes) doing actions [n, Da] (genes) from
        hidden initial values [n, H] (rad; the aquatic robot's flipper angles) and headings
        [n] (rad); NaN where a run diverged. Runs in chunks of ``batch`` (the one simulation
        shape)."""
        f, b = self._fn, self.batch
        n = model_genes.shape[0]
        outs = [f["sim"](*f["pad"](*(jnp.asarray(x)[i:i + b] for x in (model_genes, action_genes, angles, headings))))
                for i in range(0, n, b)]
        return jnp.concatenate(outs)[:n]

    @staticmethod
    def _mask(state):
        return jnp.arange(state.headings.shape[0]) < state.round

    def model_errors(self, genes, state: EEAState):
        """Mean error [n] of any number of models ``genes`` [n, Dm] over the recorded
        experiments, with the initial angles the models assume (NaN: diverged). Runs in
        chunks of ``model_population`` through the estimation's compiled functions."""
        f, p = self._fn, self.model_population
        genes = jnp.asarray(genes, jnp.float32)
        n = genes.shape[0]
        genes = jnp.concatenate([genes, jnp.repeat(genes[:1], -n % p, 0)])
        out = []
        for i in range(0, genes.shape[0], p):
            obs = f["sim"](*f["model_layout"](genes[i:i + p], state.actions, state.assumed_angles, state.headings))
            out.append(f["model_score"](obs, state.observed, self._mask(state)))
        return jnp.concatenate(out)[:n]

    # ------------------------------------------------------------------ phases

    def init(self, key: jax.Array, target: Any) -> EEAState:
        """A fresh run on ``target`` (one concrete model of the plant, e.g. a ``Morphology``)."""
        f = self._fn
        E, S = self.max_experiments, self.n_samples
        Dm, Da, Hd, C = (len(self.plant.model_bounds), len(self.plant.action_bounds), self.plant.n_hidden,
                         len(self.plant.observation_scale))
        target = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), target)
        if any(jnp.shape(x) != () for x in jax.tree.leaves(target)):
            raise ValueError(f"target must be a single {type(target).__name__} (scalar fields)")
        return EEAState(
            key=key, round=jnp.asarray(0, jnp.int32),
            models=f["ga"]["model"].init(jax.random.fold_in(key, 0), f["params"]["model"]),
            target=target, actions=jnp.zeros((E, Da)), headings=jnp.zeros(E), true_angles=jnp.zeros((E, Hd)),
            assumed_angles=jnp.zeros((E, Hd)), observed=jnp.zeros((E, S, C)), best_error=jnp.full(E, jnp.nan),
            best_model=jnp.full((E, Dm), jnp.nan))

    def explore(self, key: jax.Array, state: EEAState, angles: jax.typing.ArrayLike) -> jax.Array:
        """The action genes [Da] that most divide the current models (``angles`` [H] rad:
        the hidden initial values the models assume)."""
        f = self._fn
        hyp = state.models.population
        if self.n_hypotheses is not None:
            hyp = hyp[jnp.argsort(state.models.fitness)[: self.n_hypotheses]]
        st = f["action_init"](jax.random.fold_in(key, 0))
        for g in range(self.action_generations):
            genomes, st, inputs = f["explore_ask"](jax.random.fold_in(key, 1 + g), st, hyp, angles)
            st = f["explore_tell"](st, genomes, f["sim"](*inputs))
        return st.best_genome

    def rescore(self, state: EEAState) -> EEAState:
        """The model population's fitness on the current experiments (best reset to it)."""
        f = self._fn
        m = state.models
        obs = f["sim"](*f["model_layout"](m.population, state.actions, state.assumed_angles, state.headings))
        return state.replace(models=f["rescore"](m, obs, state.observed, self._mask(state)))

    def infer_positions(self, key: jax.Array, state: EEAState, model: Any = None) -> EEAState:
        """Section 7.4.3: evolve each recorded experiment's initial flipper angles for the
        current best model (or ``model`` genes [Dm]); keep the best pair per experiment,
        then re-score the models."""
        f = self._fn
        best = state.models.population[jnp.argmin(state.models.fitness)] if model is None else jnp.asarray(model)
        st = f["angles_init"](jax.random.fold_in(key, 0), state.assumed_angles)
        for g in range(self.inference_generations):
            genomes, st, inputs = f["angles_ask"](jax.random.fold_in(key, 1 + g), st, best, state.actions,
                                                  state.headings)
            st = f["angles_tell"](st, genomes, f["sim"](*inputs), state.observed)
        assumed = jnp.where(self._mask(state)[:, None], 2 * jnp.pi * st.best_genome, state.assumed_angles)
        return self.rescore(state.replace(assumed_angles=assumed))

    def estimate(self, key: jax.Array, state: EEAState) -> EEAState:
        """``model_generations`` of the model GA on the recorded experiments (with the
        position inference every ``inference_every`` generations when enabled)."""
        f = self._fn
        state = self.rescore(state)
        mask = self._mask(state)
        for g in range(self.model_generations):
            if self.positions == "inference" and g % self.inference_every == self.inference_every - 1:
                state = self.infer_positions(jax.random.fold_in(key, 10_000 + g), state)
            genomes, st, inputs = f["model_ask"](jax.random.fold_in(key, g), state.models, state.actions,
                                                 state.assumed_angles, state.headings)
            st = f["model_tell"](st, genomes, f["sim"](*inputs), state.observed, mask)
            state = state.replace(models=st)
        return state

    def round(self, state: EEAState) -> EEAState:
        """One round: explore, run the action on the target, estimate (module docstring)."""
        r = int(state.round)
        if r >= self.max_experiments:
            raise ValueError(f"the run already holds max_experiments={self.max_experiments} experiments")
        key = jax.random.fold_in(state.key, 1 + r)
        h = self.plant.n_hidden
        u = jax.random.uniform(jax.random.fold_in(key, 0), (h + 1,))
        true_angles, heading = 2 * jnp.pi * u[:h], 2 * jnp.pi * u[h] - jnp.pi
        assumed = true_angles if self.positions == "known" else jnp.zeros(h)
        action = self.explore(jax.random.fold_in(key, 1), state, assumed)
        observed = self.predict(self.plant.encode_model(state.target)[None], action[None], true_angles[None],
                                heading[None])[0]
        if not bool(jnp.all(jnp.isfinite(observed))):
            raise FloatingPointError(f"round {r}: the target's simulation diverged (action genes {action})")
        state = state.replace(
            round=jnp.asarray(r + 1, jnp.int32), actions=state.actions.at[r].set(action),
            headings=state.headings.at[r].set(heading), true_angles=state.true_angles.at[r].set(true_angles),
            assumed_angles=state.assumed_angles.at[r].set(assumed), observed=state.observed.at[r].set(observed))
        state = self.estimate(jax.random.fold_in(key, 2), state)
        m = state.models
        i = jnp.argmin(m.fitness)
        return state.replace(best_error=state.best_error.at[r].set(m.fitness[i]),
                             best_model=state.best_model.at[r].set(m.population[i]))

    def run(self, key: jax.Array, target: Any, rounds: int, *, checkpoint: str | None = None,
            identity: str = "") -> EEAState:
        """``rounds`` rounds from a fresh state, or from ``checkpoint`` if it exists (the state is
        saved there after every round; :mod:`.checkpoint`) -- only one of the same settings, key,
        target and ``identity`` (what else the run depends on, e.g. the model's revision and
        settings), else ``CheckpointError``."""
        rounds = check_int("rounds", rounds, 1, self.max_experiments)
        state = self.init(key, target)
        fingerprint = self._fingerprint(state, identity)
        if checkpoint and os.path.exists(checkpoint):
            state = restore(checkpoint, state, fingerprint, state.key)[0]
        while int(state.round) < rounds:
            state = self.round(state)
            if checkpoint:
                save_checkpoint(checkpoint, state, int(state.round), state.key, {}, fingerprint)
        return state

    def migrate_legacy(self, path: str | os.PathLike, identity: str = "") -> bool:
        """Rewrite in place the checkpoint at ``path`` written by an EEA of these settings in the
        format of fishjax 0.8 and earlier (the state's leaves only, ``leaf_<i>`` in order) into
        :mod:`.checkpoint`'s, stamped with these settings, the key and target it holds and
        ``identity``: what :meth:`run` with them resumes. The arrays are kept as written. False
        (untouched) if it is in that format already; :class:`.CheckpointError` if it is neither or
        its state does not fit these settings (its shapes or the model GA's hyper-parameters).
        Whether the run may be stamped (on the current model, with these settings) is the
        caller's to know (``fishjax.reproduce.migrate``)."""
        z = legacy(path)
        if z is None:
            return False
        if "leaf_0" not in z or "leaf_paths" in z or "meta" in z:
            raise CheckpointError(f"checkpoint {path} is not an EEA checkpoint of an older fishjax")
        like = self.init(jax.random.key(0), self.plant.decode_model(jnp.zeros(len(self.plant.model_bounds))))
        state = _restore_state(path, z, like)  # positional: every leaf there, of these shapes
        saved = jax.tree.leaves(state)
        for (pth, ref), x in zip(jax.tree_util.tree_flatten_with_path(like)[0], saved):
            if not hasattr(ref, "dtype") and np.float32(ref) != np.float32(x):  # a hyper-parameter of these settings
                raise CheckpointError(f"checkpoint {path} was written by an EEA of other settings "
                                      f"({jax.tree_util.keystr(pth)}: saved {x!r}, these settings {ref!r})")
        arrays = jax.tree.unflatten(jax.tree.structure(like), [z[f"leaf_{i}"] for i in range(len(saved))])
        save_checkpoint(path, arrays, int(state.round), state.key, {}, self._fingerprint(state, identity))
        return True

    def _fingerprint(self, state: EEAState, identity: str) -> dict:
        """Checkpoint fingerprint parts: these settings, the target and ``identity``."""
        fields = jax.tree_util.tree_flatten_with_path(state.target)[0]
        target = ", ".join(f"{jax.tree_util.keystr(p).lstrip('.')}={np.float32(v)}" for p, v in fields)
        return dict(settings=reprs(self), target=f"{type(state.target).__name__}({target})", identity=identity)

    def best(self, state: EEAState) -> Any:
        """The best model of the current population (the plant's model, e.g. ``Morphology``, m)."""
        return self.plant.decode_model(state.models.population[jnp.argmin(state.models.fitness)])


@functools.lru_cache(maxsize=16)
def _compiled(cfg: EEA):
    return cfg._build()
