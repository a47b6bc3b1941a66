"""Experiment 4.1: NSGA-II on speed and mechanical efficiency (Table 4.1; Figs 4.6, 4.7).

The chapter-4 problem lives here and experiments 4.2 and 4.3 reuse it (docs/chapter4.md):

- Genes (``TABLE_4_1``): sinusoid amplitude (rad) and frequency (Hz), fin length and height
  (m), Young's modulus (Pa) and the joint damping coefficient (N m s/rad, log-scaled; ours).
  The robot is the servo prototype body with a rectangular 3-segment fin built from them.
- Objectives over the last 5 s of a 10 s swim (both maximised): mean ``speed`` (m/s) and
  ``efficiency`` = effective power (fin force x velocity along the window's displacement,
  the surge part) / total mechanical power (mean shaft power the servo puts into the fin,
  torque x hinge rate, ``metrics.actuator_power``).
- Constraints, ``g <= 0`` feasible: eq. 4.1 as ``3 height / length - 1``, eq. 4.2 as
  ``power / MAX_POWER - 1`` with power = the same shaft power, and a model-validity guard
  ``max(-water power, -shaft power, effective - shaft power) / MAX_POWER`` (the 5 s window is
  not whole drive cycles, so a design of almost no shaft power can show negative water power
  or effective > shaft power from the energy it stores; docs/chapter4.md). A diverged swim
  gives NaN = infeasible.
"""
from __future__ import annotations

import functools
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ... import readings
from ...control.signals import Sinusoid
from ...genes import GeneSpace
from ...loops.swim import evaluate
from ...physics import Fish, rectangular_fin
from ...robots import servo_prototype_body, simulink_servo
from ...search import NSGA2, Problem, run
from ...units import CM, GPA, MW
from .. import draw, figures, note_source, register
from ..common import checkpoint, pyplot

DAMPING_RANGE = (1e-6, 1e-4)  # N m s/rad (ours; see docs/chapter4.md)
TABLE_4_1 = GeneSpace.create({
    "amplitude": (0.08, 0.5),  # rad
    "frequency": (0.5, 3.0),  # Hz
    "length": (3.0 * CM, 15.0 * CM),  # m
    "height": (1.0 * CM, 5.0 * CM),  # m
    "modulus": (0.1 * GPA, 3.0 * GPA),  # Pa
    "damping": (*DAMPING_RANGE, {"scale": "log"}),  # N m s/rad
})
# MAX_POWER stands for the servo the Simulink model lacks: "since the dynamic model itself does
# not limit power supplied at the base of the caudal fin, presumably by a servomotor, we
# impose a maximum power constraint" (section 4.1.2). Rule (ours, the text says only
# "determined experimentally"): the mean shaft power the chapter-3 servo can put into the
# prototype's own 8.0 x 2.5 cm, 1.9 GPa fin (default damping) at the largest Table 4.1
# amplitude, 0.5 rad, at the frequency where that sinusoid's peak rate reaches the servo's
# angular-velocity limit (SERVO_RATE_LIMIT / (2 pi 0.5) = 0.57 Hz); 10 s swim, last 5 s,
# dt 1 ms. Measured with ``reference_power()``; see docs/chapter4.md.
MAX_POWER = readings.CALIBRATED["max_power_mw"] * MW  # 0.0509 mW
REFERENCE_DESIGN = dict(amplitude=0.5, length=8.0 * CM, height=2.5 * CM, modulus=1.9 * GPA)
OBJECTIVES = ("speed", "efficiency")
CONSTRAINTS = ("aspect", "power", "validity")

NSGA_FULL = dict(runs=20, population=200, generations=500, duration=10.0, window_start=5.0, dt=1e-3,
                 segments=3, max_power_mw=MAX_POWER / MW, checkpoint_every=10)
NSGA_QUICK = dict(NSGA_FULL, runs=1, population=24, generations=3, duration=6.0, window_start=3.0)  # ~4 % of the box is feasible


def make_fish(params: dict, segments: int) -> Fish:
    """Servo prototype body + rectangular fin from decoded genes (arrays [N], SI units).

    The aspect check is off (``min_aspect=0``): eq. 4.1 is a constraint, so designs that
    violate it are swum and reported infeasible rather than rejected."""
    fin = rectangular_fin(params["length"], params["height"], segments, modulus=params["modulus"],
                          damping=jnp.asarray(params["damping"])[..., None], min_aspect=0)
    return Fish(body=servo_prototype_body(), fin=fin, servo=simulink_servo())


