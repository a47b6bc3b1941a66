"""Watch a swim: a recorded swim as a top-down animation (matplotlib).

    import fishjax.plot as fplot
    s = fplot.open_loop(fish, controller, duration=3.0, record_dt=0.04)   # a Swim
    anim = fplot.swim(s)                  # matplotlib FuncAnimation
    fplot.save_animation(anim, "swim.gif")  # .gif (Pillow), .mp4 (ffmpeg), .html (one page)

A :class:`Swim` is what gets drawn: the sample times, the robot's pose, its shape per
frame (``FishShape``: body, hinge and the N fin segments from the recorded joint angles;
``AquaticShape``: the capsule hull, both pectoral flippers and the caudal plate) and the
signals printed beside it (speed, actuator command). Build one from a fish loop's record
(``fish_swim``: ``evaluate`` / ``track`` / ``follow`` run with ``record_shape=True``), or
let ``open_loop`` / ``aquatic`` run the swim. ``fishjax animate`` animates an experiment's
published best design (``fishjax.experiments.recorded_swim``) or a named design (``DESIGNS``).

Import floor 4 (beside the API of ``fishjax/__init__.py``): it runs the loops (floor 3)
and is used by the experiments (floor 5) and the command line (floor 6). matplotlib is
imported when an animation is drawn, not with this module.
"""
from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np

from . import robots
from .control.signals import Sinusoid
from .loops.batch import leaf_ranks
from .loops.clock import record_steps, seconds
from .physics import aquatic as aq
from .physics.model import ElectromagneticActuator

BODY_COLOUR = "#e8743b"  # the hull (the browser test looks for it)
FIN_COLOUR = "#1f3f7a"
PATH_COLOUR = "#8c8c8c"
FLIPPER_COLOUR, PALE_FLIPPER = "#4f81bd", "#bcd0ea"  # a pectoral flipper above / below the hull's mid-plane
REACHED_COLOUR = "#2ca02c"  # a waypoint reached
EVENT_COLOUR = "#c0392b"  # an event's text (a damage)
WIDTH_RATIO = 0.36  # body width / body length: the presets' ellipsoids (12.4 x 4.5 cm, 14 x 5.5 cm)
WRITERS = (".gif", ".mp4", ".html")


# ----------------------------------------------------------------------------- shapes


@dataclasses.dataclass(frozen=True)
class FishShape:
    """A fish's shape per frame: ``joints`` [F, N] (rad, each relative to the previous
    segment), ``segment_length`` and ``segment_depth`` [F, N] (m; they change at a damage),
    ``hinge_offset`` (m, centre of mass to the hinge: half the body length). The body's
    width is no model parameter: it is drawn ``WIDTH_RATIO`` x its length."""

    joints: np.ndarray
    segment_length: np.ndarray
    segment_depth: np.ndarray
    hinge_offset: float

    @property
    def body_length(self) -> float:
        return 2 * self.hinge_offset if self.hinge_offset > 0 else float(np.max(self.segment_length.sum(-1)))

    @property
    def length(self) -> float:
        """Nose to fin tip when straight (m)."""
        return self.body_length / 2 + self.hinge_offset + float(np.max(self.segment_length.sum(-1)))

    @property
    def centre(self) -> float:
        """Midway between nose and straight fin tip, ahead of the centre of mass (m)."""
        return self.body_length / 2 - self.length / 2

    @property
    def radius(self) -> float:
        """How far the straight fish reaches from ``centre`` (m)."""
        return self.length / 2

    def parts(self, pose):
        """World-frame outlines of every frame (m): the body polygon [F, K, 2] and the fin
        polyline [F, N + 1, 2] (hinge first), for poses [F, 3]."""
        half = self.body_length / 2
        u = np.linspace(-1.0, 1.0, 25)
        w = WIDTH_RATIO * half * np.sqrt(1 - u * u) * (0.85 + 0.15 * u)  # fuller towards the nose
        outline = np.concatenate([np.stack([half * u, w], -1), np.stack([half * u, -w], -1)[::-1]])
        body = _to_world(outline, pose)
        x, y, psi = pose.T
        px, py = [x - self.hinge_offset * np.cos(psi)], [y - self.hinge_offset * np.sin(psi)]
        theta = psi[:, None] + np.cumsum(self.joints, axis=-1)  # segment angles [F, N]
        for i in range(self.joints.shape[-1]):
            px.append(px[-1] - self.segment_length[:, i] * np.cos(theta[:, i]))
            py.append(py[-1] - self.segment_length[:, i] * np.sin(theta[:, i]))
        return dict(body=body, fin=np.stack([np.stack(px, -1), np.stack(py, -1)], -1))


