"""Experiment 3.10: irregular fins (section 3.4, Fig. 3.15, Table 3.2, Figs 3.16-3.18).

Five DE/best/2/bin treatments evolve a 5-segment fin on the chapter-6/7 Simulink fish
(``robots.chapter7_fish_body``; section 3.4 uses the Simulink model, and its baseline, 7.8 cm,
3 GPa, 22.1 cm/s, is chapter 7's base system, docs/irregular_fins.md) together with
the sinusoid's amplitude and frequency, for maximum mean speed:

- ``baseline``: one length (every segment), one depth, one modulus (every joint): the
  rectangular, uniform fin, the control treatment;
- ``depth`` / ``length`` / ``flexibility``: that one kind per segment (D1..D5, L1..L5) or
  per joint (E1..E4), the others shared as in the baseline;
- ``irregular``: all three per segment / joint (16 genes).

Each treatment's space contains the baseline's (a shared value is the per-part genes all
equal), so differences come from the freedom, not from the ranges. Ranges (the section is
silent; docs/irregular_fins.md): Table 4.1 of the same Simulink model, per segment: length
0.6-3.0 cm (a 3-15 cm fin), depth 1-5 cm, Young's modulus 0.1-3 GPa, amplitude 0.08-0.5
rad, frequency 0.5-3 Hz; the elongation limit (sum of lengths >= 3 x deepest segment,
section 3.4 / eq. 4.1) is a DE constraint (Deb's rule). Evaluation (also silent): chapter
4's 10 s swim, mean speed over the last 5 s.
"""
from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ...control.signals import Sinusoid
from ...design import fish_problem
from ...genes import GeneSpace
from ...physics import DEFAULT_DT, Fish, aspect_margin, irregular_fin
from ...physics.model import NO_RATE_LIMIT, Servo
from ...robots import chapter7_fish_body
from ...search import DE, Problem, run
from ...units import CM, GPA, to_deg
from ...verdicts import TABLE_3_2  # cm/s
from .. import draw, figures, register, swims
from ..common import checkpoint, pyplot

N_SEGMENTS = 5  # section 3.4: five segments in every experiment
MIN_ASPECT = 3.0  # fin length >= 3 x height (section 3.4, eq. 4.1)
RANGES = dict(  # SI; Table 4.1 (same Simulink model), lengths per segment (3-15 cm fin / 5)
    length=(0.6 * CM, 3.0 * CM),  # m, per segment
    depth=(1.0 * CM, 5.0 * CM),  # m, per segment
    modulus=(0.1 * GPA, 3.0 * GPA),  # Pa, per joint
    amplitude=(0.08, 0.5),  # rad
    frequency=(0.5, 3.0),  # Hz
)
PARTS = (("L", "length", N_SEGMENTS), ("D", "depth", N_SEGMENTS), ("E", "modulus", N_SEGMENTS - 1))
TREATMENTS = {  # which parts get one gene per segment / joint (the rest share one gene)
    "baseline": (),
    "depth": ("D",),
    "length": ("L",),
    "flexibility": ("E",),
    "irregular": ("L", "D", "E"),
}


def gene_space(per_part=()) -> GeneSpace:
    """Genes of one treatment: ``L`` or ``L1..L5`` (m), ``D`` or ``D1..D5`` (m), ``E`` or
    ``E1..E4`` (Pa), then ``amplitude`` (rad) and ``frequency`` (Hz)."""
    table = {}
    for prefix, kind, count in PARTS:
        names = [f"{prefix}{i + 1}" for i in range(count)] if prefix in per_part else [prefix]
        table.update({name: RANGES[kind] for name in names})
    table.update(amplitude=RANGES["amplitude"], frequency=RANGES["frequency"])
    return GeneSpace.create(table)


GENES = {name: gene_space(parts) for name, parts in TREATMENTS.items()}
BASELINE_GENES, DEPTH_GENES, LENGTH_GENES, FLEXIBILITY_GENES, IRREGULAR_GENES = GENES.values()


def morphology(params: dict):
    """Decoded genes -> (lengths [..., 5] m, depths [..., 5] m, moduli [..., 4] Pa); a shared
    gene (``L``) fills every segment."""
    out = []
    for prefix, _, count in PARTS:
        if f"{prefix}1" in params:
            out.append(jnp.stack([params[f"{prefix}{i + 1}"] for i in range(count)], axis=-1))
        else:
            shared = jnp.asarray(params[prefix])
            out.append(jnp.broadcast_to(shared[..., None], shared.shape + (count,)))
    return tuple(out)


