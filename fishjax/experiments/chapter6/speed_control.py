"""Shared pieces of the chapter-6 experiments: fin scenarios, the MFAC tracking objective,
controller evaluation tables, the PID baseline and the tracking figures.

Scenarios are (length %, flexibility %) of the default chapter-6 fin (7.6 cm, 3.0 GPa).
*Flexibility* is compliance: flexibility X % means Young's modulus E_default / (X / 100),
so 200 % is 1.5 GPa. (The damage event of section 6.2.1, 3.0 -> 2.1 GPa, is then
143 %, inside the 90-160 % adaptation range the chapter reports.)

The DE objective (:func:`tracking_problem`) decodes genes with ``control.mfac.decode_ch6``
(Table 6.1), builds every (individual, scenario) pair and runs them in ONE
:func:`fishjax.track` call from a ``jax.pure_callback`` (all replicates x
population x scenarios). Fitness = sum over scenarios of the MAE [cm/s]; a diverged
swim is NaN -> the worst fitness. Every individual starts from the same initial weights
(``mfac_init`` with the experiment's weight key), so fitness is a function of the genes.
"""
from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ... import robots
from ...control.mfac import MFACParams, decode_ch6, mfac_init
from ...control.pid import PIDParams, pid_init
from ...control.references import alternating_reference, ch6_reference, ch6_reference_repeated
from ...loops.speed import track
from ...search import Problem
from ...units import CM, GPA

DEFAULT_LENGTH = 7.6 * CM  # m, chapter-6 fin (section 6.2.2)
DEFAULT_MODULUS = 3.0 * GPA  # Pa, ABS
#: Table 6.2 as (flexibility %, length %), sim1..sim9.
TABLE_6_2 = ((100, 100), (200, 100), (50, 100), (100, 110), (200, 110), (50, 110),
             (100, 90), (200, 90), (50, 90))
#: Section 6.4's wider set: the same 3 x 3 pattern with flexibility 100 / 1000 / 10 % and
#: length 100 / 200 / 67 % (sim5 = 1000 %, 200 %; sim9 = 10 %, 67 %).
WIDE_SET = tuple((f, l) for l in (100, 200, 67) for f in (100, 1000, 10))
#: The novel test conditions of Figs 6.9, 6.10, 6.12 as (flexibility %, length %).
NOVEL_TESTS = {"length 80 %": (100, 80), "length 120 %": (100, 120), "flexibility 150 %": (150, 100),
               "length 80 %, flexibility 120 %": (120, 80), "length 120 %, flexibility 80 %": (80, 120)}
#: Simulation settings shared by the chapter-6 experiments (docs/control.md): 3 segments
#: (the dissertation's own simulator) and RK4 at 2 ms, stable for every fin of Table 6.2
#: and of the wider set (a 5-segment fin at 10 % flexibility, 30 GPa, diverges even at 1 ms;
#: at 5 ms the 3-segment 10 % / 67 % fin diverges).
SIM = dict(dt=2e-3, segments=3)
#: s: the floor of the evolved control period T_s (``decode_ch6``): the integration step. Below
#: it the controller samples every step (the published 0.71 / 0.88 ms controllers were such
#: integrator-rate controllers and failed when the step changed); ``t_s_min`` in a run's
#: settings overrides it (docs/sensitivity.md measures 20, 50 and 100 ms).
T_S_MIN = SIM["dt"]


def decode(genes, cfg=None):
    """Table 6.1 genes -> MFACParams with the run's T_s floor (``cfg["t_s_min"]``, default ``T_S_MIN``)."""
    return decode_ch6(genes, t_s_min=float((cfg or {}).get("t_s_min", T_S_MIN)))


def ref_ch6(t, args):
    return ch6_reference(t)


def ref_ch6_repeated(t, args):
    return ch6_reference_repeated(t)


def ref_alternating(t, args):
    return alternating_reference(t)


REFERENCES = {"ch6": ref_ch6, "ch6_repeated": ref_ch6_repeated, "alternating": ref_alternating}