@dataclasses.dataclass(frozen=True)
class AquaticShape:
    """The pectoral-flipper robot's shape per frame (``fishjax.physics.aquatic``): the
    capsule hull, the flipper angles ``flippers`` [F, 2] (rad, left and right, 0 = outward,
    pi/2 = up) and the caudal plate's angle ``caudal`` [F] (rad); ``morph`` the fins'
    dimensions (m). Seen from above, a flipper is its blade's projection: span ``length x
    cos(theta)``, chord pitched by ``FLIPPER_PITCH``; drawn pale while below the hull's
    mid-plane (seen through it)."""

    flippers: np.ndarray
    caudal: np.ndarray
    morph: aq.Morphology

    @property
    def length(self) -> float:
        """Nose to caudal tip when straight (m)."""
        return aq.BODY_LENGTH + float(self.morph.caudal_length)

    @property
    def centre(self) -> float:
        """Midway between nose and straight caudal tip, ahead of the centre (m)."""
        return aq.BODY_LENGTH / 2 - self.length / 2

    @property
    def radius(self) -> float:
        """How far the robot reaches from ``centre``, flippers outstretched (m)."""
        span = aq.BODY_RADIUS + max(float(self.morph.left_flipper_length), float(self.morph.right_flipper_length))
        return max(self.length / 2, math.hypot(span, aq.FLIPPER_X - self.centre))

    def parts(self, pose):
        R, half = aq.BODY_RADIUS, aq.BODY_LENGTH / 2
        a = np.linspace(-np.pi / 2, np.pi / 2, 13)
        front = np.stack([half - R + R * np.cos(a), R * np.sin(a)], -1)
        back = np.stack([-(half - R) - R * np.cos(a), -R * np.sin(a)], -1)
        out = dict(body=_to_world(np.concatenate([front, back]), pose))
        beta = aq.FLIPPER_PITCH
        for j, (side, name) in enumerate(((1.0, "left"), (-1.0, "right"))):
            length = float(getattr(self.morph, f"{name}_flipper_length"))
            width = float(getattr(self.morph, f"{name}_flipper_width"))
            th = self.flippers[:, j]
            root = np.stack([np.full_like(th, aq.FLIPPER_X), np.full_like(th, side * R)], -1)
            span = length * np.stack([np.zeros_like(th), side * np.cos(th)], -1)
            chord = 0.5 * width * np.stack([np.full_like(th, np.sin(beta)), -side * np.cos(beta) * np.sin(th)], -1)
            quad = np.stack([root - chord, root + chord, root + span + chord, root + span - chord], 1)
            out[f"{name} flipper"] = _to_world(quad, pose)
        lc = float(self.morph.caudal_length)
        tip = np.stack([aq.CAUDAL_X - lc * np.cos(self.caudal), lc * np.sin(self.caudal)], -1)
        hinge = np.broadcast_to(np.array([aq.CAUDAL_X, 0.0]), tip.shape)
        out["fin"] = _to_world(np.stack([hinge, tip], 1), pose)
        return out


def _to_world(points, pose):
    """Body-frame points [K, 2] or [F, K, 2] (m) at poses [F, 3] -> world [F, K, 2]."""
    x, y, psi = (pose[:, i, None] for i in range(3))
    c, s = np.cos(psi), np.sin(psi)
    px, py = points[..., 0], points[..., 1]
    return np.stack([x + c * px - s * py, y + s * px + c * py], -1)


# ----------------------------------------------------------------------------- swims


