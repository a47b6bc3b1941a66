"""Chapter-3 pieces shared by the ``e3_*`` experiments: the gene tables of section 3.1.3,
the fixed settings, (fish, controller) builders and one GA driver.

Gene ranges (section 3.1.3; genomes in [0, 1], SI units after decoding):
Matsuoka a, b, c in [0, 10] and tau, T in [0.01, 10] s (the printed lower bound 0 would
divide by zero; 0.01 s = 10 time steps keeps the oscillator resolvable, docs/chapter3.md);
sinusoid amplitude and bias in [0, 720] degrees, frequency in [0, 20] Hz; spring
coefficient s in [0, 1.8e-2] N m/rad. Commands beyond the servo's +/-55 degrees and
1.79 rad/s (``SERVO_RATE_LIMIT``) are allowed: the servo model saturates them (section 3.1.2).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from ... import robots
from ...control.signals import Matsuoka, Sinusoid
from ...design import evaluate_designs, fish_problem
from ...genes import GeneSpace
from ...physics import DEFAULT_DT
from ...search import GA, Problem, run
from ...units import DEG
from ..common import checkpoint

TIME_CONSTANT_MIN = 0.01  # s, lower end of the Matsuoka tau and T genes (ours; printed: 0)
SPRING_MAX = 1.8e-2  # N m/rad (section 3.1.3)
PROTOTYPE_SPRING = 1.8e-3  # N m/rad, the default prototype fin (section 3.3.2)

AMPLITUDE = (0.0, 720.0 * DEG)  # rad
BIAS = (0.0, 720.0 * DEG)  # rad
FREQUENCY = (0.0, 20.0)  # Hz
SPRING = (0.0, SPRING_MAX)  # N m/rad

SINUSOID_GENES = GeneSpace.create({"amplitude": AMPLITUDE, "frequency": FREQUENCY})
TURNING_SINUSOID_GENES = GeneSpace.create({"amplitude": AMPLITUDE, "frequency": FREQUENCY, "bias": BIAS})
MNO_GENES = GeneSpace.create({"a": (0.0, 10.0), "b": (0.0, 10.0), "c": (0.0, 10.0),
                              "tau": (TIME_CONSTANT_MIN, 10.0), "T": (TIME_CONSTANT_MIN, 10.0)})
SPRING_GENES = GeneSpace.create({"spring": SPRING})

# GA settings of section 3.2 / 3.5 (pop 125, 100 generations, 30 runs); used where the
# chapter gives none (3.6-3.9). Quick: tiny, and one simulation config for every
# experiment so JAX compiles each controller type once.
GA_FULL = dict(runs=30, population=125, generations=100)
GA_QUICK = dict(runs=2, population=16, generations=3)
# Integration steps of the full searches (RK4; benchmarks/timestep.py, 256 random genomes plus
# the box corners per gene space, fitness against dt = 1 ms; docs/chapter3.md). A fixed
# 30-degree sinusoid at <= 0.9 Hz (3.3-3.5) is smooth: 5 ms moves no fitness by more than 1e-5
# of the best and runs 5-6x faster. Evolved commands (3.6-3.9: up to 720 degrees and 20 Hz,
# the servo saturating in angle and rate) are not: 5 ms misranks them (errors up to 31 % of
# the best fitness), 2 ms keeps the ranking (Spearman >= 0.998, the same best genome) at 2x.
FIXED_GAIT_DT = 5e-3  # s
EVOLVED_GAIT_DT = 2e-3  # s
SIM_QUICK = dict(duration=3.0, window_start=1.0, dt=2e-3, record_dt=0.02)
RECORD_DT = 0.02  # s: 25 Hz Nyquist covers the 20 Hz frequency gene (Fig. 3.11 spectra)


def join(*spaces: GeneSpace, prefixes=None) -> GeneSpace:
    """Concatenate gene spaces; ``prefixes`` (one string per space) renames their genes."""
    prefixes = prefixes or [""] * len(spaces)
    if len(prefixes) != len(spaces):
        raise ValueError(f"prefixes needs one entry per space ({len(spaces)}), got {len(prefixes)}")
    genes = tuple(dataclasses.replace(g, name=p + g.name) for s, p in zip(spaces, prefixes) for g in s.genes)
    names = [g.name for g in genes]
    if len(set(names)) != len(names):
        raise ValueError(f"gene names must be unique, got {names}")
    return GeneSpace(genes)


def _f32(x):
    return jnp.asarray(x, jnp.float32)


def sinusoid(params: dict, prefix: str = "", amplitude=None, frequency=None, bias=0.0) -> Sinusoid:
    """Eq. 3.4 from decoded genes ``prefix + amplitude|frequency|bias`` (rad, Hz, rad);
    a gene that is absent takes the keyword's fixed value."""
    get = lambda k, v: params.get(prefix + k, v)
    return Sinusoid(amplitude=_f32(get("amplitude", amplitude)), frequency=_f32(get("frequency", frequency)),
                    bias=_f32(get("bias", bias)))


def matsuoka(params: dict) -> Matsuoka:
    """Matsuoka oscillator from decoded genes a, b, c, tau (s), T (s); output 1 rad per unit."""
    return Matsuoka(a=_f32(params["a"]), b=_f32(params["b"]), c=_f32(params["c"]), tau=_f32(params["tau"]),
                    T=_f32(params["T"]), gain=_f32(1.0))


def prototype(params: dict, segments: int = 3, spring=PROTOTYPE_SPRING):
    """The chapter-3 servo prototype (8.0 x 2.5 cm fin) with spring gene ``spring`` (N m)
    if present, else the fixed ``spring``."""
    return robots.servo_prototype(segments, stiffness=_f32(params.get("spring", spring)))


