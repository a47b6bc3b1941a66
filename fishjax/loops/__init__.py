"""Every simulation as an ``engine.Loop``: the open-loop swim (``swim``: ``evaluate``,
``simulate``), the closed speed loop (``speed``: ``track``), waypoint following
(``waypoints``: ``follow``) and the aquatic robot (``aquatic``: ``simulate``), on one clock
(``clock.Clock``), one feasibility guard with every plant's limits (``guard``) and one batch
layout (``batch``)."""
from . import aquatic, batch, clock, guard, speed, swim, waypoints
from .batch import broadcast_batch
from .speed import track
from .swim import evaluate, simulate
from .waypoints import follow

__all__ = ["aquatic", "batch", "clock", "guard", "speed", "swim", "waypoints", "broadcast_batch", "evaluate", "follow",
           "simulate", "track"]
