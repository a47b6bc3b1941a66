"""Experiment 7.3: the simultaneous parameter sweep (section 7.3.2, Fig. 7.7).

Every fin of a grid over length (2-20 cm), depth (0.5-4 cm) and Young's modulus (0.1-3.0 GPa)
gets the feasibility test (section 7.2.2). Grid: 1 mm in length and depth as the text;
the modulus at ``modulus_step`` (0.1 GPa: 30 levels). The text's 0.5 MPa modulus step over
the whole range would be 5,801 levels x 4,799 (length, depth) pairs = 2.8e7 fins, and the
dissertation's own count (62,068) shows it did not sweep that either (62,068 = 4 x 59 x 263
suggests 59 modulus levels, 0.05 GPa, on 1,052 fin shapes of unstated range). Fins with
length < 3 x depth are outside the fin model and count as infeasible without a swim.
Writes ``sweep.npz`` (grid + feasibility + speeds) and ``sweep.json`` (counts, wall time).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ... import modes
from .. import draw, figures, register
from . import DAMAGED_FIN, feasibility_settings, plot_projections


def grid(length_step, depth_step, modulus_step):
    """All (length, depth, modulus) combinations [n, 3] (SI) of the Table 7.3 box."""
    lo, hi = np.asarray(modes.CHAPTER7.lower[:3]), np.asarray(modes.CHAPTER7.upper[:3])
    axes = [lo[i] + s * np.arange(int(np.floor((hi[i] - lo[i]) / s + 1e-9)) + 1)
            for i, s in enumerate((length_step, depth_step, modulus_step))]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3), axes


def one_at_a_time_box(fins, ok, base=modes.CHAPTER7.base[:3]):
    """The limits along the three lines through the base (boundary selection read off the
    sweep, the length line keeping depth = min(base, length / 3) is not on the grid, so the
    length line keeps the base depth): {name: (lo, hi)}."""
    box = {}
    for j, name in enumerate(modes.FIN):
        others = [i for i in range(3) if i != j]
        on = np.all(np.isclose(fins[:, others], np.asarray(base)[others], rtol=1e-6), axis=1)
        v, f = fins[on, j], ok[on]
        order = np.argsort(v)
        v, f = v[order], f[order]
        lo, hi = modes.contiguous_span(f, int(np.argmin(np.abs(v - base[j]))))
        box[name] = (float(v[lo]), float(v[hi]))
    return box


@register("7.3", "simultaneous parameter sweep over fin length, depth and modulus (Fig. 7.7)",
          full=dict(length_step=1e-3, depth_step=1e-3, modulus_step=0.1e9, chunk=16384),
          quick=dict(length_step=2e-2, depth_step=7e-3, modulus_step=0.725e9, chunk=16384, feasibility_duration=6.0,
                     feasibility_window=2.0),
          model=("fin", "chapter7_fish_body", "simulink_servo", "chapter7_loops"), cost_rank=180)
def sweep(cfg, out_dir: Path, key):
    fins, axes = grid(float(cfg["length_step"]), float(cfg["depth_step"]), float(cfg["modulus_step"]))
    t0 = time.time()
    r = modes.fin_feasibility(fins[:, 0], fins[:, 1], fins[:, 2], chunk=int(cfg["chunk"]),
                              progress=bool(cfg.get("progress", True)), **feasibility_settings(cfg))
    wall = time.time() - t0
    ok = r["feasible"]
    np.savez_compressed(out_dir / "sweep.npz", fins=fins, feasible=ok, acting=r["acting"].astype(np.int8),
                        reaches=r["reaches"], aspect_ok=r["aspect_ok"], diverged=r["diverged"],
                        speed=r["speed"].astype(np.float32))
    files = draw("7.3", dict(fins=fins, feasible=ok), cfg, out_dir)
    box = one_at_a_time_box(fins, ok)
    in_box = modes.inside_box(fins, box, modes.FIN)
    n_sim = int(r["aspect_ok"].sum())
    info = dict(grid_points=int(len(fins)), simulated_fins=n_sim, swims=3 * n_sim, feasible=int(ok.sum()),
                diverged=int(r["diverged"].sum()), reverse_acting=int(np.sum(ok & (r["acting"] < 0))),
                switching=int(np.sum(r["aspect_ok"] & ~r["diverged"] & (r["acting"] == 0))),
                sweep_wall_s=round(wall, 1), one_at_a_time_box=box,
                steps=dict(length_m=cfg["length_step"], depth_m=cfg["depth_step"], modulus_pa=cfg["modulus_step"]))
    (out_dir / "sweep.json").write_text(json.dumps(info, indent=1, default=float))
    probe = bool(modes.fin_feasibility(*DAMAGED_FIN, **feasibility_settings(cfg))["feasible"][0])  # section 7.3.1's example, off the grid
    return dict(feasible_in_box=int((ok & in_box).sum()), damaged_fin_feasible=probe, **info,
                files=["summary.json", "sweep.npz", "sweep.json", *files])


@figures("7.3")
def sweep_figures(data, cfg, out_dir: Path):
    """sweep.png: the feasible fins' projections with the one-at-a-time limits (Fig. 7.7)."""
    fins, ok = data["fins"], data["feasible"]
    plot_projections(out_dir / "sweep.png", fins, ok, f"7.3 parameter sweep: {len(fins)} fins, {int(ok.sum())} "
                     "feasible; red: one-at-a-time limits (Fig. 7.7)", box=one_at_a_time_box(fins, ok), sizes=(1, 2))
    return ["sweep.png"]