def design(params: dict, rate_limit: float = NO_RATE_LIMIT):
    """Decoded genes ``{name: [N]}`` -> (Fish batch, Sinusoid batch) of N chapter-7-body fish
    on a servo of ``rate_limit`` rad/s (default: the Simulink model's, none)."""
    lengths, depths, moduli = morphology(params)
    fin = irregular_fin(lengths, depths, moduli=moduli, min_aspect=0.0)  # elongation: a constraint
    return Fish(chapter7_fish_body(), fin, Servo(rate_limit=rate_limit)), Sinusoid(params["amplitude"], params["frequency"])


def elongation_constraint(space: GeneSpace):
    """g(genomes [P, D]) = (3 x deepest - total length) in cm, [P, 1]; g <= 0 feasible."""

    def g(genomes):
        lengths, depths, _ = morphology(space.decode(genomes))
        return (-aspect_margin(lengths, depths, MIN_ASPECT) / CM)[..., None]

    return g


def problem(name: str, cfg) -> Problem:
    """Maximise mean speed of treatment ``name`` subject to the elongation constraint."""
    space = GENES[name]
    rate_limit = float(cfg.get("rate_limit", NO_RATE_LIMIT))
    if not 0.0 < rate_limit <= NO_RATE_LIMIT:
        raise ValueError(f"rate_limit must lie in (0, {NO_RATE_LIMIT:g}] rad/s, got {rate_limit!r}")
    swim = fish_problem(lambda p: design(p, rate_limit), space, "speed", name=f"3.10-{name}",
                        duration=float(cfg["duration"]), window_start=float(cfg["window_start"]),
                        max_dt=float(cfg.get("dt", DEFAULT_DT)))
    g = elongation_constraint(space)
    return Problem(swim.name, swim.num_dims, lambda x: (swim.fn(x), g(x)), num_constraints=1,
                   maximize=True, info=swim.info, space=space)


# dt: 1 ms (the simulator default); 2 ms lets ~1 % of feasible length-treatment fins (short,
# thin, stiff segments: chain modes near 3000 rad/s) diverge, 1 ms ~0.1 % (docs/irregular_fins.md)
# rate_limit (rad/s): the servo. Section 3.4 runs "a numerical simulation, in Simulink, based
# on the dynamics described in Section 3.1", the model of which chapter 4 says "the dynamic
# model itself does not limit power supplied at the base of the caudal fin": no rate limit,
# as on chapters 4, 6 and 7 (docs/irregular_fins.md; the prototype's limit is a sensitivity queue)
IRREGULAR_FULL = dict(runs=40, population=100, generations=100, duration=10.0, window_start=5.0, dt=1e-3,
                      treatments=list(TREATMENTS), rate_limit=NO_RATE_LIMIT)
IRREGULAR_QUICK = dict(IRREGULAR_FULL, runs=2, population=6, generations=2, duration=2.0, window_start=1.0, dt=2e-3)


@register("3.10", "irregular fins: DE on per-segment length, depth, flexibility (Table 3.2)",
          full=IRREGULAR_FULL, quick=IRREGULAR_QUICK, model=("fin", "chapter7_fish_body"), cost_rank=160)
