"""Experiment X.1 (beyond the dissertation): speed and heading control toward waypoints.

The chapter-7 fish (3-segment fin, 20 deg NCO) follows waypoint courses by line-of-sight
guidance (``fishjax.loops.waypoints``) over a two-input two-output loop (surge speed and heading;
tail frequency and turn command). Two controllers:

- **MIMO MFAC** (``control.mimo``, compact form after Hou & Jin): its 8 genes
  (``control.mimo.GENES``) are evolved with DE/best/2/bin over a scenario set of fins x
  courses, as the chapter-6 / 7 controllers are;
- **PID pair** (speed PID fixed at 10 Hz/(m/s), 5 Hz/(m/s)/s; heading PD tuned by a grid on
  the same scenario set).

Cost of one swim (s, minimised): the arrival time at the last waypoint (``duration`` plus
10 s per missed waypoint if it does not finish) plus 20 s per metre of mean cross-track
error; a controller's fitness is the mean over the scenario set (NaN if a swim diverged).

Test (unseen by both): a slalom course on the base fin, the same with the fin softened to
1.5 GPa at ``switch_time`` (damage mid-course), and the mirrored slalom with the tail's
phase mirrored (its path must be the mirror image).
"""
from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ... import robots
from ...control import closed_loop, mimo
from ...loops import waypoints
from ...loops.batch import broadcast_batch
from ...loops.speed import DEFAULT_AMPLITUDE as AMPLITUDE
from ...units import CM, GPA
from .. import draw, figures, register, swims
from ..common import checkpoint, pyplot

FINS = {"base": (8.0 * CM, 2.6 * CM, 3.0 * GPA), "softened": (8.0 * CM, 2.6 * CM, 1.5 * GPA),
        "short": (6.4 * CM, 2.1 * CM, 2.1 * GPA)}
COURSES = {"zigzag": ((1.0, 0.0), (2.0, 0.5), (3.0, 0.0), (4.0, 0.5)),
           "box": ((1.0, 0.0), (1.5, 0.5), (1.0, 1.0), (0.0, 1.0))}
SLALOM = ((0.8, 0.3), (1.6, -0.3), (2.4, 0.3), (3.2, -0.3), (4.0, 0.0))
MISS_PENALTY_S, CROSS_TRACK_S_PER_M = 10.0, 20.0
FULL = dict(runs=5, population=30, generations=30, duration=60.0, switch_time=20.0, dt=2e-3, speed_ref=0.1,
            differential_weight=0.8, crossover_rate=0.7)
QUICK = dict(FULL, runs=1, population=6, generations=2)


def fish(names):
    rows = np.asarray([FINS[n] for n in names], float)
    return robots.chapter7_fish(*(jnp.asarray(rows[:, j]) for j in range(3)), 3)


def swim_cost(out, duration):
    """Cost [n] s of ``waypoints.follow`` outputs (module docstring); NaN where infeasible."""
    arrival = np.asarray(out["arrival"], float)
    missed = np.sum(~np.isfinite(arrival), axis=-1)
    last = np.where(missed == 0, arrival[..., -1], duration + MISS_PENALTY_S * missed)
    cost = last + CROSS_TRACK_S_PER_M * np.asarray(out["cross_track"], float)
    return np.where(np.asarray(out["feasible"]), cost, np.nan)


def scenario_set():
    """(fin names, courses [S, W, 2]) of every fin x training course (W padded by repeating the end)."""
    W = max(len(c) for c in COURSES.values())
    pad = lambda c: list(c) + [c[-1]] * (W - len(c))
    pairs = [(f, c) for f in FINS for c in COURSES]
    return [f for f, _ in pairs], np.asarray([pad(COURSES[c]) for _, c in pairs], float)


def run_controllers(kind, params, names, courses, cfg, **kw):
    """Every controller of a batch ``params`` (leading axis C) on every scenario: outputs with [C, S] leaves."""
    C = jax.tree.leaves(params)[0].shape[0]
    S = len(names)
    rep = lambda x: jnp.repeat(jnp.asarray(x), S, axis=0)
    p = jax.tree.map(rep, params)
    state = jax.vmap(lambda q: closed_loop.mimo_init(kind, q))(p)
    (f,), _, _ = broadcast_batch(fish(names))  # every leaf with the scenario axis [S]
    f = jax.tree.map(lambda x: jnp.tile(x, (C,) + (1,) * (x.ndim - 1)), f)
    out = waypoints.follow(f, p, state, np.tile(courses, (C, 1, 1)), float(cfg["duration"]), kind=kind,
                           speed_ref=float(cfg["speed_ref"]), dt=float(cfg["dt"]), **kw)
    return jax.tree.map(lambda x: np.asarray(x).reshape((C, S) + np.shape(x)[1:]), out)


