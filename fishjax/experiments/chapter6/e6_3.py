"""Experiment 6.3: MFAC evolved on the 9 fins of Table 6.2 tracks 120 s and adapts to
fins and references it never saw (Figs 6.7-6.12)."""
from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ...units import CM
from .. import draw, figures, note_source, register
from ..common import pyplot
from .speed_control import (
    DE_FULL,
    DE_QUICK,
    TABLE_6_2,
    decode,
    describe,
    evolve,
    initial_state,
    load_controller,
    plot_battery,
    plot_tracking,
    run_controllers,
    save_controller,
    test_battery,
)


def evolve_and_test(cfg, out_dir: Path, key, scenarios, tag, label, eid):
    """Shared by 6.3 and 6.5: evolve on ``scenarios``, test every run's best on the
    section-6.4 battery, save controller.json / data.npz (with the best controller's battery
    records) and draw ``eid``'s figures from it; returns the pieces and the files written."""
    ev = evolve(cfg, out_dir, key, scenarios, tag)
    kw = dict(dt=float(cfg["dt"]), segments=int(cfg["segments"]))
    duration = float(cfg["duration"])
    params, b = ev["params"], ev["best"]
    state = initial_state(ev["weight_key"], params)
    names, mae, recs = test_battery(params, state, duration, **kw)
    train = run_controllers(params, state, scenarios, "ch6", duration, **kw)
    save_controller(out_dir / "controller.json", ev["genes"][b], ev["weight_key"], source=tag,
                    fitness_cm_s=ev["fitness"][b], **describe(params, b))
    files = draw(eid, dict(genes=ev["genes"], fitness_cm_s=ev["fitness"], best_per_gen=ev["best_per_gen"],
                           test_names=np.asarray(names), test_mae_cm_s=mae, train_mae_cm_s=train["mae"] / CM,
                           scenarios=np.asarray(scenarios, float), label=np.asarray(label),
                           **{f"battery_{i}_{k}": np.asarray(v[b]) for i, n in enumerate(names)
                              for k, v in recs[n].items()}), cfg, out_dir)
    ev["train_mae"] = np.asarray(train["mae"]) / CM
    return ev, names, mae, files


@figures("6.3")
@figures("6.5")
def battery_figures(data, cfg, out_dir: Path):
    """test_battery.png (the best controller on every test case) and repeated_reference.png."""
    names, label, duration = [str(n) for n in data["test_names"]], str(data["label"]), float(cfg["duration"])
    recs = {n: {k[len(f"battery_{i}_"):]: v[None] for k, v in data.items() if k.startswith(f"battery_{i}_")}
            for i, n in enumerate(names)}
    plot_battery(out_dir / "test_battery.png", names, recs, 0, f"{label}: best controller on the test cases")
    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True, gridspec_kw=dict(height_ratios=[3, 1]))
    name = "repeated reference, second half"
    plot_tracking(axes, {k: v[0] for k, v in recs[name].items()}, f"{label}: best controller, 2 x {duration:g} s, "
                  "default fin (control signal u below)")
    fig.tight_layout()
    fig.savefig(out_dir / "repeated_reference.png", dpi=120)
    plt.close(fig)
    return ["test_battery.png", "repeated_reference.png"]


@register("6.3", "9-evaluation DE of MFAC (Table 6.2) and its tests on novel fins and references (Figs 6.7-6.12)",
          full=DE_FULL, quick=DE_QUICK, requires=("6.2",),
          model=("fin", "mfac_fish_body", "simulink_servo", "mfac"), cost_rank=190)
def nine_evaluations(cfg, out_dir: Path, key):
    """Fitness = sum of the MAE [cm/s] of the 9 fins of Table 6.2 (60 s each); the best
    of each run is tested on the default fin, the repeated reference, novel lengths
    80 / 120 %, flexibility 150 %, the joint changes of Fig. 6.12 and the alternating
    reference -- and so is the best 6.2 (single-evaluation) controller when
    ``../6.2/controller.json`` exists, for the chapter's contrast."""
    ev, names, mae, files = evolve_and_test(cfg, out_dir, key, TABLE_6_2, "nine", "6.3 9-evaluation", "6.3")
    b = ev["best"]
    single = {}
    mode = "-quick" if cfg.get("quick_mode") else ""
    source = Path(out_dir).parent / f"6.2{mode}"
    found = load_controller(source / "controller.json")
    if found is not None:  # the chapter's contrast: the single-evaluation best on the same battery
        note_source("6.2", source)
        genes, kd = found
        p62 = decode(jnp.asarray(genes)[None], cfg)
        s62 = initial_state(jax.random.wrap_key_data(jnp.asarray(kd)), p62)
        _, m62, _ = test_battery(p62, s62, float(cfg["duration"]), dt=float(cfg["dt"]), segments=int(cfg["segments"]))
        single = dict(single_test_mae_cm_s={n: float(m62[0, i]) for i, n in enumerate(names)})
    return dict(best=describe(ev["params"], b), fitness_cm_s=ev["fitness"].tolist(),
                test_mae_cm_s={n: mae[:, i].tolist() for i, n in enumerate(names)}, **single,
                train_mae_cm_s=dict(scenarios=[list(x) for x in TABLE_6_2], best=ev["train_mae"][b].tolist()),
                files=["summary.json", "controller.json", *files])
