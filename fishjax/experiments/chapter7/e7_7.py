"""Experiment 7.7: self-modelling of the damaged aquatic robot with the EEA (section 7.4.4,
Fig. 7.12).

The target is the 7.4.1 robot with its left pectoral flipper at half length (4 of 8 cm).
Three treatments of ``fishjax.search.EEA``, ``runs`` replicate runs of ``rounds`` rounds
each: initial flipper positions ``known``, ``unknown`` and ``inference`` (every
``inference_every`` estimation generations, 35 in the text).

Score (the text says only "percentage of the best / maximum / perfect score" and that the
ideal baseline "produces an accurate model of the damaged robot"): the final best model of
a run is judged on a fixed held-out battery of ``test_actions`` random actions, each from a
random heading and random *true* initial flipper angles, the same battery for every run and
treatment (the model is a morphology; the positions are a nuisance of the experiments, so
the model is given the true ones here). Its error ``e`` is the battery mean of
``eea.observation_error`` against the target (dimensionless). The score is the share of the
intact robot's error that the model removes:

    score = 100 x (1 - e / e_intact)   (% of the perfect score)

where ``e_intact`` is the error of the undamaged prototype (the robot's self-model before the
damage) on the same battery: the true damaged morphology scores 100 %, not modelling at all
0 %, a model worse than the old self-model is negative.

Each (treatment, run) is checkpointed after every round in ``checkpoint_<treatment>_<run>.npz``
(resumes). Run keys: ``fold_in(fold_in(key, run), treatment)``; the battery's from
``fold_in(key, 1_000_003)``.
"""
from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ...modes.aquatic import AQUATIC, AquaticPlant, decode_model, encode_model
from ...physics import aquatic
from ...search import eea
from .. import draw, figures, register, swims
from ..common import identity, pyplot

TREATMENTS = ("known", "unknown", "inference")
TARGET = aquatic.Morphology(left_flipper_length=0.04)  # Fig. 7.12 (a): left flipper half length
INTACT = aquatic.Morphology()
BATTERY_TAG = 1_000_003
GA_KEYS = ("action_population", "action_generations", "model_population", "model_generations", "inference_every",
           "inference_population", "inference_generations", "duration", "dt", "n_samples")

FULL = dict(runs=25, rounds=25, action_population=25, action_generations=25, model_population=25,
            model_generations=100, inference_every=35, inference_population=10, inference_generations=10,
            duration=4.0, dt=0.02, n_samples=8, test_actions=50, path_samples=50, backend="auto")
QUICK = dict(runs=2, rounds=2, action_population=4, action_generations=2, model_population=6, model_generations=6,
             inference_every=3, inference_population=3, inference_generations=2, duration=2.0, dt=0.05,
             n_samples=4, test_actions=6, path_samples=4, backend="auto")


def eea_settings(cfg, positions: str) -> eea.EEA:
    """The EEA of one treatment with ``cfg``'s sizes (``max_experiments`` = rounds) on the
    aquatic robot simulated by ``cfg["backend"]`` ("auto": the host path, the C kernel on a
    CPU; "jax": the pure-JAX plant jitted whole, as 7.7 ran before fishjax 0.6)."""
    kw = {k: cfg[k] for k in GA_KEYS}
    kw.update({k: int(kw[k]) for k in GA_KEYS if k not in ("duration", "dt")})
    plant = AquaticPlant(backend=str(cfg.get("backend", AQUATIC.backend)))
    return eea.EEA(plant=plant, positions=positions, max_experiments=int(cfg["rounds"]), **kw)


def battery(key, n: int):
    """The held-out test: action genes [n, 4], true initial angles [n, 2] (rad), headings [n] (rad)."""
    k1, k2, k3 = jax.random.split(key, 3)
    return (jax.random.uniform(k1, (n, 4)), 2 * jnp.pi * jax.random.uniform(k2, (n, 2)),
            jax.random.uniform(k3, (n,), minval=-jnp.pi, maxval=jnp.pi))