def mfac_problem(cfg):
    from ...search import Problem

    names, courses = scenario_set()

    def host(x):
        x = np.asarray(x, np.float32)
        out = run_controllers("mfac", mimo.decode_mimo(x.reshape(-1, len(mimo.GENES))), names, courses, cfg,
                              record_dt=float(cfg["duration"]))
        return np.mean(swim_cost(out, float(cfg["duration"])), axis=1).astype(np.float32).reshape(x.shape[:-1])

    fn = lambda x: jax.pure_callback(host, jax.ShapeDtypeStruct(x.shape[:-1], jnp.float32), x,
                                     vmap_method="expand_dims")
    return Problem("mimo-mfac-waypoints", len(mimo.GENES), fn)


def tuned_pid(cfg):
    """The heading PD (k_p, k_d grid) with the lowest mean cost on the scenario set."""
    kp, kd = np.meshgrid([0.5, 1.0, 2.0, 4.0], [0.0, 0.5, 1.0, 2.0], indexing="ij")
    grid = [mimo.pid_pair(k_p=(10.0, a), k_i=(5.0, 0.0), k_d=(0.0, b)) for a, b in zip(kp.ravel(), kd.ravel())]
    params = jax.tree.map(lambda *xs: jnp.stack(xs), *grid)
    names, courses = scenario_set()
    out = run_controllers("pid", params, names, courses, cfg, record_dt=float(cfg["duration"]))
    cost = np.mean(swim_cost(out, float(cfg["duration"])), axis=1)
    i = int(np.nanargmin(cost))
    return jax.tree.map(lambda x: x[i:i + 1], params), float(cost[i]), dict(k_p=float(kp.ravel()[i]),
                                                                            k_d=float(kd.ravel()[i]))


def test_swims(kind, params, cfg, record_dt=0.1, **follow_kw):
    """The slalom (base fin), the slalom with the damage at switch_time, the mirrored slalom
    (with the tail's phase mirrored too: the NCO amplitude negated); a record every
    ``record_dt`` s, ``follow_kw`` to ``waypoints.follow``."""
    course = np.asarray(SLALOM, float)
    courses = np.stack([course, course, course * (1, -1)])
    state = jax.vmap(lambda q: closed_loop.mimo_init(kind, q))(jax.tree.map(lambda x: jnp.repeat(x, 3, 0), params))
    p = jax.tree.map(lambda x: jnp.repeat(x, 3, 0), params)
    switch = np.asarray([np.inf, float(cfg["switch_time"]), np.inf])
    out = waypoints.follow(fish(["base"] * 3), p, state, courses, float(cfg["duration"]), kind=kind,
                           speed_ref=float(cfg["speed_ref"]), dt=float(cfg["dt"]), fish_after=fish(["base", "softened", "base"]),
                           switch_time=switch, record_dt=record_dt, amplitude=AMPLITUDE * np.asarray([1.0, 1.0, -1.0]),
                           **follow_kw)
    return jax.tree.map(np.asarray, out)


CONTROLLERS = {"MIMO MFAC": "mfac", "PID": "pid"}  # name -> prefix of its arrays in data.npz


@swims("X.1", duration=26.0, record_dt=0.1)
def waypoint_swim(data, cfg, directory, duration, record_dt):
    """The evolved MIMO MFAC (the run of lowest training cost) on the slalom with the fin
    softened at ``switch_time``, ``duration`` s from the start; shown at twice real time
    from 6 s before the damage."""
    from ...plot import fish_swim

    genes = data["training_genes"][int(np.nanargmin(data["training_fitness"]))]
    out = test_swims("mfac", mimo.decode_mimo(jnp.asarray(genes)[None]), dict(cfg, duration=duration), record_dt,
                     record_shape=True)
    t_s = float(cfg["switch_time"])
    return fish_swim(out["record"], fish(["base"] * 3), member=1, fish_after=fish(["base", "softened", "base"]),
                     switch_time=t_s, waypoints=SLALOM, events=((t_s, "fin softened 3.0 -> 1.5 GPa"),),
                     title=f"X.1: evolved MIMO MFAC on the slalom, fin softened at {t_s:g} s",
                     start=max(t_s - 6.0, 0.0), playback=2.0)


