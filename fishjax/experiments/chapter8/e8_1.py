"""Experiment 8.1: the recovery loop of chapter 8 (section 8.4) on the chapter-7 fish.

The fish flies the controller of the 7.4 mode (volume selection, the library's only mode)
and tracks the base reference, restarted every 60 s; at ``switch_time`` its fin is damaged.
``fishjax.modes.recovery.Recovery`` then (A) detects the departure from its own tracking
error, (B) self-models the damaged fin with the EEA (``modes.selfmodel``), (C) takes the
controller of a library mode that contains the self-model, or evolves one on it, and carries
on. Its phase-C tracking error is compared with no recovery and with an oracle that chooses
with the true damaged fin.

Timeline: the reference restarts every 60 s, so the detector learns its healthy level over
the first two periods (10-120 s, the restart's transient included) and the damage comes at
120 s, when the reference restarts again; phase A records to 180 s.

Damage cases (``DAMAGE``), all ours (the dissertation names none for this loop):

- ``softened``: the base fin at half its modulus, 8.0 x 2.6 cm, 1.5 GPa (water absorption,
  section 8.3's example of a fin changing in service);
- ``torn short``: 4.0 x 1.3 cm, 2.0 GPa;
- ``torn and softened``: 5.0 x 1.6 cm, 1.0 GPa;
- ``7.6 damage``: 6.4 x 2.1 cm, 2.1 GPa, the damage of Fig. 7.9, which the adaptive
  controller rides out (7.6);
- ``none``: no damage (the detector must stay quiet).

``runs`` replicate runs per case (EEA and DE keys ``fold_in(fold_in(key, case), run)``);
each run is saved as it finishes (``checkpoint_<case>_<run>_done.npz``) and its EEA
checkpointed every round (``checkpoint_eea_<case>_<run>.npz``), so a rerun resumes (and
``scripts/run_all.py --save-progress`` keeps both).
"""
from __future__ import annotations

import json
from pathlib import Path

import jax
import numpy as np

from ... import modes
from ...modes import recovery, selfmodel
from ...units import CM, GPA
from .. import draw, figures, register
from ..chapter7 import DAMAGED_FIN, sibling
from ..common import identity, pyplot

BASE_FIN = tuple(np.asarray(modes.CHAPTER7.base[:3], float))
DAMAGE = {"softened": (8.0 * CM, 2.6 * CM, 1.5 * GPA), "torn short": (4.0 * CM, 1.3 * CM, 2.0 * GPA),
          "torn and softened": (5.0 * CM, 1.6 * CM, 1.0 * GPA), "7.6 damage": DAMAGED_FIN, "none": BASE_FIN}
FULL = dict(runs=8, switch_time=120.0, horizon=180.0, carry_on=60.0, calibration=120.0, rounds=8,
            action_population=25, action_generations=25, model_population=25, model_generations=100,
            population=90, generations=30, duration=60.0, dt=2e-3, cases=list(DAMAGE), from_7_4=None)
QUICK = dict(FULL, runs=2, rounds=3, action_population=6, action_generations=3, model_population=10,
             model_generations=10, population=20, generations=10)


def settings(cfg) -> recovery.Recovery:
    ee = selfmodel.fin_eea(action_population=int(cfg["action_population"]),
                           action_generations=int(cfg["action_generations"]),
                           model_population=int(cfg["model_population"]),
                           model_generations=int(cfg["model_generations"]), max_experiments=int(cfg["rounds"]))
    return recovery.Recovery(
        switch_time=float(cfg["switch_time"]), horizon=float(cfg["horizon"]), carry_on=float(cfg["carry_on"]),
        rounds=int(cfg["rounds"]), eea=ee, population=int(cfg["population"]), generations=int(cfg["generations"]),
        detector=recovery.DepartureDetector(calibration=float(cfg["calibration"])), duration=float(cfg["duration"]),
        dt=float(cfg["dt"]))


def _slug(case: str) -> str:
    return case.replace(" ", "_").replace(".", "")