def swim(params: dict, cfg: dict) -> dict:
    """Metrics (NumPy, SI) of decoded designs [N]: speed (m/s), efficiency (-), shaft
    ``power``, ``water_power`` and ``effective_power`` (W), ``feasible`` (not diverged)."""
    params = {k: jnp.asarray(v, jnp.float32) for k, v in params.items()}
    ctrl = Sinusoid(amplitude=params["amplitude"], frequency=params["frequency"])
    m = evaluate(make_fish(params, int(cfg["segments"])), ctrl, float(cfg["duration"]),
                 window_start=float(cfg["window_start"]), dt=float(cfg["dt"]))
    power = np.asarray(m["actuator_power"], np.float64)
    ok = np.asarray(m["feasible"], bool) & np.isfinite(power)
    eff = np.where(ok & (power > 0), np.asarray(m["effective_power"]) / np.where(power > 0, power, 1.0), np.nan)
    nan_bad = lambda k: np.where(ok, np.asarray(m[k], np.float64), np.nan)
    return dict(speed=nan_bad("speed"), efficiency=eff, power=np.where(ok, power, np.nan),
                water_power=nan_bad("water_power"), effective_power=nan_bad("effective_power"), feasible=ok)


def objectives_and_constraints(params: dict, cfg: dict):
    """(objectives [N, 2] = speed, efficiency; constraints [N, 3], g <= 0 feasible)."""
    m = swim(params, cfg)
    pmax = float(cfg["max_power_mw"]) * MW
    length, height = np.asarray(params["length"], np.float64), np.asarray(params["height"], np.float64)
    g = np.stack([3.0 * height / length - 1.0,  # eq. 4.1: length - 3 height >= 0
                  m["power"] / pmax - 1.0,  # eq. 4.2: MAX_POWER - power >= 0
                  np.maximum(-np.minimum(m["water_power"], m["power"]),  # model validity
                             m["effective_power"] - m["power"]) / pmax], axis=-1)
    return np.stack([m["speed"], m["efficiency"]], axis=-1), g


@functools.lru_cache(maxsize=8)
def _problem(segments, duration, window_start, dt, max_power_mw) -> Problem:
    """The chapter-4 Problem (cached so repeated runs reuse the compiled search step)."""
    cfg = dict(segments=segments, duration=duration, window_start=window_start, dt=dt, max_power_mw=max_power_mw)

    def host(x):
        x = np.asarray(x, np.float32)
        flat = x.reshape(-1, x.shape[-1])
        f, g = objectives_and_constraints(TABLE_4_1.decode(flat), cfg)
        return f.astype(np.float32).reshape(x.shape[:-1] + (2,)), g.astype(np.float32).reshape(x.shape[:-1] + (3,))

    def fn(x):  # genomes [P, 6] in [0, 1] (Problem bounds 0..1; TABLE_4_1 decodes)
        shapes = (jax.ShapeDtypeStruct(x.shape[:-1] + (2,), jnp.float32), jax.ShapeDtypeStruct(x.shape[:-1] + (3,), jnp.float32))
        return jax.pure_callback(host, shapes, x, vmap_method="expand_dims")

    return Problem("fin-speed-efficiency", TABLE_4_1.size, fn, num_objectives=2, num_constraints=3, maximize=True)


def problem(cfg: dict) -> Problem:
    return _problem(int(cfg["segments"]), float(cfg["duration"]), float(cfg["window_start"]), float(cfg["dt"]),
                    float(cfg["max_power_mw"]))


def reference_power(cfg: dict = NSGA_FULL) -> float:
    """MAX_POWER's rule: shaft power (W) of ``REFERENCE_DESIGN`` with fin.py's default damping,
    driven as a clean sinusoid (the chapter-4 base: no rate limit) at the frequency where its
    peak rate reaches the chapter-3 servo's limit (the ``servo_rate_limit`` reading)."""
    d = dict(REFERENCE_DESIGN, frequency=readings.get("servo_rate_limit") / (2 * np.pi * REFERENCE_DESIGN["amplitude"]))
    fin = rectangular_fin(d["length"], d["height"], int(cfg["segments"]), modulus=d["modulus"])
    m = evaluate(Fish(servo_prototype_body(), fin, simulink_servo()),
                 Sinusoid(amplitude=d["amplitude"], frequency=d["frequency"]), float(cfg["duration"]),
                 window_start=float(cfg["window_start"]), dt=float(cfg["dt"]))
    return float(m["actuator_power"])