@dataclasses.dataclass(frozen=True)
class Swim:
    """A recorded swim: sample times ``t`` [F] (s, evenly spaced), ``pose`` [F, 3] (x, y
    in m, heading psi in rad), ``shape`` (``FishShape`` or ``AquaticShape``), ``signals``
    (``(label, unit, values [F])`` printed each frame, e.g. speed in cm/s and the servo
    target in deg), optional ``waypoints`` [W, 2] (m) with ``target`` [F] (how many are
    reached), ``events`` (``(t s, text)``: shown from then on), a ``title``, and the view an
    animation starts from by default: ``start`` (s) and ``playback`` (x real time)."""

    t: np.ndarray
    pose: np.ndarray
    shape: FishShape | AquaticShape
    signals: tuple = ()
    waypoints: np.ndarray | None = None
    target: np.ndarray | None = None
    events: tuple = ()
    title: str = ""
    start: float = 0.0
    playback: float = 1.0

    @property
    def record_dt(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 1.0


def _member(tree, member, what):
    """Member ``member`` of a batch-first pytree (``None``: it must be unbatched)."""
    import jax

    ranks = leaf_ranks(tree)
    batched = [np.ndim(x) > r for x, r in zip(jax.tree.leaves(tree), jax.tree.leaves(ranks))]
    if not any(batched):
        return tree
    sizes = {np.shape(x)[0] for x, b in zip(jax.tree.leaves(tree), batched) if b}
    if member is None:
        raise ValueError(f"{what} is a batch of {max(sizes)}: pass member= 0..{max(sizes) - 1}")
    return jax.tree.map(lambda x, r: np.asarray(x)[member] if np.ndim(x) > r else np.asarray(x), tree, ranks)


def fish_swim(record, fish, *, member: int | None = None, fish_after=None, switch_time: float = math.inf,
              waypoints=None, events=(), title: str = "", start: float = 0.0, playback: float = 1.0) -> Swim:
    """The ``Swim`` of a fish loop's ``record`` (``fishjax.evaluate`` / ``track`` /
    ``follow`` with ``record_shape=True``): ``member`` picks one swim of a batch (of the
    record and of ``fish``); ``fish_after`` from ``switch_time`` (s) on, as the loop had it
    (a damaged fin); ``waypoints`` [W, 2] (m) of a ``follow`` course. The speed printed is
    the loop's measured speed (``track``: with its reference; ``follow``) or, in the open
    loop, the path's (cm/s)."""
    missing = [k for k in ("t", "pose", "joints", "command") if k not in record]
    if missing:
        raise ValueError(f"record has no {', '.join(missing)}: run the loop with record_shape=True")
    rec = {k: np.asarray(v) for k, v in record.items()}
    if rec["t"].ndim == 2:
        n = rec["t"].shape[0]
        if member is None or not 0 <= int(member) < n:
            raise ValueError(f"record is a batch of {n} swims: pass member= 0..{n - 1}, got {member!r}")
        rec = {k: v[int(member)] for k, v in rec.items()}
    elif member not in (None, 0):
        raise ValueError(f"record is one swim: member must be None or 0, got {member!r}")
    fish = _member(fish, member, "fish")
    after = fish if fish_after is None else _member(fish_after, member, "fish_after")
    switch_time = float(switch_time)
    t = rec["t"]
    damaged = (t >= switch_time)[:, None]
    lengths = np.where(damaged, np.asarray(after.fin.segment_length, float), np.asarray(fish.fin.segment_length, float))
    depths = np.where(damaged, np.asarray(after.fin.segment_depth, float), np.asarray(fish.fin.segment_depth, float))
    shape = FishShape(rec["joints"].astype(float), lengths, depths, float(fish.body.hinge_offset))
    pose = rec["pose"].astype(float)
    if "r" in rec and "y" in rec:  # the speed loop: measured (surge) speed and its reference
        signals = [("speed", "cm/s", 100 * rec["y"]), ("ref", "cm/s", 100 * rec["r"])]
    elif "speed" in rec:  # waypoints: measured surge speed
        signals = [("speed", "cm/s", 100 * rec["speed"])]
    else:
        signals = [("speed", "cm/s", 100 * _path_speed(t, pose))]
    if isinstance(fish.actuator, ElectromagneticActuator):
        signals.append(("coil", "V", rec["command"]))
    else:
        signals.append(("servo target", "deg", np.degrees(rec["command"])))
    for key in ("u", "frequency"):  # a closed loop's tail frequency
        if key in rec:
            signals.append(("tail", "Hz", rec[key]))
    if waypoints is not None:
        waypoints = np.asarray(waypoints, float)
        if waypoints.ndim != 2 or waypoints.shape[-1] != 2:
            raise ValueError(f"waypoints must have shape [W, 2] (m), got {waypoints.shape}")
    return Swim(t.astype(float), pose, shape, tuple(signals), waypoints, rec.get("target"), tuple(events), title,
                float(start), float(playback))


def _path_speed(t, pose):
    """Speed along the path (m/s), central differences of the recorded positions."""
    if len(t) < 2:
        return np.zeros_like(t)
    return np.hypot(np.gradient(pose[:, 0], t), np.gradient(pose[:, 1], t))


def open_loop(fish, controller, duration: float = 3.0, record_dt: float = 0.04, *, title: str = "",
              start: float = 0.0, playback: float = 1.0, **evaluate_kw) -> Swim:
    """Swim one fish under an open-loop ``controller`` for ``duration`` s from rest
    (``fishjax.evaluate`` with ``record_shape=True``, frames every ``record_dt`` s)."""
    from .loops.swim import evaluate

    out = evaluate(fish, controller, seconds("duration", duration), record_dt=seconds("record_dt", record_dt),
                   record_shape=True, **evaluate_kw)
    if not bool(np.all(np.asarray(out["feasible"]))):
        raise ValueError("the swim diverged (non-finite or too fast): nothing to animate; try a smaller dt")
    return fish_swim(out["record"], fish, title=title, start=start, playback=playback)


def aquatic(morph=None, action=None, flipper_angles=(0.0, 0.0), heading: float = 0.0, duration: float = 4.0,
            record_dt: float = 0.04, *, dt: float = aq.DEFAULT_DT, backend: str | None = "auto", title: str = "",
            start: float = 0.0, playback: float = 1.0) -> Swim:
    """Swim the pectoral-flipper robot (``fishjax.loops.aquatic.simulate``) of ``morph``
    (default the prototype) under ``action`` (default both flippers forward at half speed)
    from initial ``flipper_angles`` (rad) and ``heading`` (rad) for ``duration`` s, a frame
    every ``record_dt`` s (a whole multiple of ``dt``)."""
    from .loops import aquatic as loop

    morph = aq.Morphology() if morph is None else morph
    action = aq.Action(left_speed=math.pi, right_speed=math.pi) if action is None else action
    duration, record_dt, dt = seconds("duration", duration), seconds("record_dt", record_dt), seconds("dt", dt)
    n, _ = record_steps(duration, dt, record_dt)
    out = loop.simulate(morph, action, flipper_angles, heading=heading, duration=duration, dt=dt, n_samples=n,
                        backend=backend)
    if bool(np.any(np.asarray(out["diverged"]))):
        raise ValueError("the aquatic robot's swim diverged: nothing to animate")
    obs = np.asarray(out["observation"], float).reshape(n, 6)
    angles = np.asarray(flipper_angles, float).reshape(2)
    t = np.concatenate([[0.0], np.asarray(out["time"], float)])
    pose = np.concatenate([[[0.0, 0.0, float(heading)]], obs[:, :3]])
    flippers = np.concatenate([angles[None], np.asarray(out["flipper"], float).reshape(n, 2)])
    speed = np.concatenate([[0.0], np.hypot(obs[:, 3], obs[:, 4])])
    a = {k: float(getattr(action, k)) for k in type(action)._limits}
    caudal = a["caudal_amplitude"] * np.sin(2 * np.pi * a["caudal_frequency"] * t)
    m = aq.Morphology(**{k: float(getattr(morph, k)) for k in type(morph)._limits})
    signals = (("speed", "cm/s", 100 * speed), ("yaw rate", "deg/s", np.degrees(np.r_[0.0, obs[:, 5]])),
               ("caudal", "deg", np.degrees(caudal)))  # the flippers' speeds are constant: a title's
    return Swim(t, pose, AquaticShape(flippers, caudal, m), signals, title=title, start=float(start),
                playback=float(playback))


def _prototype(duration, record_dt):
    return open_loop(robots.servo_prototype(), Sinusoid(math.radians(30.0), 0.9), duration, record_dt,
                     title="chapter-3 servo prototype, 8 cm fin at 1.9 GPa, 30 deg at 0.9 Hz")


def _chapter7(duration, record_dt):
    return open_loop(robots.chapter7_fish(), Sinusoid(math.radians(30.0), 2.5), duration, record_dt,
                     title="chapter-7 fish, 8 x 2.6 cm fin at 3 GPa, 30 deg at 2.5 Hz")


def _aquatic(duration, record_dt):
    return aquatic(duration=duration, record_dt=record_dt,
                   title="aquatic robot (section 7.4.1), both flippers forward at pi rad/s")


#: name -> (what it is, ``fn(duration s, record_dt s) -> Swim``, default duration s, default record_dt s)
DESIGNS = {
    "prototype": ("the chapter-3 servo prototype at its Table 3.1 sinusoid (30 deg, 0.9 Hz)", _prototype, 6.0, 0.04),
    "chapter7": ("the chapter-7 base fish (8 x 2.6 cm, 3 GPa) at 30 deg, 2.5 Hz", _chapter7, 3.0, 0.04),
    "aquatic": ("the intact pectoral-flipper robot, both flippers forward", _aquatic, 4.0, 0.04),
}


def design(name: str, duration: float | None = None, record_dt: float | None = None) -> Swim:
    """The ``Swim`` of a named design (``DESIGNS``) over ``duration`` s, frames every
    ``record_dt`` s (defaults: the design's)."""
    if name not in DESIGNS:
        raise KeyError(f"unknown design {name!r}; designs: {', '.join(DESIGNS)}")
    _, fn, d, r = DESIGNS[name]
    return fn(d if duration is None else duration, r if record_dt is None else record_dt)


# ----------------------------------------------------------------------------- drawing


def swim(s: Swim, *, start: float | None = None, stop: float | None = None, playback: float | None = None,
         max_fps: float = 30.0, size=(6.4, 3.2), dpi: int = 72, close_up: float | None = None):
    """A top-down ``matplotlib.animation.FuncAnimation`` of ``s``: a close-up that follows
    the robot (``close_up``: its half width, m; default 1.2 x the robot's reach), the
    whole course beside it (path so far, waypoints), and a line of time (s) and ``s``'s
    signals. Frames from ``start`` to ``stop`` (s; default ``s.start``, or 0 when the record
    ends before it, to the end) play at
    ``playback`` x real time (default ``s.playback``), at most ``max_fps`` frames per
    second (frames are skipped beyond that). ``size`` (in) and ``dpi`` set the pixels.
    Save it with ``save_animation``. The animation also carries ``fps``, ``frame_indices``
    (the samples of ``s`` it shows) and ``draw_frame(k)`` (draw sample k); its artists have
    gids: "body", "fin", "path", "waypoints", "left flipper", "right flipper"."""
    from matplotlib.animation import FuncAnimation
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgba
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    t = np.asarray(s.t, float)
    if start is None:  # the swim's own view, unless the record ends before it
        start = s.start if t[0] <= s.start < t[-1] else float(t[0])
    start = float(start)
    stop = float(t[-1]) if stop is None else float(stop)
    playback = s.playback if playback is None else float(playback)
    eps = 1e-9 * max(1.0, abs(float(t[-1])))
    if not (math.isfinite(start) and t[0] - eps <= start < t[-1]):
        raise ValueError(f"start must lie in [{t[0]:g}, {t[-1]:g}) s (the recorded swim), got {start!r}")
    if not (math.isfinite(stop) and start < stop <= t[-1] + eps):
        raise ValueError(f"stop must lie in (start={start:g}, {t[-1]:g}] s, got {stop!r}")
    for name, value in (("playback", playback), ("max_fps", max_fps)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    frames = np.flatnonzero((t >= start - eps) & (t <= stop + eps))
    every = max(1, math.ceil(playback / s.record_dt / max_fps - 1e-9))
    frames = frames[::every]
    fps = playback / (s.record_dt * every)

    parts = {k: 100 * v for k, v in s.shape.parts(s.pose).items()}  # cm
    path = 100 * s.pose[:, :2]
    heading = np.stack([np.cos(s.pose[:, 2]), np.sin(s.pose[:, 2])], -1)
    camera = path + 100 * s.shape.centre * heading  # the close-up's centre: the robot's middle
    half = 100 * (1.2 * s.shape.radius if close_up is None else float(close_up))
    if not (math.isfinite(half) and half > 0):
        raise ValueError(f"close_up must be a positive finite half width (m), got {close_up!r}")
    fig = Figure(figsize=size, dpi=dpi)
    FigureCanvasAgg(fig)
    side = 0.64 * size[1] / size[0]  # the close-up is square, the course takes the rest of the width
    width = 0.98 - 0.145 - side
    near = fig.add_axes((0.075, 0.1, side, 0.64))
    far = fig.add_axes((0.075 + side + 0.07, 0.1, width, 0.64))
    everything = [path] + ([100 * s.waypoints] if s.waypoints is not None else [])
    lo = np.min([p.min(0) for p in everything], 0) - half
    hi = np.max([p.max(0) for p in everything], 0) + half
    centre, extent = (lo + hi) / 2, hi - lo
    box = np.array([width * size[0], 0.64 * size[1]])  # in
    extent = box * max(extent / box)  # the course's box scaled to fill the panel at equal aspect
    far.set_xlim(centre[0] - extent[0] / 2, centre[0] + extent[0] / 2)
    far.set_ylim(centre[1] - extent[1] / 2, centre[1] + extent[1] / 2)
    for ax, title in ((near, "close-up"), (far, "course")):  # no grid: it would cost ~40 % of a GIF's bytes
        ax.set_aspect("equal", adjustable="box")
        ax.set_title(title, fontsize=8)
        ax.tick_params(labelsize=6)
        ax.locator_params(nbins=5)
        ax.set_xlabel("x (cm)", fontsize=7, labelpad=1)
    near.set_ylabel("y (cm)", fontsize=7, labelpad=1)
    fig.text(0.5, 0.975, s.title, ha="center", va="top", fontsize=7.5)
    status = fig.text(0.5, 0.90, "", ha="center", va="top", fontsize=8, family="monospace")
    event_text = far.text(0.03, 0.97, "", transform=far.transAxes, ha="left", va="top", fontsize=6.5,
                          color=EVENT_COLOUR, wrap=True)

    depth = getattr(s.shape, "segment_depth", None)
    artists = []
    for ax, scale in ((near, 1.0), (far, 0.5)):
        trail, = ax.plot([], [], color=PATH_COLOUR, lw=0.8 * scale + 0.3, zorder=1, gid="path")
        if s.waypoints is not None:
            w = 100 * s.waypoints
            ax.plot(np.r_[0, w[:, 0]], np.r_[0, w[:, 1]], ":", color="k", lw=0.6, zorder=0)
            marks = ax.scatter(w[:, 0], w[:, 1], marker="x", c="k", s=24 * scale, linewidths=1.2, zorder=2,
                               gid="waypoints")
        else:
            marks = None
        body = Polygon(parts["body"][0], closed=True, fc=BODY_COLOUR, ec="#8a3d12", lw=0.6, zorder=3, gid="body")
        ax.add_patch(body)
        flippers = {}
        for k in (k for k in parts if k.endswith("flipper")):
            flippers[k] = Polygon(parts[k][0], closed=True, fc=FLIPPER_COLOUR, ec=FIN_COLOUR, lw=0.5, zorder=4, gid=k)
            ax.add_patch(flippers[k])
        if depth is not None:  # fin segments as lines as wide as the fin is deep (top-down they are edges)
            fin = LineCollection([], colors=FIN_COLOUR, capstyle="round", zorder=4, gid="fin")
            ax.add_collection(fin)
            joints, = ax.plot([], [], "o", ms=2.0 * scale, color="white", mec=FIN_COLOUR, mew=0.5, zorder=5)
        else:
            fin, = ax.plot([], [], "-", color=FIN_COLOUR, lw=2.0 * scale, zorder=4, gid="fin")
            joints = None
        dot = ax.scatter([], [], s=12, c=BODY_COLOUR, zorder=6) if ax is far else None
        artists.append(dict(ax=ax, trail=trail, marks=marks, body=body, flippers=flippers, fin=fin, joints=joints,
                            dot=dot, scale=scale))
    d_max = float(np.max(depth)) if depth is not None else 1.0
    reached_colour, open_colour = np.array(to_rgba(REACHED_COLOUR)), np.array(to_rgba("k"))

    def draw(k):
        x, y = path[k]
        near.set_xlim(camera[k, 0] - half, camera[k, 0] + half)
        near.set_ylim(camera[k, 1] - half, camera[k, 1] + half)
        for a in artists:
            a["trail"].set_data(path[:k + 1, 0], path[:k + 1, 1])
            a["body"].set_xy(parts["body"][k])
            for name, patch in a["flippers"].items():
                patch.set_xy(parts[name][k])
                below = np.sin(s.shape.flippers[k, 0 if name.startswith("left") else 1]) < 0
                patch.set_facecolor(PALE_FLIPPER if below else FLIPPER_COLOUR)
            if a["joints"] is not None:
                pts = parts["fin"][k]
                a["fin"].set_segments([pts[i:i + 2] for i in range(len(pts) - 1)])
                a["fin"].set_linewidths(a["scale"] * (0.8 + 3.5 * depth[k] / d_max))
                a["joints"].set_data(pts[1:-1, 0], pts[1:-1, 1])
            else:
                a["fin"].set_data(parts["fin"][k][:, 0], parts["fin"][k][:, 1])
            if a["dot"] is not None:
                a["dot"].set_offsets([[x, y]])
            if a["marks"] is not None and s.target is not None:
                reached = np.arange(len(s.waypoints)) < int(s.target[k])
                a["marks"].set_color(np.where(reached[:, None], reached_colour, open_colour))
        words = [f"t {t[k]:6.2f} s"] + [f"{label} {values[k]:+.1f} {unit}" if unit in ("deg", "V", "rad/s", "deg/s")
                                        else f"{label} {values[k]:.1f} {unit}" for label, unit, values in s.signals]
        status.set_text("  ".join(words))
        event_text.set_text("\n".join(f"{te:g} s: {text}" for te, text in s.events if t[k] >= te))
        return []

    draw(int(frames[0]))
    anim = FuncAnimation(fig, draw, frames=[int(k) for k in frames], interval=1000.0 / fps, blit=False,
                         repeat=True)
    anim.fps, anim.frame_indices, anim.draw_frame = fps, [int(k) for k in frames], draw
    return anim


def check_output(path) -> str:
    """The writer for ``path`` by its suffix (one of ``WRITERS``); a ValueError names the
    valid ones, a RuntimeError the alternatives to ``.mp4`` without ffmpeg. Call it before
    simulating, so a bad name fails at once."""
    suffix = Path(path).suffix.lower()
    if suffix not in WRITERS:
        raise ValueError(f"animation path must end in one of {', '.join(WRITERS)} (GIF through Pillow, MP4 "
                         f"through ffmpeg, a self-contained HTML page); got {str(path)!r}")
    if suffix == ".mp4":
        from matplotlib import animation

        if not animation.writers.is_available("ffmpeg"):
            raise RuntimeError(f"writing {Path(path).name} needs ffmpeg on the PATH, which is not found: install "
                               "it (e.g. apt-get install ffmpeg) or save a .gif (Pillow) or .html page instead")
    return suffix


def save_animation(anim, path, *, fps: float | None = None, dpi: int | None = None) -> Path:
    """Write ``anim`` (from ``swim``) to ``path`` by its suffix: ``.gif`` (Pillow),
    ``.mp4`` (ffmpeg on the PATH; a RuntimeError names the alternatives without it) or
    ``.html`` (a self-contained page: ``Animation.to_jshtml``, frames embedded as PNG).
    ``fps``: frames per second (default the animation's own); ``dpi`` the pixels per inch
    (default the figure's). Returns the path."""
    from matplotlib import animation

    path = Path(path)
    suffix = check_output(path)
    fps = getattr(anim, "fps", None) if fps is None else float(fps)
    fps = 1000.0 / anim._interval if fps is None else fps
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive finite number of frames per second, got {fps!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        anim.save(path, writer=_gif_writer()(fps=fps), dpi=dpi)
    elif suffix == ".mp4":
        anim.save(path, writer=animation.FFMpegWriter(fps=fps), dpi=dpi)
    else:
        import matplotlib

        with matplotlib.rc_context({"animation.embed_limit": 200.0, "savefig.dpi": dpi or "figure"}):
            anim._interval = 1000.0 / fps
            body = anim.to_jshtml(fps=fps, embed_frames=True, default_mode="loop")
        body = re.sub(r"<link[^>]*font-awesome[^>]*>", lambda _: _ICONS, body)  # no CDN: the page stands alone
        title = path.stem.replace("<", "")
        path.write_text(f'<!DOCTYPE html>\n<html lang="en">\n<head><meta charset="utf-8"><title>{title}</title>'
                        f"</head>\n<body>\n{body}\n</body>\n</html>\n", encoding="utf-8")
    return path


#: the player's button icons as plain characters, in place of ``to_jshtml``'s Font Awesome CDN link
_ICONS = """<style>
.anim-buttons .fa { font-style: normal; font-family: sans-serif; display: inline-block; }
.fa-minus::before { content: "\\2212"; } .fa-plus::before { content: "+"; }
.fa-fast-backward::before { content: "\\21E4"; } .fa-fast-forward::before { content: "\\21E5"; }
.fa-step-backward::before { content: "\\2039"; } .fa-step-forward::before { content: "\\203A"; }
.fa-play::before { content: "\\25B6"; } .fa-pause::before { content: "\\275A\\275A"; }
.fa-flip-horizontal { transform: scaleX(-1); }
</style>"""
GIF_COLOURS = 16  # one palette for every frame of a GIF
KEY_COLOURS = (BODY_COLOUR, FIN_COLOUR, FLIPPER_COLOUR, PALE_FLIPPER, REACHED_COLOUR, EVENT_COLOUR, "#000000",
               "#ffffff")


def _gif_writer():
    """matplotlib's ``PillowWriter`` with one palette for all frames (from a montage of up
    to 8 of them, no dithering): line art keeps its colours, and Pillow then stores each
    frame as its change from the last, about half the bytes of a palette per frame."""
    from matplotlib.animation import PillowWriter
    from PIL import Image

    class SharedPaletteWriter(PillowWriter):
        def finish(self):
            frames = getattr(self, "_frames", None)
            if not frames:
                return super().finish()
            rgb = [f.convert("RGB") for f in frames]
            picks = [rgb[i] for i in np.linspace(0, len(rgb) - 1, min(8, len(rgb))).astype(int)]
            w, h = picks[0].size
            montage = Image.new("RGB", (w, h * len(picks)))
            for i, im in enumerate(picks):
                montage.paste(im, (0, i * h))
            rest = montage.quantize(GIF_COLOURS - len(KEY_COLOURS), method=Image.Quantize.MEDIANCUT,
                                    dither=Image.Dither.NONE).getpalette()[:3 * (GIF_COLOURS - len(KEY_COLOURS))]
            palette = Image.new("P", (1, 1))  # the key colours are kept exactly, however few their pixels
            palette.putpalette(rest + [int(c[i:i + 2], 16) for c in KEY_COLOURS for i in (1, 3, 5)])
            out = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in rgb]
            out[0].save(self.outfile, save_all=True, append_images=out[1:], duration=round(1000 / self.fps), loop=0)

    return SharedPaletteWriter


# ----------------------------------------------------------------------------- search results


def _finish(fig, ax, path):
    """Grid, legend and layout of a search figure; a PNG at ``path`` if given. Returns ``fig``."""
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=120)
    return fig


def _label(problem, j: int) -> str:
    """An objective's axis label: its name (a fish problem's metric) and sense."""
    names = problem.info.get("objective_names") or [f"objective {k}" for k in range(problem.num_objectives)]
    return f"{names[j]} ({'max' if problem.maximize_flags[j] else 'min'})"


def convergence(result, path=None, *, objective: int = 0, labels: dict | None = None):
    """The best (solid) and median (dashed) of objective ``objective`` per generation, one
    colour per replicate, of a ``search.RunResult`` (problem sense). ``labels``: optional
    ``{"y": ..., "title": ...}``. Writes a PNG to ``path`` if given; returns the Figure."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    m = result.best.shape[-1]
    if not (isinstance(objective, int) and 0 <= objective < m):
        raise ValueError(f"objective must be an index in [0, {m - 1}], got {objective!r}")
    labels = labels or {}
    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    gens = np.arange(result.best.shape[0])
    for r in range(result.best.shape[1]):
        line, = ax.plot(gens, result.best[:, r, objective], lw=1.5, label=f"replicate {r} best")
        ax.plot(gens, result.median[:, r, objective], "--", lw=1, color=line.get_color())
    ax.set_xlabel("generation")
    ax.set_ylabel(labels.get("y") or (_label(result.problem, objective) if result.problem else "objective"))
    ax.set_title(labels.get("title") or (result.problem.name if result.problem else ""))
    return _finish(fig, ax, path)


def front(result, path=None, *, objectives=(0, 1), labels: dict | None = None):
    """The non-dominated front of every replicate of a multi-objective ``search.RunResult``
    (``result.front(r).F``, problem sense), objectives ``objectives`` on the axes, over the
    final population in grey. ``labels``: optional ``{"x": ..., "y": ..., "title": ...}``.
    Writes a PNG to ``path`` if given; returns the Figure."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not result.multi_objective:
        raise ValueError("front needs a multi-objective run (e.g. NSGA2); plot a single objective with convergence")
    problem = result.problem
    i, j = objectives
    for k in (i, j):
        if not (isinstance(k, int) and 0 <= k < problem.num_objectives):
            raise ValueError(f"objectives must be two indices in [0, {problem.num_objectives - 1}], got {objectives!r}")
    labels = labels or {}
    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    pop = np.asarray(problem.from_minimization(np.asarray(result.state.fitness)))
    ax.plot(pop[..., i].ravel(), pop[..., j].ravel(), ".", color="0.75", ms=3, label="final population")
    for r in range(result.num_replicates):
        f = result.front(r).F
        order = np.argsort(f[:, i])
        ax.plot(f[order, i], f[order, j], "o-", ms=4, lw=1, label=f"replicate {r} front ({len(f)})")
    ax.set_xlabel(labels.get("x") or _label(problem, i))
    ax.set_ylabel(labels.get("y") or _label(problem, j))
    ax.set_title(labels.get("title") or problem.name)
    return _finish(fig, ax, path)