def irregular_fins(cfg, out_dir: Path, key):
    """DE/best/2/bin (F 0.8, CR 0.7), ``population`` x ``generations`` x ``runs`` per
    treatment; fitness = mean speed over [window_start, duration] s. Writes data.npz, the
    best fins, best-speed boxplots, evolved-parameter boxplots and convergence."""
    runs, pop, gens = int(cfg["runs"]), int(cfg["population"]), int(cfg["generations"])
    names = [str(t) for t in cfg["treatments"]]
    unknown = sorted(set(names) - set(TREATMENTS))
    if unknown:
        raise ValueError(f"treatments must be among {list(TREATMENTS)}, got {unknown}")
    data, results = {}, {}
    for i, name in enumerate(names):
        space = GENES[name]
        res = run(DE(pop, space.size), problem(name, cfg), jax.random.fold_in(key, i), gens, runs,
                  **checkpoint(cfg, out_dir, name))
        genomes = np.asarray(res.state.best_genome)  # [R, D]
        best_cm_s = -np.asarray(res.state.best_fitness) * 100  # cm/s
        best_cm_s = np.where(np.asarray(res.state.best_cv) > 0, np.nan, best_cm_s)  # never feasible: no speed
        lengths, depths, moduli = (np.asarray(a) for a in morphology(space.decode(genomes)))
        params = {k: np.asarray(v) for k, v in space.decode(genomes).items()}
        results[name] = dict(space=space, speed=best_cm_s, lengths=lengths, depths=depths, moduli=moduli,
                             params=params, per_gen=res.best[..., 0] * 100)
        data.update({f"{name}_genomes": genomes, f"{name}_gene_names": np.asarray(space.names),
                     f"{name}_best_speed_cm_s": best_cm_s, f"{name}_best_per_generation_cm_s": res.best[..., 0] * 100,
                     f"{name}_feasible_fraction": res.feasible_fraction,
                     f"{name}_lengths_m": lengths, f"{name}_depths_m": depths, f"{name}_moduli_pa": moduli,
                     f"{name}_amplitude_rad": params["amplitude"], f"{name}_frequency_hz": params["frequency"]})
    files = ["summary.json", *draw("3.10", dict(treatments=np.asarray(names), **data), cfg, out_dir)]

    table = []
    finite = {n: r["speed"][np.isfinite(r["speed"])] for n, r in results.items()}
    best = {n: float(v.max()) if v.size else float("nan") for n, v in finite.items()}
    for name, r in results.items():
        k = int(np.nanargmax(r["speed"])) if np.isfinite(best[name]) else 0
        table.append(dict(
            treatment=name, genes=list(r["space"].names), best_speed_cm_s=best[name],
            median_best_speed_cm_s=float(np.median(finite[name])) if finite[name].size else float("nan"), dissertation_cm_s=TABLE_3_2[name],
            best_lengths_cm=(r["lengths"][k] / CM).tolist(), best_depths_cm=(r["depths"][k] / CM).tolist(),
            best_moduli_gpa=(r["moduli"][k] / GPA).tolist(), best_amplitude_deg=float(to_deg(r["params"]["amplitude"][k])),
            best_frequency_hz=float(r["params"]["frequency"][k]), per_run_best_speed_cm_s=r["speed"].tolist(),
        ))
    return dict(table=table, files=files,
                ranges={k: list(v) for k, v in RANGES.items()},
                mapping="genes linear in RANGES (SI; per segment / joint); constraint sum(L) >= 3 max(D)")


# ---------------------------------------------------------------------------------- figures


@swims("3.10", duration=3.0, record_dt=0.02)
def irregular_swim(data, cfg, directory, duration, record_dt):
    """The ``irregular`` treatment's best fin (the fastest run's) swimming its evolved
    sinusoid from rest for ``duration`` s; played at half speed from 1 s on."""
    from ...plot import open_loop

    name = "irregular"
    speeds = data[f"{name}_best_speed_cm_s"]
    k = int(np.nanargmax(speeds))
    params = {g: jnp.asarray(v[k]) for g, v in GENES[name].decode(data[f"{name}_genomes"]).items()}
    fish, controller = design(params, float(cfg.get("rate_limit", NO_RATE_LIMIT)))
    lengths = ", ".join(f"{x / CM:.1f}" for x in np.asarray(fish.fin.segment_length))
    title = (f"3.10 best irregular fin ({speeds[k]:.1f} cm/s): segments {lengths} cm, "
             f"{to_deg(params['amplitude']):.0f} deg at {params['frequency']:.2f} Hz")
    return open_loop(fish, controller, duration, record_dt, max_dt=float(cfg.get("dt", DEFAULT_DT)), title=title,
                     start=1.0, playback=0.5)


def _results(data):
    """Per treatment, what the figures show, from data.npz: its gene space, the runs' best
    speeds (cm/s), fins (m, Pa), decoded genes and the per-generation bests (cm/s)."""
    out = {}
    for name in (str(t) for t in data["treatments"]):
        space = GENES[name]
        out[name] = dict(space=space, speed=data[f"{name}_best_speed_cm_s"], lengths=data[f"{name}_lengths_m"],
                         depths=data[f"{name}_depths_m"], moduli=data[f"{name}_moduli_pa"],
                         params={k: np.asarray(v) for k, v in space.decode(data[f"{name}_genomes"]).items()},
                         per_gen=data[f"{name}_best_per_generation_cm_s"])
    return out


