"""Experiment 6.7: fin damage at t = 30 s (8 -> 5.2 cm, 3.0 -> 2.1 GPa): a non-adaptive
controller loses tracking, an adaptive one regains it (Fig. 6.4)."""
from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ... import robots
from ...control.mfac import MFACParams
from ...control.pid import pid_init
from ...loops.speed import track
from ...units import CM, GPA
from .. import draw, figures, register, swims
from ..common import pyplot
from .speed_control import (
    DE_FULL,
    DE_QUICK,
    DE_SEARCH,
    REFERENCES,
    TABLE_6_2,
    decode,
    evolved_controller,
    initial_state,
    load_controller,
    pid_baseline,
    plot_tracking,
)

FULL = dict(DE_FULL, damage_time=30.0, length_before=8.0, length_after=5.2, modulus_before=3.0, modulus_after=2.1)
QUICK = dict(DE_QUICK, damage_time=5.0, length_before=8.0, length_after=5.2, modulus_before=3.0, modulus_after=2.1)


def _fins(cfg):
    """The fish before and after the damage."""
    segs = int(cfg["segments"])
    before = robots.mfac_fish(segs, length=cfg["length_before"] * CM, modulus=cfg["modulus_before"] * GPA)
    after = robots.mfac_fish(segs, length=cfg["length_after"] * CM, modulus=cfg["modulus_after"] * GPA,
                             min_aspect=0.0)  # 5.2 cm < 3 x 2.5 cm: the chapter's own damaged fin
    return before, after


def _damage_run(params, state, kind, cfg, params_after=None, **track_kw):
    before, after = _fins(cfg)
    return track(before, params, state, REFERENCES["ch6"], float(cfg["duration"]), kind=kind, fish_after=after,
                 controller_params_after=params_after, switch_time=float(cfg["damage_time"]), dt=float(cfg["dt"]),
                 **track_kw)


def _windows(out, t_damage):
    """MAE [cm/s] before and after the damage time (per member)."""
    t, r, y = (np.asarray(out["record"][k]) for k in ("t", "r", "y"))
    err = np.abs(r - y) / CM
    pre, post = t < t_damage, t >= t_damage
    return (err * pre).sum(-1) / pre.sum(-1), (err * post).sum(-1) / post.sum(-1)


@register("6.7", "fin damage at 30 s: non-adaptive vs adaptive controllers (Fig. 6.4)", full=FULL, quick=QUICK,
          requires=("6.2", "6.3"), model=("fin", "mfac_fish_body", "simulink_servo", "mfac"), cost_rank=0)
