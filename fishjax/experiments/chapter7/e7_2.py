"""Experiment 7.2: boundary scenario selection (section 7.3.1, Table 7.2, Fig. 7.6).

The one-at-a-time limits of the base fin (1 mm, 1 mm, 0.5 MPa steps; the depth follows
length / 3 when the length shrinks, as Table 7.2's 6.0 x 2.0 cm) give the boundary scenarios
(base reference); the Mode Discovery Algorithm adds them one per iteration in random order.
Saves the limits (``boundary.npz``), the runs (``data.npz``) and the mode (``mode.*``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import modes
from ...units import CM, GPA
from .. import draw, figures, register
from ..common import pyplot
from . import MDA_FULL, MDA_QUICK, boundary, plot_convergence, run_discovery, save_discovery

SHOW = {"length": 1 / CM, "depth": 1 / CM, "modulus": 1 / GPA}
UNIT = {"length": "cm", "depth": "cm", "modulus": "GPa"}


def plot_limits(path, data):
    """Fig. 7.6: feasibility along each parameter line through the base (data.npz's
    ``line_<name>``, ``line_<name>_feasible`` and ``limits_<name>``)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12, 2.8))
    for ax, name in zip(axes, modes.FIN):
        x, ok = np.asarray(data[f"line_{name}"]) * SHOW[name], np.asarray(data[f"line_{name}_feasible"], bool)
        ax.scatter(x[~ok], np.zeros((~ok).sum()), s=4, c="0.7", label="infeasible")
        ax.scatter(x[ok], np.zeros(ok.sum()), s=4, c="tab:blue", label="feasible")
        lo, hi = data[f"limits_{name}"]
        ax.axvspan(lo * SHOW[name], hi * SHOW[name], color="tab:red", alpha=0.15, label="limits")
        ax.set_yticks([])
        ax.set_xlabel(f"{name} ({UNIT[name]})")
    axes[0].legend(fontsize=7)
    fig.suptitle("7.2 one-at-a-time feasibility limits of the base fin (Fig. 7.6)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@register("7.2", "boundary selection: one-at-a-time limits (Table 7.2, Fig. 7.6) and mode discovery with them",
          full=MDA_FULL, quick=MDA_QUICK,
          model=("fin", "chapter7_fish_body", "simulink_servo", "chapter7_loops", "mfac"), cost_rank=210)
def boundary_selection(cfg, out_dir: Path, key):
    b = boundary(cfg)
    np.savez(out_dir / "boundary.npz", names=np.asarray(b["names"]), scenarios=b["scenarios"],
             tested=b["tested"], tested_feasible=b["tested_feasible"])
    run = run_discovery(cfg, out_dir, key, modes.BoundarySelection(b["scenarios"][1:]))
    _, data = save_discovery(out_dir, run, cfg, b["tested"], b["tested_feasible"])
    lines = {f"line_{n}": np.asarray(b["axes"][n][0]) for n in modes.FIN}
    lines.update({f"line_{n}_feasible": np.asarray(b["axes"][n][1], bool) for n in modes.FIN})
    files = draw("7.2", dict(data, **lines, **{f"limits_{n}": np.asarray(b["limits"][n]) for n in modes.FIN}), cfg,
                 out_dir)
    show = {n: [v * SHOW[n] for v in b["limits"][n]] for n in modes.FIN}
    return dict(limits=show, limit_units=UNIT, scenario_names=b["names"],
                best_cost_pct=(100 * run.best_cost / modes.FULL_SCALE).tolist(),
                files=["summary.json", "boundary.npz", "mode.npz", "mode.json", *files])


@figures("7.2")
def boundary_figures(data, cfg, out_dir: Path):
    """limits.png (Fig. 7.6) and convergence.png."""
    plot_limits(out_dir / "limits.png", data)
    plot_convergence(out_dir / "convergence.png", data["best_per_generation"],
                     f"7.2 boundary selection: {cfg['runs']} runs x {cfg['population']}")
    return ["limits.png", "convergence.png"]
