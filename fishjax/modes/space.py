"""Scenario spaces: named, bounded parameters with a base point (dissertation section 7.2.1).

A scenario is one row of floats (SI units); a scenario *set* is an array [n, k] whose columns
are ``space.names``, so a population x scenario set is one batch. ``ScenarioSpace`` checks
rows against its limits (errors name the column and its range), samples uniformly inside them
and steps one parameter at a time from the base (boundary selection, section 7.3.1).

``CHAPTER7`` is Table 7.3: fin length 2-20 cm, depth 0.5-4 cm, Young's modulus 0.1-3.0 GPa,
reference speeds S1, S2 in 0-20 cm/s, segment durations r1, r2, r3 in 5-25 s
(t1 = r1, t2 = t1 + r2, t3 = t2 + r3; section 7.3.3). Its base scenario is the base fin
8.0 x 2.6 cm, 3.0 GPa with the base reference 0 -> 15 -> 5 cm/s (t = 10, 20, 25 s; times ours).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..units import CM, GPA


@dataclass(frozen=True)
class ScenarioSpace:
    """Named scenario parameters with [lower, upper] limits and a base point (SI units)."""

    names: tuple
    lower: tuple
    upper: tuple
    base: tuple
    units: tuple

    def __post_init__(self):
        k = len(self.names)
        if not all(len(x) == k for x in (self.lower, self.upper, self.base, self.units)):
            raise ValueError("names, lower, upper, base and units need one entry per parameter")
        if not np.all(np.asarray(self.lower) < np.asarray(self.upper)):
            raise ValueError("every lower limit must be below its upper limit")
        self.check(np.asarray(self.base)[None])

    def index(self, name: str) -> int:
        if name not in self.names:
            raise ValueError(f"unknown scenario parameter {name!r}; the space has {self.names}")
        return self.names.index(name)

    def check(self, rows) -> np.ndarray:
        """``rows`` [n, k] (or [k]) as float64 [n, k]; raises ValueError naming the first
        parameter outside its limits (or not finite)."""
        x = np.asarray(rows, dtype=float)
        if x.ndim == 1:
            x = x[None]
        if x.ndim != 2 or x.shape[1] != len(self.names):
            raise ValueError(f"scenarios must have shape [n, {len(self.names)}] (columns {self.names}), "
                             f"got {np.shape(rows)}")
        for j, name in enumerate(self.names):
            col = x[:, j]
            bad = ~np.isfinite(col) | (col < self.lower[j] - 1e-12) | (col > self.upper[j] + 1e-12)
            if np.any(bad):
                i = int(np.argmax(bad))
                u = self.units[j]
                raise ValueError(f"scenario parameter {name} must lie in [{self.lower[j]:g}, {self.upper[j]:g}] {u}, "
                                 f"got {col[i]!r} (row {i})")
        return x

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` scenarios uniform in the limits, [n, k] (``rng``: a NumPy Generator)."""
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        return lo + rng.random((n, len(self.names))) * (hi - lo)

    def axis(self, name: str, step: float) -> np.ndarray:
        """Base scenario repeated with ``name`` on a grid of spacing ``step`` from its lower
        to its upper limit, always through the base value: [m, k]."""
        j = self.index(name)
        b, lo, hi = self.base[j], self.lower[j], self.upper[j]
        down = b - step * np.arange(int(np.floor((b - lo) / step + 1e-9)) + 1)[::-1]
        up = b + step * np.arange(1, int(np.floor((hi - b) / step + 1e-9)) + 1)
        rows = np.tile(np.asarray(self.base, float), (len(down) + len(up), 1))
        rows[:, j] = np.concatenate([down, up])
        return rows

    def scale(self, rows, names=None) -> np.ndarray:
        """Rows mapped to [0, 1] per parameter (columns ``names``, default all)."""
        idx = [self.index(n) for n in (names or self.names)]
        lo, hi = np.asarray(self.lower)[idx], np.asarray(self.upper)[idx]
        return (np.asarray(rows, float)[..., idx] - lo) / (hi - lo)


def contiguous_span(ok, i0: int) -> tuple[int, int]:
    """(lo, hi): the indices bounding the run of True in ``ok`` that contains ``i0``
    (``ok[i0]`` must be True)."""
    ok = np.asarray(ok, bool)
    lo = hi = int(i0)
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < len(ok) - 1 and ok[hi + 1]:
        hi += 1
    return lo, hi


def inside_box(fins, box, names=None) -> np.ndarray:
    """bool [n]: rows of ``fins`` [n, len(names)] within ``box`` {name: (lo, hi)} on every column."""
    names = names or tuple(box)
    x = np.asarray(fins, float)
    return np.all([(x[:, j] >= box[n][0] - 1e-12) & (x[:, j] <= box[n][1] + 1e-12) for j, n in enumerate(names)], axis=0)


CHAPTER7 = ScenarioSpace(
    names=("length", "depth", "modulus", "s1", "s2", "r1", "r2", "r3"),
    lower=(2.0 * CM, 0.5 * CM, 0.1 * GPA, 0.0, 0.0, 5.0, 5.0, 5.0),
    upper=(20.0 * CM, 4.0 * CM, 3.0 * GPA, 20.0 * CM, 20.0 * CM, 25.0, 25.0, 25.0),
    base=(8.0 * CM, 2.6 * CM, 3.0 * GPA, 15.0 * CM, 5.0 * CM, 10.0, 10.0, 5.0),
    units=("m", "m", "Pa", "m/s", "m/s", "s", "s", "s"),
)
FIN = ("length", "depth", "modulus")


def chapter7_scenario(length, depth, modulus, s1, s2, t1, t2, t3) -> np.ndarray:
    """One chapter-7 scenario row from a fin (m, m, Pa) and a reference given by its speeds
    (m/s) and breakpoint times (s, 0 < t1 < t2 < t3, each segment 5-25 s). Raises ValueError
    naming the parameter out of Table 7.3's limits."""
    for name, a, b in (("t2", t1, t2), ("t3", t2, t3)):
        if not b > a:
            raise ValueError(f"reference time {name} must exceed the previous breakpoint "
                             f"(t1 < t2 < t3, each segment 5-25 s), got {b!r} after {a!r}")
    return CHAPTER7.check([length, depth, modulus, s1, s2, t1, t2 - t1, t3 - t2])[0]


def reference_args(rows) -> np.ndarray:
    """Chapter-7 rows [n, 8] -> reference arguments [n, 5] = (s1, s2, t1, t2, t3)."""
    x = np.asarray(rows, float)
    t = np.cumsum(x[:, 5:8], axis=1)
    return np.concatenate([x[:, 3:5], t], axis=1)