def battery_errors(cfg_eea: eea.EEA, models, test):
    """Mean observation error [M] of model genes [M, 6] against the target on ``test``."""
    actions, angles, headings = test
    n, m = actions.shape[0], models.shape[0]
    target = cfg_eea.predict(encode_model(TARGET)[None].repeat(n, 0), actions, angles, headings)
    pred = cfg_eea.predict(jnp.repeat(models, n, 0), jnp.tile(actions, (m, 1)), jnp.tile(angles, (m, 1)),
                           jnp.tile(headings, m))
    err = eea.observation_error(pred.reshape(m, n, *pred.shape[1:]), target[None], AQUATIC.observation_scale)
    return np.asarray(jnp.mean(err, axis=1), float)


def paths(models, test, cfg, n_show):
    """(x, y) paths [M, n_show, path_samples, 2] (m) of model genes [M, 6] on the first
    ``n_show`` test actions (``path_samples`` = ``n_samples`` reuses the runs' compiled call)."""
    ee = eea_settings(dict(cfg, n_samples=int(cfg["path_samples"])), "known")
    actions, angles, headings = (x[:n_show] for x in test)
    m = models.shape[0]
    obs = ee.predict(jnp.repeat(models, n_show, 0), jnp.tile(actions, (m, 1)), jnp.tile(angles, (m, 1)),
                     jnp.tile(headings, m))
    return np.asarray(obs[..., :2]).reshape(m, n_show, -1, 2)


@swims("7.7", duration=4.0, record_dt=0.04)
def damaged_robot_swim(data, cfg, directory, duration, record_dt):
    """The damaged target (left flipper at half length) on the first held-out test action,
    from that test's true initial flipper angles and heading, for ``duration`` s (the
    episode: ``cfg["duration"]``)."""
    from ...plot import aquatic as aquatic_swim

    action = AQUATIC.decode_action(jnp.asarray(data["test_actions"][0]))
    a = {k: float(getattr(action, k)) for k in ("left_speed", "right_speed", "caudal_amplitude", "caudal_frequency")}
    title = (f"7.7 damaged robot (left flipper {100 * TARGET.left_flipper_length:g} cm), test action 0: flippers "
             f"{a['left_speed']:+.1f}/{a['right_speed']:+.1f} rad/s, caudal {np.degrees(a['caudal_amplitude']):.0f} deg "
             f"{a['caudal_frequency']:.1f} Hz")
    return aquatic_swim(TARGET, action, data["test_angles"][0], float(data["test_headings"][0]), duration, record_dt,
                        dt=float(cfg["dt"]), backend=str(cfg.get("backend", "auto")), title=title)


