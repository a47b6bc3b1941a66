"""Shared pieces of the experiment modules: speed objectives, plotting, checkpoints.

Population objectives go through :func:`speed_problem`: the search driver jit-compiles and
vmaps its generation step over replicates, so the simulator is called from a
``jax.pure_callback`` with ``vmap_method="expand_dims"``: the whole population x replicates
``[R, P, D]`` is decoded and swum in ONE batched :func:`fishjax.evaluate` call. Inside a
callback the batch runs on one host device (an all-device sharded call deadlocks in XLA's
CPU collectives when issued from a callback). NaN or infeasible swims -> NaN -> the worst.
"""
from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import units
from ..batch import evaluate
from ..control.signals import Sinusoid
from ..search import Problem



def speed_problem(name, make_fish, frequency_hz, amplitude_deg, duration, window_start, lower, upper):
    """Maximise mean speed (m/s). ``make_fish(values [N]) -> Fish`` batch of N."""
    ctrl = Sinusoid(amplitude=units.deg(amplitude_deg), frequency=frequency_hz)

    def host(x):
        x = np.asarray(x, np.float32)
        flat = x.reshape(-1, x.shape[-1])[:, 0]
        m = evaluate(make_fish(jnp.asarray(flat)), ctrl, duration, window_start=window_start,
                     devices=[jax.devices()[0]])
        v = np.asarray(m["speed"], np.float32)
        v = np.where(np.asarray(m["feasible"], bool) & np.isfinite(v), v, np.nan).astype(np.float32)
        return v.reshape(x.shape[:-1])

    def fn(x):  # [P, 1] decoded
        return jax.pure_callback(host, jax.ShapeDtypeStruct(x.shape[:-1], jnp.float32), x,
                                 vmap_method="expand_dims")

    return Problem(name, 1, fn, lower=lower, upper=upper, maximize=True)


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def checkpoint(cfg, out_dir: Path, tag: str):
    """Keyword arguments of ``search.run`` for checkpoints ``out_dir/checkpoint_<tag>.npz``."""
    return dict(checkpoint_path=str(out_dir / f"checkpoint_{tag}.npz"), checkpoint_every=cfg.get("checkpoint_every", 10),
                resume=bool(cfg.get("resume", False)), progress=bool(cfg.get("progress", True)))