def scenario_fish(flex_pct, length_pct, segments: int = SIM["segments"], base_length=DEFAULT_LENGTH):
    """Batch of chapter-6 fish, one per (flexibility %, length %) pair (arrays, same shape)."""
    flex = np.atleast_1d(np.asarray(flex_pct, float))
    length = np.atleast_1d(np.asarray(length_pct, float))
    if np.any(flex <= 0) or np.any(length <= 0):
        raise ValueError(f"flexibility and length percentages must be > 0, got {flex}, {length}")
    # min_aspect=0: the chapter's own short fins (90 %, 80 %, 60 % of 7.6 cm) are below 3 x depth
    fish = [robots.mfac_fish(segments, length=base_length * l / 100, modulus=DEFAULT_MODULUS * 100 / f,
                             min_aspect=0.0) for f, l in zip(flex, length)]
    return jax.tree.map(lambda *xs: jnp.stack(xs), *fish)


@functools.lru_cache(maxsize=16)
def _scenario_batch(scenarios: tuple, segments: int):
    """``scenario_fish`` of (flex %, length %) pairs as NumPy leaves, built once per set (a
    search asks for the same fins every generation; building them costs more than a 5 s loop)."""
    return jax.tree.map(np.asarray, scenario_fish(*zip(*scenarios), segments=segments))


def _tile(tree, reps):  # NumPy on the host: no per-leaf device dispatch
    return jax.tree.map(lambda x: np.tile(np.asarray(x), (reps,) + (1,) * (np.ndim(x) - 1)), tree)


def _repeat(tree, reps):
    return jax.tree.map(lambda x: np.repeat(np.asarray(x), reps, axis=0), tree)


def run_controllers(params, state, scenarios, reference="ch6", duration=60.0, kind="mfac", **track_kw):
    """Every controller (batch C of params/state) on every scenario (list of (flex %, length %)):
    one ``track`` call over C x S members. Returns mae [C, S] (m/s, NaN if diverged),
    feasible [C, S] and record with leaves [C, S, samples]."""
    c = jnp.shape(params.k_c if kind == "mfac" else params.k_p)[0]
    s = len(scenarios)
    fish = _tile(_scenario_batch(tuple(map(tuple, scenarios)), int(track_kw.pop("segments", SIM["segments"]))), c)
    kw = dict(dt=SIM["dt"]) | track_kw
    out = track(fish, _repeat(params, s), _repeat(state, s), REFERENCES[reference], duration, kind=kind, **kw)
    mae = np.where(np.asarray(out["feasible"]), np.asarray(out["mae"]), np.nan).reshape(c, s)
    rec = jax.tree.map(lambda x: np.asarray(x).reshape((c, s) + x.shape[1:]), out["record"])
    return dict(mae=mae, feasible=np.asarray(out["feasible"]).reshape(c, s), record=rec)


def initial_state(weight_key, params):
    """MFAC states for a batch of params (same initial weights for every member)."""
    return jax.vmap(lambda p: mfac_init(weight_key, p))(params)


def tracking_problem(name, scenarios, weight_key, reference="ch6", duration=60.0, t_s_min=T_S_MIN, **track_kw):
    """DE objective over Table 6.1 genes: sum over ``scenarios`` of MAE [cm/s] (minimised);
    ``t_s_min`` (s): the control period's floor (``decode_ch6``)."""
    scenarios = tuple(map(tuple, scenarios))

    def host(x):
        x = np.asarray(x, np.float32)
        flat = jnp.asarray(x.reshape(-1, 5), jnp.result_type(float))
        params = decode_ch6(flat, t_s_min=t_s_min)
        out = run_controllers(params, initial_state(weight_key, params), scenarios, reference, duration,
                              **track_kw)
        total = np.sum(out["mae"], axis=1) / CM  # NaN if any scenario diverged
        return total.astype(np.float32).reshape(x.shape[:-1])

    def fn(x):
        return jax.pure_callback(host, jax.ShapeDtypeStruct(x.shape[:-1], jnp.float32), x,
                                 vmap_method="expand_dims")

    return Problem(name, 5, fn, info=dict(scenarios=scenarios, reference=reference, duration=duration))


def describe(params: MFACParams, member: int = 0) -> dict:
    """Table 6.1 values (T_s s, e_b cm/s, N, K_c, eta) of member ``member`` of a batch."""
    v = lambda x: np.asarray(x).reshape(-1)[member].item()
    return dict(t_s=v(params.t_out), e_b_cm_s=v(params.e_b) / CM, n=int(v(params.n_inputs)), k_c=v(params.k_c),
                eta=v(params.eta))


