"""Experiment 6.5: the 9-evaluation DE repeated on a much wider fin set (flexibility
10-1000 %, length 67-200 %) gives controllers that are worse everywhere (Fig. 6.13)."""
from __future__ import annotations

import json
from pathlib import Path

import jax

from .. import register
from .e6_3 import evolve_and_test
from .speed_control import DE_FULL, DE_QUICK, TABLE_6_2, WIDE_SET, evolved_controller, test_battery


@register("6.5", "9-evaluation DE on the wider fin set; compared with 6.3 on the test cases (Fig. 6.13)",
          full=DE_FULL, quick=DE_QUICK, requires=("6.3",),
          model=("fin", "mfac_fish_body", "simulink_servo", "mfac"), cost_rank=200)
def wide_set(cfg, out_dir: Path, key):
    """Evolve on WIDE_SET (speed_control), test on the section-6.4 battery and compare with
    the best 6.3 controller (read from ../6.3/controller.json, else evolved here). The
    verdicts compare every run's best with every 6.3 run's best (../6.3/summary.json when
    its controller was read, else the one tested here) by a Mann-Whitney test."""
    k_wide, k_nine = jax.random.split(key)
    ev, names, mae, files = evolve_and_test(cfg, out_dir, k_wide, WIDE_SET, "wide", "6.5 wide-set", "6.5")
    p63, s63, how = evolved_controller(cfg, out_dir, k_nine, "6.3", TABLE_6_2)
    kw = dict(dt=float(cfg["dt"]), segments=int(cfg["segments"]))
    _, mae63, _ = test_battery(p63, s63, float(cfg["duration"]), **kw)
    b = ev["best"]
    mode = "-quick" if cfg.get("quick_mode") else ""
    summary63 = Path(out_dir).parent / f"6.3{mode}" / "summary.json"
    read = summary63.exists() and "read from" in how
    nine_runs = json.loads(summary63.read_text()).get("test_mae_cm_s") if read else None
    if nine_runs is None:  # only the one 6.3 controller tested here
        nine_runs = {n: [float(mae63[0, i])] for i, n in enumerate(names)}
    return dict(test_names=names, wide_mae_cm_s=mae[b].tolist(), nine_mae_cm_s=mae63[0].tolist(),
                wide_test_mae_cm_s={n: mae[:, i].tolist() for i, n in enumerate(names)},
                nine_test_mae_cm_s=nine_runs, nine_controller=how,
                files=["summary.json", "controller.json", *files])
