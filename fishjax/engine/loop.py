"""``Loop``, the definition of a fixed-step simulation, and the member-step counter."""
from __future__ import annotations

import collections
import dataclasses
import threading
from typing import Callable


@dataclasses.dataclass(frozen=True, eq=False)
class Loop:
    """A fixed-step simulation. Every function takes the parameters in ``layout(params)``
    form (``params``: pytree of batch-first leaves); ``k`` and ``j`` are int32 step and
    record indices; records are stacked on a new leading axis by ``run``."""

    init: Callable  # params -> carry
    step: Callable  # (params, carry, k) -> carry
    sample: Callable  # (params, carry, j) -> record sample (pytree)
    finish: Callable  # (params, carry, records) -> outputs, batch-first
    n_records: int
    per_record: int
    layout: Callable = lambda params: params  # batch-first params -> the functions' layout
    kind: str = "loop"  # what it simulates ("swim", "speed", "waypoints", "aquatic"): the cost counter's key
    # optional: (params, carry, records padded on axis 0, n_records int32 scalar) -> finish's outputs, each
    # record-length axis as long as the padded records (``run`` slices it to n_records); the same bits as
    # ``finish`` of the unpadded records, so a new duration compiles no new finish (either backend)
    finish_padded: Callable | None = None


_steps_run: collections.Counter = collections.Counter()
_steps_lock = threading.Lock()


def member_steps() -> dict:
    """Member-steps (members x integrator steps) ``run`` has simulated in this process so
    far, by ``Loop.kind``: a run's cost is the difference of two readings."""
    with _steps_lock:
        return dict(_steps_run)