@figures("3.10")
def irregular_figures(data, cfg, out_dir: Path):
    """best_fins.png, best_speeds.png, convergence.png and evolved_<treatment>.png."""
    results = _results(data)
    _plot_fins(results, out_dir / "best_fins.png")
    _plot_speeds(results, out_dir / "best_speeds.png",
                 f"DE {cfg['population']} x {cfg['generations']}, {cfg['runs']} runs, {cfg['duration']:g} s swims")
    _plot_convergence(results, out_dir / "convergence.png")
    for name, r in results.items():
        _plot_parameters(name, r, out_dir / f"evolved_{name}.png")
    return ["best_fins.png", "best_speeds.png", "convergence.png", *(f"evolved_{n}.png" for n in results)]


def _plot_fins(results, path):
    """Each treatment's best fin in side view: segments as outlines (length x depth, cm),
    joints labelled with their modulus (GPa)."""
    plt = pyplot()
    fig, axes = plt.subplots(len(results), 1, figsize=(7, 1.6 * len(results) + 0.6), sharex=True, squeeze=False)
    for ax, (name, r) in zip(axes[:, 0], results.items()):
        ok = np.isfinite(r["speed"])
        if not ok.any():
            ax.set_title(f"{name}: no feasible fin", fontsize=9)
            continue
        k = int(np.nanargmax(r["speed"]))
        l, d, e = r["lengths"][k] / CM, r["depths"][k] / CM, r["moduli"][k] / GPA
        x = np.concatenate([[0.0], np.cumsum(l)])
        for i in range(len(l)):
            ax.add_patch(plt.Rectangle((x[i], -d[i] / 2), l[i], d[i], fill=True, fc="C0", alpha=0.25, ec="C0", lw=1.2))
        for j, ej in enumerate(e):
            ax.text(x[j + 1], 0.0, f"{ej:.2g}", ha="center", va="center", fontsize=7, color="k")
        ax.plot([0, 0], [-0.5, 0.5], "k-", lw=3)  # hinge
        ax.set_ylim(-2.7, 2.7)
        ax.set_aspect("equal")
        ax.set_ylabel("depth (cm)", fontsize=8)
        p = r["params"]
        ax.set_title(f"{name}: {r['speed'][k]:.2f} cm/s, {to_deg(p['amplitude'][k]):.0f} deg, "
                     f"{p['frequency'][k]:.2f} Hz (joint labels: E in GPa)", fontsize=9)
    axes[-1, 0].set_xlim(-0.3, 15.3)
    axes[-1, 0].set_xlabel("distance from the hinge (cm)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _plot_speeds(results, path, title):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    names = list(results)
    ax.boxplot([r["speed"][np.isfinite(r["speed"])] for r in results.values()], tick_labels=names)
    ax.plot(range(1, len(names) + 1), [TABLE_3_2[n] for n in names], "r*", ms=10, label="Table 3.2 (dissertation)")
    ax.set_ylabel("best mean speed per run (cm/s)")
    ax.set_yscale("log")
    ax.set_title(f"3.10 irregular fins: {title}", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _plot_convergence(results, path):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, r in results.items():
        g = np.arange(1, r["per_gen"].shape[0] + 1)
        ax.plot(g, np.nanmedian(r["per_gen"], axis=1), label=name)
    ax.set_xlabel("generation")
    ax.set_ylabel("median over runs of the population best (cm/s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _plot_parameters(name, r, path):
    """Boxplots over runs of the best genome's parameters (Figs 3.16-3.18): lengths and
    depths (cm), moduli (GPa), amplitude (deg), frequency (Hz)."""
    plt = pyplot()
    p = r["params"]
    groups = []
    for prefix, kind, _ in PARTS:
        keys = [k for k in r["space"].names if k.rstrip("0123456789") == prefix]
        scale = 1 / GPA if kind == "modulus" else 1 / CM
        unit = "GPa" if kind == "modulus" else "cm"
        groups.append((f"{kind} ({unit})", keys, scale, RANGES[kind]))
    groups.append(("amplitude (deg)", ["amplitude"], to_deg(1.0), RANGES["amplitude"]))
    groups.append(("frequency (Hz)", ["frequency"], 1.0, RANGES["frequency"]))
    fig, axes = plt.subplots(1, len(groups), figsize=(2.1 * len(groups) + 1.5, 3.4),
                             gridspec_kw=dict(width_ratios=[max(len(g[1]), 1.5) for g in groups]))
    for ax, (label, keys, scale, (lo, hi)) in zip(axes, groups):
        ax.boxplot([np.asarray(p[k]) * scale for k in keys], tick_labels=keys)
        ax.set_ylim(lo * scale, hi * scale)
        ax.set_title(label, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    fig.suptitle(f"3.10 {name}: best genome of each run (axes span the gene ranges)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