@figures("X.1")
def waypoint_figures(data, cfg, out_dir: Path):
    """paths.png (the slalom, base fin and damaged) and signals.png (speed and heading of the
    damaged swim) of both controllers, from their test-swim records in data.npz."""
    tests = {name: dict(record={k[len(p) + 1:]: v for k, v in data.items() if k.startswith(p + "_")
                                and k != f"{p}_cost"}, cost=data[f"{p}_cost"]) for name, p in CONTROLLERS.items()}
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    course = np.asarray(SLALOM)
    for ax, j, title in ((axes[0], 0, "slalom, base fin"), (axes[1], 1, f"fin softened at {cfg['switch_time']:g} s")):
        ax.plot([0] + list(course[:, 0]), [0] + list(course[:, 1]), "k:", lw=0.8)
        ax.scatter(course[:, 0], course[:, 1], marker="x", c="k", zorder=3, label="waypoints")
        for name, colour in (("MIMO MFAC", "tab:green"), ("PID", "tab:blue")):
            r = tests[name]["record"]
            ax.plot(r["x"][j], r["y"][j], color=colour, label=f"{name} ({tests[name]['cost'][j]:.1f} s)")
            if j == 1:
                k = np.searchsorted(r["t"][j], float(cfg["switch_time"]))
                ax.scatter(r["x"][j][k], r["y"][j][k], c="red", zorder=4, s=20)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / "paths.png", dpi=120)
    plt.close(fig)
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True)
    for name, colour in (("MIMO MFAC", "tab:green"), ("PID", "tab:blue")):
        r = tests[name]["record"]
        axes[0].plot(r["t"][1], r["speed"][1] / CM, color=colour, label=name)
        axes[1].plot(r["t"][1], np.degrees(r["psi"][1]), color=colour, label=f"{name}: heading")
        axes[1].plot(r["t"][1], np.degrees(r["psi_d"][1]), "--", color=colour, lw=0.8, label=f"{name}: LOS heading")
    axes[0].axhline(float(cfg["speed_ref"]) / CM, color="tab:orange", ls="--", label="speed reference")
    for ax in axes:
        ax.axvline(float(cfg["switch_time"]), color="red", alpha=0.6)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    axes[0].set_ylabel("surge speed (cm/s)")
    axes[1].set_ylabel("heading (deg)")
    axes[1].set_xlabel("time (s); red: fin softened")
    fig.tight_layout()
    fig.savefig(out_dir / "signals.png", dpi=120)
    plt.close(fig)
    return ["paths.png", "signals.png"]


@register("X.1", "beyond the dissertation: speed and heading MIMO MFAC vs PID toward waypoints, fin damaged "
          "mid-course", full=FULL, quick=QUICK,
          model=("fin", "chapter7_fish_body", "simulink_servo", "mfac"), cost_rank=270)
def waypoint_following(cfg, out_dir: Path, key):
    from ...search import DE, run

    algo = DE(int(cfg["population"]), len(mimo.GENES))
    res = run(algo, mfac_problem(cfg), key, int(cfg["generations"]), int(cfg["runs"]),
              params=algo.default_params(float(cfg["differential_weight"]), float(cfg["crossover_rate"])),
              **checkpoint(cfg, out_dir, "mfac"))
    fitness = np.asarray(res.state.best_fitness, float)
    best = int(np.nanargmin(fitness))
    genes = np.asarray(res.state.best_genome, float)[best]
    pid, pid_cost, pid_gains = tuned_pid(cfg)
    tests = {}
    for name, kind, params in (("MIMO MFAC", "mfac", mimo.decode_mimo(genes[None])), ("PID", "pid", pid)):
        out = test_swims(kind, params, cfg)
        out["cost"] = swim_cost(out, float(cfg["duration"]))
        tests[name] = out
    files = draw("X.1", dict(training_genes=np.asarray(res.state.best_genome), training_fitness=fitness,
                             best_per_generation=np.asarray(res.best[..., 0]),
                             **{f"{CONTROLLERS[n]}_{k}": v for n, t in tests.items() for k, v in t["record"].items()},
                             **{f"{CONTROLLERS[n]}_cost": t["cost"] for n, t in tests.items()}), cfg, out_dir)
    swim = ("slalom", "slalom, damaged", "mirrored slalom")
    summary = {}
    for name, t in tests.items():
        rec = t["record"]
        summary[name] = dict(
            cost_s=dict(zip(swim, t["cost"].tolist())), reached=dict(zip(swim, t["reached"].tolist())),
            arrival_s={s: t["arrival"][j].tolist() for j, s in enumerate(swim)},
            cross_track_cm=dict(zip(swim, (100 * t["cross_track"]).tolist())),
            energy_j=dict(zip(swim, t["energy"].tolist())),
            mirror_error_cm=float(100 * np.nanmax(np.abs(rec["y"][0] + rec["y"][2]) + np.abs(rec["x"][0] - rec["x"][2]))))
    return dict(mfac_training_cost_s=fitness.tolist(), mfac_genes=genes.tolist(), pid_training_cost_s=pid_cost,
                pid_heading_gains=pid_gains, test=summary, files=["summary.json", *files])