@functools.lru_cache(maxsize=4)
def pid_baseline(duration=60.0, k_p_grid=(2.0, 5.0, 10.0, 20.0, 40.0), k_i_grid=(2.0, 5.0, 10.0, 20.0, 40.0),
                 t_s=0.1, segments=SIM["segments"]):
    """PID (k_p [Hz/(m/s)], k_i [Hz/(m/s)/s], k_d = 0) tuned on the default fin and the
    chapter-6 reference by grid search (one batched call). Returns (PIDParams, mae m/s)."""
    kp, ki = np.meshgrid(np.asarray(k_p_grid, float), np.asarray(k_i_grid, float), indexing="ij")
    kp, ki = kp.ravel(), ki.ravel()
    params = jax.vmap(lambda a, b: PIDParams.create(k_p=1.0, k_i=1.0, t_s=t_s).replace(k_p=a, k_i=b))(
        jnp.asarray(kp), jnp.asarray(ki))
    state = jax.vmap(pid_init)(params)
    out = run_controllers(params, state, [(100, 100)], "ch6", duration, kind="pid", segments=segments)
    i = int(np.nanargmin(out["mae"][:, 0]))
    best = jax.tree.map(lambda x: x[i : i + 1], params)
    return best, float(out["mae"][i, 0])


def plot_tracking(ax_pair, record, title, switch_time=None):
    """Fig. 6.5 style: r (dashed), y, e on the first axis; u on the second (if given)."""
    t, r, y, u = (np.asarray(record[k]) for k in ("t", "r", "y", "u"))
    ax = ax_pair[0]
    ax.plot(t, r / CM, "--", color="tab:orange", label="r (reference)")
    ax.plot(t, y / CM, color="tab:blue", label="y (measured)")
    ax.plot(t, (r - y) / CM, color="tab:red", lw=0.8, label="e")
    if switch_time is not None and math.isfinite(switch_time):
        ax.axvline(switch_time, color="orange", lw=2, alpha=0.6)
    ax.set_ylabel("speed (cm/s)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="upper right")
    if len(ax_pair) > 1 and ax_pair[1] is not None:
        ax_pair[1].plot(t, u, color="k", lw=0.8)
        ax_pair[1].set_ylabel("u (Hz)")
        ax_pair[1].grid(alpha=0.3)
    ax_pair[-1].set_xlabel("time (s)")


def mae_halves(record, split=60.0):
    """MAE [m/s] of a record before and after ``split`` s (the 120 s repetition test)."""
    t, r, y = (np.asarray(record[k]) for k in ("t", "r", "y"))
    err = np.abs(r - y)
    return float(np.mean(err[..., t[..., :] < split])), float(np.mean(err[..., t[..., :] >= split]))


#: DE settings of section 6.2.3 and the full / quick run sizes shared by 6.2, 6.3 and 6.5.
DE_FULL = dict(runs=20, population=50, generations=150, duration=60.0, differential_weight=0.8,
               crossover_rate=0.7, checkpoint_every=2, t_s_min=T_S_MIN, **SIM)
DE_QUICK = dict(DE_FULL, runs=1, population=6, generations=2, duration=10.0)
#: The settings of the DE that :func:`evolved_controller` runs only when no controller is found.
DE_SEARCH = ("runs", "population", "generations", "differential_weight", "crossover_rate", "checkpoint_every")


def evolve(cfg, out_dir, key, scenarios, tag):
    """DE/best/2/bin on Table 6.1 genes against ``scenarios`` (see :func:`tracking_problem`).

    Returns dict(genes [R, 5] best of each run, fitness [R] cm/s (sum of MAE), best_per_gen
    [G, R], best index, params (decoded best of every run, batch R), weight_key)."""
    from ...search import DE, run
    from ..common import checkpoint

    k_weights, k_search = jax.random.split(key)
    prob = tracking_problem(f"mfac-{tag}", scenarios, k_weights, "ch6", float(cfg["duration"]),
                            t_s_min=float(cfg.get("t_s_min", T_S_MIN)), dt=float(cfg["dt"]),
                            segments=int(cfg["segments"]))
    algo = DE(int(cfg["population"]), 5)
    res = run(algo, prob, k_search, int(cfg["generations"]), int(cfg["runs"]),
              params=algo.default_params(float(cfg["differential_weight"]), float(cfg["crossover_rate"])),
              **checkpoint(cfg, out_dir, tag))
    genes = np.asarray(res.state.best_genome, float)
    fitness = np.asarray(res.state.best_fitness, float)
    return dict(genes=genes, fitness=fitness, best_per_gen=np.asarray(res.best[..., 0]),
                best=int(np.nanargmin(fitness)), params=decode(jnp.asarray(genes), cfg), weight_key=k_weights)


def load_controller(path):
    """(genes [5], weight key data) of an evolved controller saved by 6.2 / 6.3 / 6.5
    (``controller.json``), or None if the file does not exist."""
    import json
    from pathlib import Path

    p = Path(path)
    if not p.exists():
        return None
    d = json.loads(p.read_text())
    return np.asarray(d["genes"], float), np.asarray(d["weight_key"], np.uint32)


def save_controller(path, genes, weight_key, **extra):
    import json
    from pathlib import Path

    data = dict(genes=np.asarray(genes, float).tolist(),
                weight_key=np.asarray(jax.random.key_data(weight_key)).tolist(), **extra)
    Path(path).write_text(json.dumps(data, indent=1, default=float))


def evolved_controller(cfg, out_dir, key, source_id, scenarios):
    """The best controller of experiment ``source_id`` (6.2 / 6.3 / 6.5): read from
    ``cfg['controller_from']`` (default the sibling results directory ``../<source_id>``
    or ``../<source_id>-quick``), else evolved here with ``cfg`` (quick DE settings).
    Returns (params batch 1, state batch 1, provenance string)."""
    from pathlib import Path

    mode = "-quick" if cfg.get("quick_mode") else ""
    src = Path(cfg.get("controller_from") or (Path(out_dir).parent / f"{source_id}{mode}" / "controller.json"))
    found = load_controller(src)
    if found is not None:
        genes, kd = found
        wk = jax.random.wrap_key_data(jnp.asarray(kd))
        how = f"read from {source_id}/controller.json" if not cfg.get("controller_from") else f"read from {src.name}"
        from .. import note_source

        note_source(source_id, src.parent)
    else:
        ev = evolve(cfg, out_dir, key, scenarios, f"evolved-{source_id}")
        genes, wk = ev["genes"][ev["best"]], ev["weight_key"]
        how = f"evolved here ({cfg['runs']} x {cfg['population']} x {cfg['generations']}; no {source_id} controller)"
    params = decode(jnp.asarray(genes)[None], cfg)
    return params, initial_state(wk, params), how


def test_battery(params, state, duration=60.0, **track_kw):
    """The test cases of section 6.4 for a batch of controllers: MAE [cm/s] on the default
    fin, on the reference repeated to 2 x duration (second half), on the novel fins of
    Figs 6.9-6.12 and on the alternating reference (Fig. 6.11). Returns (names, mae [C, T],
    records {name: record with leaves [C, samples]})."""
    names, cols, recs = [], [], {}
    base = run_controllers(params, state, [(100, 100)] + list(NOVEL_TESTS.values()), "ch6", duration, **track_kw)
    for j, name in enumerate(["default fin"] + list(NOVEL_TESTS)):
        names.append(name)
        cols.append(base["mae"][:, j] / CM)
        recs[name] = {k: v[:, j] for k, v in base["record"].items()}
    rep = run_controllers(params, state, [(100, 100)], "ch6_repeated", 2 * duration, **track_kw)
    rec = {k: v[:, 0] for k, v in rep["record"].items()}
    second = np.asarray([mae_halves({k: v[i] for k, v in rec.items()}, duration)[1]
                         for i in range(rec["t"].shape[0])])
    names.append("repeated reference, second half")
    cols.append(np.where(np.isfinite(rep["mae"][:, 0]), second, np.nan) / CM)
    recs[names[-1]] = rec
    alt = run_controllers(params, state, [(100, 100)], "alternating", duration, **track_kw)
    names.append("alternating reference")
    cols.append(alt["mae"][:, 0] / CM)
    recs[names[-1]] = {k: v[:, 0] for k, v in alt["record"].items()}
    return names, np.stack(cols, axis=1), recs


def plot_battery(path, names, records, member, title):
    """One tracking panel per test case (Figs 6.7-6.12) for controller ``member``."""
    from ..common import pyplot

    plt = pyplot()
    n = len(names)
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.3 * n), squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        plot_tracking([ax], {k: v[member] for k, v in records[name].items()}, name)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