@figures("7.7")
def self_modelling_figures(data, cfg, out_dir: Path):
    """scores.png (each treatment's scores, the dissertation's levels) and fig_7_12.png (the
    median run's best model of each treatment beside the target on the first test actions)."""
    scores = {t: data[f"score_{t}"] for t in TREATMENTS}
    traj, labels = data["paths"], [str(x) for x in data["path_labels"]]
    n_show = traj.shape[1]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.boxplot([scores[t] for t in TREATMENTS])
    ax.set_xticks([1, 2, 3], list(TREATMENTS))
    for x, ref in zip((1, 2, 3), (100, 70, 90)):
        ax.plot([x - 0.3, x + 0.3], [ref, ref], "r--", lw=1)
    ax.set_ylabel("score (% of perfect; red: dissertation)")
    ax.set_title("7.7 EEA on the half-flipper robot, held-out battery", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_dir / "scores.png", dpi=120)
    plt.close(fig)
    fig, axes = plt.subplots(1, n_show, figsize=(3.2 * n_show, 3.2), squeeze=False)
    styles = ["k-", "g--", "r:", "b-."]
    for j, ax in enumerate(axes[0]):
        for i, lab in enumerate(labels):
            p = traj[i, j] * 100
            ax.plot(np.r_[0, p[:, 0]], np.r_[0, p[:, 1]], styles[i % 4], label=lab, lw=1.2)
        ax.set_aspect("equal", "datalim")
        ax.set_xlabel("x (cm)")
        ax.set_title(f"test action {j}", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("y (cm)")
    axes[0, 0].legend(fontsize=6)
    fig.suptitle("7.7 (Fig. 7.12): damaged target vs the median run's best model of each treatment", fontsize=9)
    fig.tight_layout()
    fig.savefig(out_dir / "fig_7_12.png", dpi=120)
    plt.close(fig)
    return ["scores.png", "fig_7_12.png"]


@register("7.7", "self-modelling (EEA) of the damaged aquatic robot: known / unknown / inferred flipper positions "
          "(Fig. 7.12)", full=FULL, quick=QUICK, model=("aquatic",), cost_rank=250)
def self_modelling(cfg, out_dir: Path, key):
    runs, rounds = int(cfg["runs"]), int(cfg["rounds"])
    if not cfg.get("resume", False):
        for f in out_dir.glob("checkpoint_*.npz"):
            f.unlink()
    genes, inrun, ident = {}, {}, identity(cfg)
    for ti, t in enumerate(TREATMENTS):
        ee = eea_settings(cfg, t)
        g, e = [], []
        for r in range(runs):
            k = jax.random.fold_in(jax.random.fold_in(key, r), ti)
            st = ee.run(k, TARGET, rounds, checkpoint=str(out_dir / f"checkpoint_{t}_{r}.npz"), identity=ident)
            g.append(np.asarray(st.models.population[jnp.argmin(st.models.fitness)]))
            e.append(np.asarray(st.best_error))
            if cfg.get("progress", True):
                print(f"[7.7] {t} run {r + 1}/{runs}: in-run error {float(e[-1][rounds - 1]):.4g}", flush=True)
        genes[t], inrun[t] = np.stack(g), np.stack(e)
    ee = eea_settings(cfg, "known")
    test = battery(jax.random.fold_in(key, BATTERY_TAG), int(cfg["test_actions"]))
    e_intact = float(battery_errors(ee, encode_model(INTACT)[None], test)[0])
    err = {t: battery_errors(ee, jnp.asarray(genes[t]), test) for t in TREATMENTS}
    scores = {t: 100 * (1 - err[t] / e_intact) for t in TREATMENTS}
    median_run = {t: int(np.argsort(scores[t])[(runs - 1) // 2]) for t in TREATMENTS}
    show = min(3, int(cfg["test_actions"]))
    models = jnp.stack([encode_model(TARGET)] + [jnp.asarray(genes[t][median_run[t]]) for t in TREATMENTS])
    labels = ["damaged target"] + [f"{t} ({scores[t][median_run[t]]:.0f} %)" for t in TREATMENTS]
    traj = paths(models, test, cfg, show)
    files = draw("7.7", dict(**{f"score_{t}": scores[t] for t in TREATMENTS},
                             **{f"battery_error_{t}": err[t] for t in TREATMENTS},
                             **{f"best_genes_{t}": genes[t] for t in TREATMENTS},
                             **{f"in_run_error_{t}": inrun[t] for t in TREATMENTS}, intact_error=e_intact,
                             test_actions=np.asarray(test[0]), test_angles=np.asarray(test[1]),
                             test_headings=np.asarray(test[2]), paths=traj, path_labels=np.asarray(labels)),
                 cfg, out_dir)
    left = {t: (100 * np.asarray(decode_model(genes[t]).left_flipper_length)).tolist() for t in TREATMENTS}
    return dict(score_pct={t: scores[t].tolist() for t in TREATMENTS},
                battery_error={t: err[t].tolist() for t in TREATMENTS}, intact_error=e_intact,
                in_run_error={t: inrun[t][:, rounds - 1].tolist() for t in TREATMENTS},
                left_flipper_cm=left, target_left_flipper_cm=4.0,
                files=["summary.json", *files])
