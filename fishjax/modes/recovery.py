"""The recovery loop of dissertation chapter 8 (section 8.4): notice that the robot has left
its mode, rebuild a model of itself, pick or evolve a controller, carry on.

One mission of a chapter-7 fish with a mode's MFAC, in three phases:

A. **Tracking and detection.** The fish tracks its reference with the controller of its
   current mode; at ``switch_time`` its fin is damaged (it is not told). The
   :class:`DepartureDetector` watches only the fish's own signals, the error r - y: once the
   trailing-window mean |r - y| exceeds ``factor`` x the largest value it had in the
   mission's first ``calibration`` s (its healthy level), the fish has left its mode.
B. **Self-modelling.** The fish stops tracking and swims EEA experiments (open-loop gaits
   chosen to split its hypotheses, ``modes.selfmodel``) with its damaged fin; the EEA's best
   fin (length, depth, modulus) is its self-model.
C. **Controller choice and carrying on.** The first mode of the library whose classifier
   (``Mode.contains``) holds the self-model gives its controller; if none does, a controller
   is evolved on the self-model (``discover`` with the self-model as the only scenario: DE
   over the chapter-7 MFAC genes and, with ``gait_amplitude``, the tail amplitude: a new
   gait, since a fin that lost thrust cannot reach the reference at the modes' 20 deg). The
   fish then tracks the reference again, from rest, with the chosen controller.

The final tracking error (MAE over phase C after ``settle`` s) is compared with the same
phase C run by *no recovery* (the mode's controller kept) and by an *oracle* that makes
the choice of phase C with the true damaged fin instead of the self-model. All three
restart from rest with fresh controller weights, so they differ only in the controller.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import jax
import numpy as np

from ..units import CM
from .discovery import Chapter7Tracking, VolumeSelection, discover, repeated_reference
from .mode import Mode
from .selfmodel import FinModel, fin_eea
from .space import CHAPTER7


@dataclass(frozen=True)
class DepartureDetector:
    """Has the fish left its mode? From its own tracking error only (module docstring).

    ``window`` s of trailing mean |r - y|; healthy level = its largest value over
    [``settle``, ``calibration``) s of the mission (at least ``floor`` m/s); departure = the
    first time after ``calibration`` at which it exceeds ``factor`` x that level."""

    window: float = 10.0  # s
    factor: float = 1.5  # the chapter's 1.5 x rule (7.6)
    calibration: float = 120.0  # s: two periods of the reference restarted every 60 s
    settle: float = 10.0  # s
    floor: float = 0.5 * CM  # m/s

    def __post_init__(self):
        for name in ("window", "calibration", "factor", "floor"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        if not 0 <= self.settle < self.calibration:
            raise ValueError(f"settle must lie in [0, calibration={self.calibration}) s, got {self.settle!r}")

    def trailing_error(self, t, r, y) -> np.ndarray:
        """Causal mean |r - y| [m/s] over the last ``window`` s at each record time ``t`` [s]
        (records equally spaced; shorter at the start)."""
        t, e = np.asarray(t, float), np.abs(np.asarray(r, float) - np.asarray(y, float))
        step = t[1] - t[0]
        w = max(int(round(self.window / step)), 1)
        c = np.concatenate([[0.0], np.cumsum(e)])
        i = np.arange(1, len(e) + 1)
        lo = np.maximum(i - w, 0)
        return (c[i] - c[lo]) / (i - lo)

    def level(self, t, r, y) -> float:
        """The healthy level [m/s]: largest trailing error once its window lies in
        [settle, calibration) s, at least ``floor``."""
        t = np.asarray(t, float)
        m = self.trailing_error(t, r, y)
        ok = (t - self.window >= self.settle - 1e-9) & (t < self.calibration)
        if not ok.any():
            raise ValueError(f"the record ({t[0]:g}-{t[-1]:g} s) has no full window in the calibration period "
                             f"[{self.settle}, {self.calibration}) s")
        return float(max(np.max(m[ok]), self.floor))

    def detect(self, t, r, y) -> float | None:
        """The departure time [s], or None if the error never leaves its healthy level."""
        t = np.asarray(t, float)
        m = self.trailing_error(t, r, y)
        over = (t >= self.calibration) & (m > self.factor * self.level(t, r, y))
        return float(t[np.argmax(over)]) if over.any() else None


def fin_row(fin) -> np.ndarray:
    """A chapter-7 scenario [8]: the base reference with fin (length, depth, modulus) (m, m, Pa)."""
    row = np.asarray(CHAPTER7.base, float).copy()
    row[:3] = np.asarray(fin, float).reshape(3)
    return CHAPTER7.check(row)[0]


@dataclass(frozen=True)
class Recovery:
    """Settings of the recovery loop (module docstring). ``eea``: the self-modelling EEA
    (``selfmodel.fin_eea`` settings) and ``rounds`` of it; ``population`` x ``generations``:
    the DE that evolves a controller on the self-model when no mode holds it, with its NCO
    amplitude in ``gait_amplitude`` (rad; None: the modes' 20 deg)."""

    switch_time: float = 120.0  # s, the damage (unknown to the fish), after the detector's calibration
    horizon: float = 180.0  # s, phase A's record (detection must fall inside it)
    carry_on: float = 60.0  # s, phase C
    settle: float = 10.0  # s, phase C's error is taken after it
    rounds: int = 8
    eea: object = field(default_factory=fin_eea)
    population: int = 20
    generations: int = 10
    detector: DepartureDetector = DepartureDetector()
    duration: float = 60.0  # s, the tracking loop of the evolved controller's fitness
    dt: float = 2e-3
    gait_amplitude: tuple | None = (math.radians(10.0), math.radians(40.0))

    def __post_init__(self):
        for name in ("switch_time", "horizon", "carry_on", "duration", "dt"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number of seconds, got {v!r}")
        if not self.switch_time < self.horizon:
            raise ValueError(f"switch_time ({self.switch_time} s) must fall inside the horizon ({self.horizon} s)")
        if not 0 <= self.settle < self.carry_on:
            raise ValueError(f"settle must lie in [0, carry_on={self.carry_on}) s, got {self.settle!r}")
        if not (isinstance(self.rounds, int) and 1 <= self.rounds <= self.eea.max_experiments):
            raise ValueError(f"rounds must be an integer in [1, eea.max_experiments={self.eea.max_experiments}], "
                             f"got {self.rounds!r}")
        for name, lo in (("population", 5), ("generations", 1)):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= lo):
                raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
        if self.gait_amplitude is not None and not 0 < self.gait_amplitude[0] < self.gait_amplitude[1] <= math.radians(55):
            raise ValueError(f"gait_amplitude must be (low, high) rad with 0 < low < high <= 55 deg, "
                             f"got {self.gait_amplitude!r}")

    def tracking(self, weight_seed: int, evolved: bool = False) -> Chapter7Tracking:
        """The chapter-7 tracking cost of a library controller (9 genes) or an evolved one
        (with the amplitude gene when ``gait_amplitude`` is set)."""
        return Chapter7Tracking(weight_seed=int(weight_seed), duration=self.duration, dt=self.dt,
                                amplitude_range=self.gait_amplitude if evolved else None)

    def choose(self, key, library, fin) -> dict:
        """The controller for a fish whose fin is ``fin`` (m, m, Pa): the first library mode
        that contains it, else one evolved on it. dict(genes, weight_seed, mode (index or
        None), evolved (bool), cost (m/s, the evolved controller's fitness))."""
        for i, mode in enumerate(library):
            if mode.controller_genes is not None and bool(mode.contains(np.asarray(fin, float)[None])[0]):
                return dict(genes=np.asarray(mode.controller_genes, float), weight_seed=int(mode.weight_seed or 0),
                            mode=i, evolved=False, cost=float("nan"))
        seed = int(library[0].weight_seed or 0) if library else 0
        space = dataclasses.replace(CHAPTER7, base=tuple(fin_row(fin)))
        cost = self.tracking(seed, evolved=True)
        run = discover(key, space=space, selection=VolumeSelection(), cost=cost, num_dims=cost.num_dims,
                       feasible=lambda rows: np.ones(len(rows), bool), population=self.population, iterations=1,
                       generations=self.generations, runs=1)
        return dict(genes=np.asarray(run.best_genes[0], float), weight_seed=seed, mode=None, evolved=True,
                    cost=float(run.best_cost[0]))

    def mission(self, key, library: list[Mode], current: int, healthy_fin, damaged_fin, *,
                checkpoint: str | None = None, identity: str = "") -> dict:
        """One mission (phases A-C) of the fish flying the controller of ``library[current]``
        with ``healthy_fin`` damaged to ``damaged_fin`` at ``switch_time``. Returns dict with
        ``detected_at`` (s or None), ``self_model`` [3], ``choice`` / ``oracle`` (see
        :meth:`choose`), ``mae`` {no_recovery, recovery, oracle} (m/s over phase C),
        ``records`` (phase A and the three phase-C runs: t, r, y, u) and ``eea`` (its state;
        checkpointed every round at ``checkpoint``, from which a rerun of the same ``identity``
        resumes: ``EEA.run``)."""
        if not 0 <= current < len(library):
            raise ValueError(f"current must index the library of {len(library)} modes, got {current!r}")
        mode = library[current]
        if mode.controller_genes is None:
            raise ValueError(f"library[{current}] has no controller")
        healthy, damaged = fin_row(healthy_fin), fin_row(damaged_fin)
        old = dict(genes=np.asarray(mode.controller_genes, float), weight_seed=int(mode.weight_seed or 0))
        task = self.tracking(old["weight_seed"])
        a = task.run(old["genes"][None], healthy[None], fish_after_rows=damaged[None], switch_time=self.switch_time,
                     duration=self.horizon, record_dt=0.05, reference=repeated_reference)
        rec_a = {k: np.asarray(v)[0] for k, v in a["record"].items()}
        detected = self.detector.detect(rec_a["t"], rec_a["r"], rec_a["y"])
        out = dict(detected_at=detected, records=dict(tracking=rec_a))
        if detected is None:
            return out
        state = self.eea.run(jax.random.fold_in(key, 1), FinModel(*(float(x) for x in damaged[:3])), self.rounds,
                             checkpoint=checkpoint, identity=identity)
        self_model = self.eea.best(state).row()
        choice = self.choose(jax.random.fold_in(key, 2), library, self_model)
        oracle = self.choose(jax.random.fold_in(key, 2), library, damaged[:3])  # same DE key: only the fin differs
        mae = {}
        for name, c in (("no_recovery", old), ("recovery", choice), ("oracle", oracle)):
            r = self.tracking(c["weight_seed"], c.get("evolved", False)).run(c["genes"][None], damaged[None], duration=self.carry_on,
                                                    record_dt=0.05, reference=repeated_reference)
            rec = {k: np.asarray(v)[0] for k, v in r["record"].items()}
            keep = rec["t"] >= self.settle
            mae[name] = float(np.mean(np.abs(rec["r"] - rec["y"])[keep])) if bool(np.asarray(r["feasible"])[0]) \
                else float("nan")
            out["records"][name] = rec
        out.update(self_model=self_model, choice=choice, oracle=oracle, mae=mae, eea=state,
                   experiments_s=float(self.rounds * self.eea.duration))
        return out
