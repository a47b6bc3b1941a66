"""The cost of the whole reproduction on this machine, from measured numbers only.

1. **Rates**: member-steps per second of each loop kind (``engine.Loop.kind``), measured here
   side by side in one run on the default backend (the C kernel on a CPU), each on a batch like
   the experiments' (warm: the second of two calls is timed):

   - ``swim``: the 3-segment servo prototype, 1024 members x 2 s at 2 ms (chapter 3-5 searches);
   - ``speed``: the chapter-6 MFAC speed loop, 3 segments, 256 members x 10 s at 2 ms;
   - ``waypoints``: the chapter-7 fish on a two-waypoint course, 64 members x 10 s at 2 ms;
   - ``aquatic``: the pectoral-flipper robot, 625 members (one EEA generation) x 4 s at 20 ms.

2. **Work**: every published run's ``member_steps`` by loop kind, which ``engine.run`` counts
   and each ``summary.json`` records since fishjax 0.6 (for its own invocation: a run that
   resumed from checkpoints records only what it ran and says ``resumed_from_checkpoints``;
   the re-derivations from published final checkpoints that fishjax 0.6 published -- 6.2-6.7,
   7.2, 7.5, 8.1, X.1 -- predate that flag and are listed in ``RESUMED_BEFORE_THE_FLAG``). Resumed runs are kept
   out of the total. A run published before the counter has none yet; it is listed with its
   recorded wall time only, so the total covers the experiments re-run in full since.

3. **Estimate**: per experiment, member-steps / rate summed over kinds (the wall an idle machine
   would need for its simulations alone; searches, I/O and compilation come on top), beside the
   wall its summary recorded. Written to benchmarks/results/reproduction_cost.json.

    python benchmarks/reproduction_cost.py   # ~1 min
"""
import fishjax as fj

# isort: split

import datetime
import json
import os
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from fishjax import engine, robots
from fishjax.control import closed_loop, mimo
from fishjax.control.mfac import MFACParams, mfac_init
from fishjax.loops import aquatic as aquatic_loop
from fishjax.loops import track
from fishjax.loops import waypoints as wp
from fishjax.modes.aquatic import AQUATIC
from fishjax.verdicts import id_order

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "reproduction_cost.json"
RESUMED_BEFORE_THE_FLAG = ("6.2", "6.3", "6.4", "6.5", "6.7", "7.2", "7.5", "8.1", "X.1")


def _swim():
    fish = robots.servo_prototype(3, modulus=jnp.linspace(0.5e9, 5e9, 1024))
    return lambda: fj.evaluate(fish, fj.Sinusoid(0.5, 1.0), 2.0, dt=2e-3)


def _speed():
    n = 256
    fish = jax.vmap(lambda e: robots.mfac_fish(3, modulus=e))(jnp.linspace(1.5e9, 4.5e9, n))
    params = jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), MFACParams.typical())
    state = jax.vmap(lambda p: mfac_init(jax.random.key(0), p))(params)
    return lambda: track(fish, params, state, None, 10.0, reference_args=0.1, dt=2e-3)


def _waypoints():
    n = 64
    fish = jax.vmap(lambda e: robots.chapter7_fish(0.08, 0.026, e, 3))(jnp.linspace(2e9, 4e9, n))
    p = jax.tree.map(lambda x: jnp.broadcast_to(x, (n,) + jnp.shape(x)), mimo.MIMOMFACParams.create())
    state = jax.vmap(lambda q: closed_loop.mimo_init("mfac", q))(p)
    course = np.broadcast_to(np.asarray([[0.5, 0.2], [1.0, 0.0]]), (n, 2, 2))
    return lambda: wp.follow(fish, p, state, course, 10.0, kind="mfac", dt=2e-3)


def _aquatic():
    g = jax.random.uniform(jax.random.key(0), (625, 10))
    m, a = AQUATIC.decode_model(g[:, :6]), AQUATIC.decode_action(g[:, 6:])
    return lambda: aquatic_loop.simulate(m, a, 6.0 * g[:, :2], duration=4.0, dt=0.02, n_samples=8, backend="auto")


LOOPS = {"swim": _swim, "speed": _speed, "waypoints": _waypoints, "aquatic": _aquatic}


def rates() -> dict:
    """Member-steps per second of each loop kind, the second of two calls timed."""
    out = {}
    for kind, make in LOOPS.items():
        call = make()
        jax.block_until_ready(call())  # compile, build the kernel
        before = engine.member_steps().get(kind, 0)
        t0 = time.perf_counter()
        jax.block_until_ready(call())
        wall = time.perf_counter() - t0
        steps = engine.member_steps()[kind] - before
        out[kind] = dict(member_steps=steps, wall_s=wall, member_steps_per_s=steps / wall)
        print(kind, out[kind], flush=True)
    return out


def published() -> list[dict]:
    """Each published summary's recorded work and wall."""
    rows = []
    for path in sorted((ROOT / "docs" / "results").glob("*/summary.json"), key=lambda p: id_order(p.parent.name)):
        s = json.loads(path.read_text())
        eid = s.get("id", path.parent.name)
        rows.append(dict(id=eid, mode=s.get("mode"), wall_s=s.get("wall_s"), member_steps=s.get("member_steps"),
                         resumed=bool(s.get("resumed_from_checkpoints")) or eid in RESUMED_BEFORE_THE_FLAG,
                         commit=s.get("commit")))
    return rows


def main():
    res = dict(when=datetime.datetime.now().isoformat(timespec="seconds"), cores=os.cpu_count(),
               load_average_at_start=os.getloadavg()[0], backend=engine.resolve_backend())
    res["rates"] = rates()
    per_s = {k: v["member_steps_per_s"] for k, v in res["rates"].items()}
    rows = published()
    for r in rows:
        if r["member_steps"]:
            r["estimated_simulation_s"] = sum(n / per_s[k] for k, n in r["member_steps"].items() if k in per_s)
    counted = [r for r in rows if r.get("estimated_simulation_s") is not None and not r["resumed"]]
    res["experiments"] = rows
    res["total"] = dict(experiments=len(rows), run_in_full_with_member_steps=len(counted),
                        estimated_simulation_s=sum(r["estimated_simulation_s"] for r in counted),
                        recorded_wall_s_of_those=sum(r["wall_s"] or 0.0 for r in counted),
                        note="experiments published before the member-steps counter (fishjax 0.6) have none yet")
    res["load_average_at_end"] = os.getloadavg()[0]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(res, indent=1, default=float))
    print(json.dumps(res["total"], indent=1))


if __name__ == "__main__":
    main()
