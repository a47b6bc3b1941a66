"""The one feasibility guard of every loop: a run is feasible where its final state and
running sums are finite, its peak speed and rate stay within the plant's ``Limits`` and
every traced parameter lies in its valid range (``validate.within``). The limits live here."""
from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from .. import validate


@dataclasses.dataclass(frozen=True)
class Limits:
    """A plant's divergence limits: a peak ``speed`` (m/s) or ``rate`` (rad/s) above these is
    divergence, not swimming."""

    speed: float
    rate: float


#: the fish (swim, speed, waypoints): body speed m/s, fin joint rate rad/s
FISH = Limits(speed=5.0, rate=2e3)
#: the pectoral-flipper robot: body speed m/s, yaw rate rad/s
AQUATIC = Limits(speed=3.0, rate=100.0)

MAX_SPEED, MAX_RATE = FISH.speed, FISH.rate
MAX_BODY_SPEED, MAX_YAW_RATE = AQUATIC.speed, AQUATIC.rate


def feasible(values, max_speed, max_rate, limits: Limits, params, *, batch_last: bool = True):
    """Per member: every array of ``values`` finite, ``max_speed`` (m/s) and ``max_rate``
    (rad/s) within ``limits``, every traced parameter of ``params`` in range. ``values``:
    arrays with the batch on the last axis (``batch_last``) or the first; returns (batch,)."""
    ok = max_speed <= limits.speed
    ok &= max_rate <= limits.rate
    batch = jnp.shape(max_speed)
    for v in values:
        v = jnp.isfinite(v)
        if batch_last:
            ok &= jnp.all(v.reshape((-1,) + batch), axis=0)
        else:
            ok &= jnp.all(v.reshape(batch + (-1,)), axis=1)
    return ok & validate.within(params, batch_last=batch_last)