def nondominated(f):
    """Mask of the nondominated rows of ``f`` [N, M] (maximised; NaN rows excluded)."""
    f = np.asarray(f, np.float64)
    ok = np.all(np.isfinite(f), axis=1)
    ge = np.all(f[:, None] >= f[None], axis=-1) & np.any(f[:, None] > f[None], axis=-1)  # i dominates j
    ge &= ok[:, None] & ok[None, :]
    return ok & ~ge.any(axis=0)


def nsga_runs(cfg: dict, out_dir: Path, key) -> dict:
    """The NSGA-II runs: returns arrays (NumPy) of the final populations, their objectives,
    constraints and fronts, and every evaluated individual (history)."""
    pop, gens, runs = int(cfg["population"]), int(cfg["generations"]), int(cfg["runs"])
    algo = NSGA2(pop, TABLE_4_1.size, 2)
    res = run(algo, problem(cfg), key, gens, runs, params=algo.chapter4_params(), history="all",
              **checkpoint(cfg, out_dir, "nsga2"))
    hg, ho, hc = res.history_genomes, res.history_objectives, res.history_constraints  # [H, R, P, .]
    final_x = np.asarray(res.state.population)  # [R, P, D]
    final_f = -np.asarray(res.state.fitness)  # problem sense: speed, efficiency
    final_g = np.full(final_x.shape[:2] + (len(CONSTRAINTS),), np.nan, np.float32)
    for r in range(runs):  # survivors' constraints: look their genomes up in the history
        table = {hg[h, r, i].tobytes(): hc[h, r, i] for h in range(hg.shape[0]) for i in range(pop)}
        for i in range(pop):
            final_g[r, i] = table.get(final_x[r, i].tobytes(), np.nan)
    final_feasible = np.asarray(res.state.cv) <= 0.0
    front_run = (np.asarray(res.state.rank) == 0) & final_feasible
    hist_feasible = np.all(hc <= 0.0, axis=-1) & np.all(np.isfinite(ho), axis=-1)
    # combined front (Fig 4.6): nondominated members of the union of the runs' fronts
    cand = np.flatnonzero(front_run.reshape(-1))
    comb = cand[nondominated(final_f.reshape(-1, 2)[cand])]
    order = comb[np.argsort(final_f.reshape(-1, 2)[comb, 0])]  # by speed
    return dict(final_genomes=final_x, final_objectives=final_f, final_constraints=final_g,
                final_feasible=final_feasible, front_per_run=front_run,
                combined_front_index=order, combined_genomes=final_x.reshape(-1, final_x.shape[-1])[order],
                combined_objectives=final_f.reshape(-1, 2)[order],
                combined_constraints=final_g.reshape(-1, len(CONSTRAINTS))[order],
                history_genomes=hg.astype(np.float16), history_objectives=ho, history_feasible=hist_feasible,
                feasible_fraction=res.feasible_fraction, best=res.best)


def load_or_run(cfg: dict, out_dir: Path, key, my_id: str) -> tuple[dict, str]:
    """4.1's arrays from the sibling directory (``<out>/../4.1[-quick]``) if it holds a
    data.npz of the same mode, else a fresh NSGA-II run with ``cfg`` into ``out_dir``."""
    sibling = out_dir.parent / out_dir.name.replace(my_id, "4.1")
    path = sibling / "data.npz"
    if sibling != out_dir and path.exists():
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
        same = tuple(data.get("settings", ())) == _settings(cfg)
        if same:
            note_source("4.1", sibling)
            return data, "4.1 results (data.npz)"
    return nsga_runs(cfg, out_dir, key), "own run"


def _settings(cfg):
    keys = ("runs", "population", "generations", "duration", "window_start", "dt", "segments", "max_power_mw")
    return tuple(float(cfg[k]) for k in keys)


def decode_np(genomes) -> dict:
    """Genomes [..., 6] -> {gene: NumPy array} in SI units."""
    return {k: np.asarray(v, np.float64) for k, v in TABLE_4_1.decode(jnp.asarray(genomes, jnp.float32)).items()}