def _jsonable(m: dict) -> dict:
    out = dict(detected_at=m["detected_at"])
    if m["detected_at"] is not None:
        out.update(self_model=np.asarray(m["self_model"], float).tolist(), mae_m_s=m["mae"],
                   choice={k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in m["choice"].items()},
                   oracle={k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in m["oracle"].items()},
                   experiments_s=m["experiments_s"], eea_best_error=np.asarray(m["eea"].best_error).tolist())
    return out


def plot(path, case, m, switch_time, damaged):
    """Timeline of one mission: reference and speed, damage and detection, the self-modelling
    experiments, then phase C for recovery / no recovery / oracle."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(11, 4.2))
    a = m["records"]["tracking"]
    t_det = m["detected_at"]
    stop = a["t"] <= (t_det if t_det is not None else a["t"][-1])
    ax.plot(a["t"][stop], a["r"][stop] / CM, "--", color="tab:orange", label="reference")
    ax.plot(a["t"][stop], a["y"][stop] / CM, color="tab:blue", label="speed (mode controller)")
    ax.axvline(switch_time, color="red", alpha=0.6, label="fin damaged")
    title = f"8.1 {case}: {damaged[0] / CM:.1f} x {damaged[1] / CM:.1f} cm, {damaged[2] / GPA:.1f} GPa"
    if t_det is not None:
        ax.axvline(t_det, color="purple", alpha=0.7, label="departure detected")
        t0 = t_det + m["experiments_s"]
        ax.axvspan(t_det, t0, color="0.85", label="self-modelling (EEA experiments)")
        c = m["records"]["recovery"]
        ax.plot(t0 + c["t"], c["r"] / CM, "--", color="tab:orange")
        for name, colour in (("recovery", "tab:green"), ("no_recovery", "tab:gray"), ("oracle", "k")):
            r = m["records"][name]
            ax.plot(t0 + r["t"], r["y"] / CM, color=colour, lw=1.0 if name != "recovery" else 1.6,
                    label=f"{name.replace('_', ' ')}: MAE {m['mae'][name] / CM:.2f} cm/s")
        sm, ch = m["self_model"], m["choice"]
        how = f"mode {ch['mode']}'s controller" if ch["mode"] is not None else "controller evolved on the self-model"
        title += (f" | self-model {sm[0] / CM:.1f} x {sm[1] / CM:.1f} cm, {sm[2] / GPA:.2f} GPa -> {how}")
    else:
        title += " | no departure detected"
    ax.set_xlabel("mission time (s)")
    ax.set_ylabel("speed (cm/s)")
    ax.set_title(title, fontsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=2, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


@register("8.1", "the recovery loop: detect leaving the mode, self-model the damaged fin (EEA), choose or evolve "
          "a controller, carry on (chapter 8)", full=FULL, quick=QUICK, requires=("7.4",),
          model=("fin", "chapter7_fish_body", "simulink_servo", "chapter7_loops", "mfac"), cost_rank=260)
def recovery_loop(cfg, out_dir: Path, key):
    mode = modes.Mode.load(sibling(out_dir, "7.4", cfg, "mode.json").with_suffix(""))
    library = [mode]
    rec = settings(cfg)
    runs = int(cfg["runs"])
    if not cfg.get("resume", False):
        for f in out_dir.glob("checkpoint_*.npz"):
            f.unlink()
    cases, files = {}, ["summary.json"]
    unknown = sorted(set(cfg["cases"]) - set(DAMAGE))
    if unknown:
        raise ValueError(f"setting 'cases' of 8.1: unknown damage case(s) {unknown}; choose from {list(DAMAGE)}")
    for ci, (case, fin) in enumerate(DAMAGE.items()):
        if case not in cfg["cases"]:
            continue
        res = []
        for r in range(runs):
            path = out_dir / f"checkpoint_{_slug(case)}_{r}_done.npz"
            if path.exists():  # a finished mission (a resumed run)
                with np.load(path) as z:
                    res.append(json.loads(str(z["result"])))
            else:
                k = jax.random.fold_in(jax.random.fold_in(key, ci), r)
                m = rec.mission(k, library, 0, BASE_FIN, fin,
                                checkpoint=str(out_dir / f"checkpoint_eea_{_slug(case)}_{r}.npz"),
                                identity=identity(cfg))
                if r == 0:  # the mission the figure shows, kept for data.npz (a resumed run reads it back)
                    np.savez(out_dir / f"checkpoint_{_slug(case)}_0_figure.npz", **_figure_arrays(m))
                res.append(_jsonable(m))
                np.savez(path, result=np.asarray(json.dumps(res[-1], default=float)))
                if cfg.get("progress", True):
                    print(f"[8.1] {case} run {r + 1}/{runs}: detected at {m['detected_at']} s; "
                          + (", ".join(f"{n} {v / CM:.2f}" for n, v in m["mae"].items()) + " cm/s"
                             if m["detected_at"] is not None else "no recovery needed"), flush=True)
            if res[-1]["detected_at"] is None:  # deterministic: every run of the case is the same
                res = res * runs
                break
        detected = [x["detected_at"] for x in res]
        entry = dict(fin=list(map(float, fin)), inside_mode=bool(mode.contains(np.asarray(fin)[None])[0]),
                     detected_at=detected)
        if all(d is not None for d in detected):
            entry.update(
                mae_cm_s={n: [x["mae_m_s"][n] / CM for x in res] for n in ("no_recovery", "recovery", "oracle")},
                self_model=[x["self_model"] for x in res], evolved=[bool(x["choice"]["evolved"]) for x in res],
                chosen_mode=[x["choice"]["mode"] for x in res],
                self_model_rel_error=[(np.abs(np.asarray(x["self_model"]) - np.asarray(fin)) / np.asarray(fin)).tolist()
                                      for x in res])
        cases[case] = entry
    shown = [c for c in DAMAGE if c in cfg["cases"] and (out_dir / f"checkpoint_{_slug(c)}_0_figure.npz").exists()]
    data = dict(figure_cases=np.asarray(shown), switch_time=rec.switch_time)
    for c in shown:
        with np.load(out_dir / f"checkpoint_{_slug(c)}_0_figure.npz") as z:
            data.update({f"{_slug(c)}__{k}": z[k] for k in z.files})
    files += draw("8.1", data, cfg, out_dir)
    return dict(switch_time=rec.switch_time, library=["7.4"], cases=cases,
                healthy_fin=list(map(float, BASE_FIN)), files=files)


def _figure_arrays(m) -> dict:
    """What the mission figure shows of mission ``m``: its records (``<part>_<k>``) and, as
    JSON, when it was detected, how long the experiments took, the MAEs, the self-model and
    the chosen mode."""
    arrays = {f"{part}_{k}": np.asarray(v) for part, r in m["records"].items() for k, v in r.items()}
    meta = dict(detected_at=m["detected_at"])
    if m["detected_at"] is not None:
        meta.update(experiments_s=m["experiments_s"], mae=m["mae"], self_model=np.asarray(m["self_model"], float).tolist(),
                    mode=m["choice"]["mode"])
    return dict(arrays, meta=np.asarray(json.dumps(meta, default=float)))


@figures("8.1")
def mission_figures(data, cfg, out_dir: Path):
    """mission_<case>.png: the first run of each damage case, from damage to carrying on."""
    files = []
    for case in (str(c) for c in data["figure_cases"]):
        p = f"{_slug(case)}__"
        meta = json.loads(str(data[p + "meta"]))
        records = {}
        for k, v in data.items():
            if k.startswith(p) and k != p + "meta":
                part, name = k[len(p):].rsplit("_", 1)
                records.setdefault(part, {})[name] = v
        m = dict(records=records, detected_at=meta["detected_at"], experiments_s=meta.get("experiments_s"),
                 mae=meta.get("mae"), self_model=meta.get("self_model"), choice=dict(mode=meta.get("mode")))
        plot(out_dir / f"mission_{_slug(case)}.png", case, m, float(data["switch_time"]), DAMAGE[case])
        files.append(f"mission_{_slug(case)}.png")
    return files