def sim(cfg) -> dict:
    """Simulation keywords of ``fish_problem`` / ``evaluate_designs`` from a config (its
    ``dt`` setting is the largest step, ``max_dt``)."""
    return dict(duration=float(cfg["duration"]), window_start=float(cfg["window_start"]),
                max_dt=float(cfg.get("dt", DEFAULT_DT)), record_dt=float(cfg.get("record_dt", RECORD_DT)))


@dataclass
class Evolved:
    """One GA experiment: the problem, the run and each replicate's best design."""

    problem: Problem
    result: object  # search.RunResult
    genomes: np.ndarray  # [R, D] best genome per run
    fitness: np.ndarray  # [R] best objective per run (problem sense)
    params: dict  # decoded best genomes {name: [R]}
    cfg: dict

    @property
    def batch(self) -> int:
        return int(self.cfg["runs"]) * int(self.cfg["population"])

    @property
    def best(self) -> int:
        """Index of the overall best run."""
        return int(np.nanargmax(np.where(np.isfinite(self.fitness), self.fitness, -np.inf)))

    def swim(self, genomes=None):
        """Re-swim genomes (default: every run's best) with the search's own settings and
        compiled batch shape; metrics with ``record`` (trajectory, command, hinge)."""
        space, design = self.problem.space, self.problem.info["design"]
        g = self.genomes if genomes is None else genomes
        return evaluate_designs(space, design, g, pad_to=self.batch, **sim(self.cfg))


def evolve(cfg, out_dir, key, tag: str, space: GeneSpace, design, objective="speed", history=None) -> Evolved:
    """GA (fishjax.search.GA defaults: tournament 3, elitism 1, single-point crossover 0.75,
    mutation sd 0.1 clipped) maximising ``objective`` of ``design(decoded genes)``."""
    prob = fish_problem(design, space, objective, name=tag, **sim(cfg))
    algo = GA(int(cfg["population"]), space.size)
    res = run(algo, prob, key, int(cfg["generations"]), int(cfg["runs"]), history=history,
              **checkpoint(cfg, out_dir, tag))
    fitness = np.asarray(res.F[:, 0], np.float64)
    params = {k: np.asarray(v, np.float64) for k, v in zip(space.names, res.X.T)}
    return Evolved(prob, res, np.asarray(res.state.best_genome, np.float32), np.where(np.isfinite(fitness), fitness,
                   np.nan), params, dict(cfg))


def spectrum(signal, dt: float, pad: int = 8):
    """One-sided amplitude spectrum of a sampled signal (mean removed, zero-padded ``pad``x):
    (frequencies Hz, amplitudes in the signal's unit)."""
    x = np.asarray(signal, float)
    x = x - x.mean()
    n = len(x) * pad
    amp = 2.0 * np.abs(np.fft.rfft(x, n)) / len(x)
    return np.fft.rfftfreq(n, dt), amp


def fundamental(signal, dt: float) -> float:
    """Frequency of the largest spectral peak (the chapter's 'fundamental frequency'), Hz."""
    f, a = spectrum(signal, dt)
    return float(f[1:][np.argmax(a[1:])])


def window(record, cfg):
    """Boolean mask of the record samples inside the evaluation window."""
    return np.asarray(record["t"])[0] >= float(cfg["window_start"]) - 1e-9


def controller_designs(cfg, with_spring: bool):
    """(sinusoid, MNO) gene spaces and designs on the prototype; with_spring adds the
    spring gene (3.7), else the spring is fixed at ``cfg['spring']`` (3.6)."""
    segs, s = int(cfg["segments"]), float(cfg.get("spring", PROTOTYPE_SPRING))
    extra = (SPRING_GENES,) if with_spring else ()
    fish = lambda p: prototype(p, segs, spring=s)
    return {"sinusoid": (join(SINUSOID_GENES, *extra), lambda p: (fish(p), sinusoid(p))),
            "mno": (join(MNO_GENES, *extra), lambda p: (fish(p), matsuoka(p)))}


def evolve_controllers(cfg, out_dir, key, with_spring: bool):
    """Both GA experiments; returns {kind: (Evolved, re-swum metrics of each run's best)}."""
    out = {}
    for i, (kind, (space, design)) in enumerate(controller_designs(cfg, with_spring).items()):
        ev = evolve(cfg, out_dir, jax.random.fold_in(key, i), kind, space, design)
        out[kind] = (ev, ev.swim())
    return out


def command_spectra(runs: dict, cfg):
    """Spectra of each kind's overall best command over the evaluation window, and the
    fundamental frequency of every run's best command: {kind: (f, amp, fundamentals [R])}."""
    out = {}
    for kind, (ev, m) in runs.items():
        rec = m["record"]
        w = window(rec, cfg)
        dt = float(rec["t"][0, 1] - rec["t"][0, 0])
        f, a = spectrum(rec["command"][ev.best, w], dt)
        out[kind] = (f, a, np.array([fundamental(c[w], dt) for c in rec["command"]]))
    return out


def plot_path(ax, record, i: int, label: str, **kw):
    """Centre-of-mass path (cm) of batch member ``i`` of a record."""
    ax.plot(np.asarray(record["x"][i]) * 100, np.asarray(record["y"][i]) * 100, label=label, **kw)
    ax.set_xlabel("x (cm)"), ax.set_ylabel("y (cm)"), ax.set_aspect("equal", adjustable="datalim")