@register("4.1", "NSGA-II on speed and mechanical efficiency (Figs 4.6, 4.7)", full=NSGA_FULL, quick=NSGA_QUICK,
          model=("fin", "servo_prototype_body", "simulink_servo", "max_power"), cost_rank=150)
def nsga_speed_efficiency(cfg, out_dir: Path, key):
    """20 NSGA-II runs (crossover 0.9, mutation 0.33, SBX and mutation indices 10) of pop 200
    for 500 generations over Table 4.1 + damping; front and every feasible individual."""
    d = nsga_runs(cfg, out_dir, key)
    # every evaluated individual at full precision in history.npz (~40 MB at full scale, kept in
    # results/); data.npz (what 4.2, 4.3 and the figures read) carries the history's objectives
    # as float16 -- three digits, plenty for a scatter -- so a full run's stays under the
    # publishing limit
    np.savez_compressed(out_dir / "history.npz", history_genomes=d["history_genomes"],
                        history_objectives=d["history_objectives"], history_feasible=d["history_feasible"])
    figure_data = {k: v for k, v in d.items() if k != "history_genomes"}
    figure_data["history_objectives"] = np.asarray(d["history_objectives"], np.float16)
    files = draw("4.1", dict(settings=np.asarray(_settings(cfg)), genes=np.asarray(TABLE_4_1.names), **figure_data),
                 cfg, out_dir) + ["history.npz"]
    front = d["combined_objectives"]
    v, e = front[:, 0] * 100, front[:, 1] * 100  # cm/s, %
    hf = d["history_feasible"]
    vlo, vhi = (float(v.min()), float(v.max())) if len(v) else (np.nan, np.nan)
    elo, ehi = (float(e.min()), float(e.max())) if len(e) else (np.nan, np.nan)
    return dict(
        front_speed_cm_s=[vlo, vhi], front_efficiency_pct=[elo, ehi], front_size=int(len(v)),
        front=[dict(speed_cm_s=float(a), efficiency_pct=float(b)) for a, b in zip(v, e)],
        feasible_evaluated=int(hf.sum()), evaluated=int(hf.size),
        final_feasible_fraction=float(d["final_feasible"].mean()),
        max_power_mw=float(cfg["max_power_mw"]), damping_range_n_m_s=list(DAMPING_RANGE),
        files=["summary.json", *files],
    )


@figures("4.1")
def front_figures(data, cfg, out_dir: Path):
    """fig4_6_front.png (the combined front) and fig4_7_history.png (every feasible
    individual, by run)."""
    front = data["combined_objectives"]
    v, e = front[:, 0] * 100, front[:, 1] * 100  # cm/s, %
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.plot(v, e, "o-", color="navy", ms=4, label=f"combined front ({len(v)} designs)")
    ax.add_patch(plt.Rectangle((4.8, 35), 1.0, 7, fill=False, ls="--", ec="k", label="dissertation 4.8-5.8 cm/s, 35-42 %"))
    ax.set_xlabel("mean speed (cm/s)"), ax.set_ylabel("efficiency (%)"), ax.grid(alpha=0.3), ax.legend(fontsize=7)
    ax.set_title(f"Fig 4.6: combined front of {cfg['runs']} runs (pop {cfg['population']} x {cfg['generations']} gens)", fontsize=9)
    fig.tight_layout(), fig.savefig(out_dir / "fig4_6_front.png", dpi=120), plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4.2))
    ho, hf = data["history_objectives"], data["history_feasible"]
    for r in range(ho.shape[1]):
        pts = ho[:, r][hf[:, r]]
        ax.plot(pts[:, 0] * 100, pts[:, 1] * 100, ".", ms=1.5, alpha=0.3)
    ax.plot(v, e, "o-", color="navy", ms=3, label="combined front")
    ax.set_xlabel("mean speed (cm/s)"), ax.set_ylabel("efficiency (%)"), ax.grid(alpha=0.3), ax.legend(fontsize=7)
    ax.set_title(f"Fig 4.7: every feasible individual ({int(hf.sum())}), colour = run", fontsize=9)
    fig.tight_layout(), fig.savefig(out_dir / "fig4_7_history.png", dpi=120), plt.close(fig)
    return ["fig4_6_front.png", "fig4_7_history.png"]