def damage(cfg, out_dir: Path, key):
    """Controllers on the chapter-6 reference with the fin cut and softened at ``damage_time``:
    the best 6.3 (9-evaluation) MFAC, the same MFAC with learning switched off at the damage
    (eta = 0 from then on: the network it had learnt, now non-adaptive), the best 6.2 (single-evaluation) MFAC, typical MFAC and
    the PID tuned on the undamaged default fin. 6.2 / 6.3 controllers are read from their
    sibling results directories when present, else evolved here with this config."""
    k62, k63, k_typ = jax.random.split(key, 3)
    p63, s63, how63 = evolved_controller(cfg, out_dir, k63, "6.3", TABLE_6_2)
    p62, s62, how62 = evolved_controller(cfg, out_dir, k62, "6.2", [(100, 100)])
    typ = jax.tree.map(lambda x: x[None], MFACParams.typical())
    cat = lambda *trees: jax.tree.map(lambda *xs: jnp.concatenate(xs), *trees)
    mfac = cat(p63, p63, p62, typ)
    mfac_after = cat(p63, p63.replace(eta=jnp.zeros_like(p63.eta)), p62, typ)
    mstate = cat(s63, s63, s62, initial_state(k_typ, typ))
    names = ["9-evaluation MFAC (6.3)", "same, learning off at the damage", "single-evaluation MFAC (6.2)",
             "typical MFAC"]
    out = _damage_run(mfac, mstate, "mfac", cfg, mfac_after)
    pid, _ = pid_baseline(float(cfg["duration"]), segments=int(cfg["segments"]))
    pout = _damage_run(pid, jax.vmap(pid_init)(pid), "pid", cfg)
    names.append("PID tuned on the default fin")
    rec = jax.tree.map(lambda a, b: np.concatenate([np.asarray(a), np.asarray(b)]), out["record"], pout["record"])
    feasible = np.concatenate([np.asarray(out["feasible"]), np.asarray(pout["feasible"])])
    pre, post = _windows(dict(record=rec), float(cfg["damage_time"]))
    pre, post = np.where(feasible, pre, np.nan), np.where(feasible, post, np.nan)
    files = draw("6.7", dict(names=np.asarray(names), mae_before_cm_s=pre, mae_after_cm_s=post,
                             **{f"record_{k}": v for k, v in rec.items()}), cfg, out_dir)

    table = [dict(controller=n, mae_before_cm_s=float(a), mae_after_cm_s=float(b)) for n, a, b in zip(names, pre, post)]
    unused = list(DE_SEARCH) if how63.startswith("read") and how62.startswith("read") else []
    return dict(unused_settings=unused, table=table, controllers=dict(nine=how63, single=how62),
                files=["summary.json", *files])


@swims("6.7", duration=36.0, record_dt=0.06)
def damage_swim(data, cfg, directory, duration, record_dt):
    """The 9-evaluation MFAC (6.3's controller, read from the run's sibling ``6.3``
    directory, as 6.7 read it) tracking the chapter-6 reference through the damage at
    ``damage_time``: ``duration`` s from rest, shown at 1.5 x real time from 3 s before the damage."""
    from ...plot import fish_swim

    mode = "-quick" if cfg.get("quick_mode") else ""
    src = Path(directory).parent / f"6.3{mode}" / "controller.json"
    found = load_controller(src)
    if found is None:
        raise FileNotFoundError(f"{src} not found: 6.7's swim is 6.3's evolved controller (run 6.3 beside it)")
    params = decode(jnp.asarray(found[0])[None], cfg)
    state = initial_state(jax.random.wrap_key_data(jnp.asarray(found[1])), params)
    out = _damage_run(params, state, "mfac", dict(cfg, duration=duration), record_dt=record_dt, record_shape=True)
    before, after = _fins(cfg)
    t_d = float(cfg["damage_time"])
    damage = (f"fin cut {cfg['length_before']:g} -> {cfg['length_after']:g} cm, "
              f"{cfg['modulus_before']:g} -> {cfg['modulus_after']:g} GPa")
    return fish_swim(out["record"], before, member=0, fish_after=after, switch_time=t_d, events=((t_d, damage),),
                     title=f"6.7: 9-evaluation MFAC (6.3) tracking the chapter-6 reference; damage at {t_d:g} s",
                     start=max(t_d - 3.0, 0.0), playback=1.5)


@figures("6.7")
def damage_figures(data, cfg, out_dir: Path):
    """damage.png: every controller tracking through the damage at ``damage_time``."""
    names, pre, post = [str(n) for n in data["names"]], data["mae_before_cm_s"], data["mae_after_cm_s"]
    rec = {k[len("record_"):]: v for k, v in data.items() if k.startswith("record_")}
    plt = pyplot()
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 2.2 * len(names)), sharex=True)
    for i, (ax, n) in enumerate(zip(axes, names)):
        plot_tracking([ax], {k: v[i] for k, v in rec.items()},
                      f"{n}: MAE {pre[i]:.2f} cm/s before, {post[i]:.2f} after damage", float(cfg["damage_time"]))
    fig.tight_layout()
    fig.savefig(out_dir / "damage.png", dpi=110)
    plt.close(fig)
    return ["damage.png"]
