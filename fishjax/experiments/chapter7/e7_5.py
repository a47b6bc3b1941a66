"""Experiment 7.5: Table 7.4, boundary vs volume controllers (section 7.3.3).

The best controller of every 7.2 (boundary) and 7.4 (volume) run is tracked on each boundary
scenario (base reference) and on 100 random feasible scenarios inside each mode (fin inside
the boundary box / inside the volume mode, random Table 7.3 reference). MAE in % of 20 cm/s.
The claim "volume is equal or better in every case" is tested per row over the runs with a
one-sided Mann-Whitney U test (alpha 0.05): it fails where the boundary controllers are
significantly better. The overall best controller of each method (the dissertation's table)
is reported beside it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ... import modes
from .. import draw, figures, register
from ..common import pyplot
from . import MDA_FULL, MDA_QUICK, feasible_fn, sibling, tracking


def random_feasible(rng, n, inside, feasible, box=None, batch=200, max_tries=200):
    """``n`` random Table 7.3 scenarios whose fin satisfies ``inside`` and is feasible; fins
    drawn uniformly in ``box`` ({name: (lo, hi)}, default Table 7.3's), references in Table 7.3."""
    got = []
    for _ in range(max_tries):
        cand = modes.CHAPTER7.sample(rng, batch)
        if box is not None:
            lo, hi = (np.asarray([box[n][i] for n in modes.FIN]) for i in (0, 1))
            cand[:, :3] = lo + rng.random((batch, 3)) * (hi - lo)
        cand = cand[inside(cand[:, :3])]
        if len(cand):
            got.append(cand[np.asarray(feasible(cand), bool)])
        if sum(map(len, got)) >= n:
            break
    out = np.concatenate(got) if got else np.zeros((0, len(modes.CHAPTER7.names)))
    if len(out) < n:
        raise RuntimeError(f"found only {len(out)} of {n} feasible scenarios inside the mode in {max_tries} x {batch} draws")
    return out[:n]


@register("7.5", "Table 7.4: boundary vs volume controllers on the boundary scenarios and random ones in each mode",
          full=dict(MDA_FULL, random_scenarios=100), quick=dict(MDA_QUICK, random_scenarios=4), requires=("7.2", "7.4"),
          model=("fin", "chapter7_fish_body", "simulink_servo", "chapter7_loops", "mfac"), cost_rank=230)
def table_7_4(cfg, out_dir: Path, key):
    with np.load(sibling(out_dir, "7.2", cfg, "data.npz")) as z:
        g_b = z["best_genes"]
    with np.load(sibling(out_dir, "7.2", cfg, "boundary.npz")) as z:
        names, scen = [str(n) for n in z["names"]], z["scenarios"]
    with np.load(sibling(out_dir, "7.4", cfg, "data.npz")) as z:
        g_v = z["best_genes"]
    bmode = modes.Mode.load(sibling(out_dir, "7.2", cfg, "mode.json").with_suffix(""))
    vmode = modes.Mode.load(sibling(out_dir, "7.4", cfg, "mode.json").with_suffix(""))
    box = bmode.box()
    in_box = lambda f: modes.inside_box(f, box, modes.FIN)
    rng = np.random.default_rng(np.asarray(__import__("jax").random.key_data(key)).tolist())
    n = int(cfg["random_scenarios"])
    feas = feasible_fn(cfg)
    rand_b = random_feasible(rng, n, in_box, feas, box=box)
    rand_v = random_feasible(rng, n, vmode.contains, feas)
    cases = list(scen) + list(rand_b) + list(rand_v)
    genes = np.concatenate([g_b, g_v])
    G, S = len(genes), len(cases)
    mae = tracking(cfg)(np.repeat(genes, S, 0), np.tile(np.asarray(cases), (G, 1))).reshape(G, S)
    pct = 100 * mae / modes.FULL_SCALE
    per_row = {nm: pct[:, i] for i, nm in enumerate(names)}
    per_row["rand_boundary"] = np.nanmean(pct[:, len(scen):len(scen) + n], axis=1)
    per_row["rand_volume"] = np.nanmean(pct[:, len(scen) + n:], axis=1)
    nb = len(g_b)
    best_b = int(np.nanargmin(np.nanmean(pct[:nb], axis=1)))
    best_v = nb + int(np.nanargmin(np.nanmean(pct[nb:], axis=1)))
    files = draw("7.5", dict(mae_pct=pct, cases=np.asarray(cases), genes=genes, n_boundary_runs=nb,
                             row_names=np.asarray(list(per_row)), row_mae_pct=np.stack(list(per_row.values()))),
                 cfg, out_dir)
    return dict(mae_pct={k: dict(boundary=v[:nb].tolist(), volume=v[nb:].tolist(),
                                 best_run=[float(v[best_b]), float(v[best_v])]) for k, v in per_row.items()},
                files=["summary.json", *files])


@figures("7.5")
def table_figures(data, cfg, out_dir: Path):
    """table_7_4.png: each row's MAE over the boundary (black) and volume (blue) runs."""
    nb = int(data["n_boundary_runs"])
    per_row = dict(zip((str(n) for n in data["row_names"]), data["row_mae_pct"]))
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(10, 3.8))
    pos = np.arange(len(per_row))
    ax.boxplot([v[:nb] for v in per_row.values()], positions=pos - 0.18, widths=0.3)
    ax.boxplot([v[nb:] for v in per_row.values()], positions=pos + 0.18, widths=0.3,
               boxprops=dict(color="tab:blue"), medianprops=dict(color="tab:blue"))
    ax.set_xticks(pos, list(per_row), rotation=20, fontsize=8)
    ax.set_ylabel("MAE (% of 20 cm/s)")
    ax.set_title("7.5 Table 7.4: boundary (black) vs volume (blue) controllers over the runs", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_dir / "table_7_4.png", dpi=120)
    plt.close(fig)
    return ["table_7_4.png"]
