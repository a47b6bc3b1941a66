"""An execution mode as data: the scenarios tested while discovering it (with their
feasibility), the controller evolved for it, and a classifier that answers "is this robot
inside the mode?".

``contains`` is a nearest-neighbour rule on the tested fins, in coordinates scaled to [0, 1]
by the space's limits (a fin is inside when its nearest tested fin is feasible), with the fin
model's length >= 3 x depth limit as a hard rule. It needs no shape assumption (the feasible
regions of Fig. 7.7 are not boxes) and improves as more scenarios are tested; ``box`` is the
bounding box of the feasible fins (the red boxes of Fig. 7.7 for boundary selection).

Saved as ``<path>.npz`` (arrays) + ``<path>.json`` (names, units, controller, provenance);
``Mode.load`` round-trips both.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .feasibility import MIN_ASPECT
from .space import CHAPTER7, FIN, ScenarioSpace


@dataclass
class Mode:
    space: ScenarioSpace
    tested: np.ndarray  # [n, k] scenario rows
    feasible: np.ndarray  # [n] bool
    controller_genes: np.ndarray | None = None  # [D] in [0, 1] (decode_ch7 for chapter 7)
    weight_seed: int | None = None  # the controller's initial-weight seed
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        self.tested = self.space.check(self.tested) if len(self.tested) else np.zeros((0, len(self.space.names)))
        self.feasible = np.asarray(self.feasible, bool).reshape(-1)
        if len(self.feasible) != len(self.tested):
            raise ValueError(f"feasible has {len(self.feasible)} entries for {len(self.tested)} tested scenarios")

    def box(self, names=FIN) -> dict:
        """{name: (min, max)} over the feasible tested scenarios (SI units)."""
        x = self.tested[self.feasible]
        if len(x) == 0:
            raise ValueError("the mode has no feasible scenario")
        return {n: (float(x[:, self.space.index(n)].min()), float(x[:, self.space.index(n)].max())) for n in names}

    def contains(self, rows, names=FIN, chunk=4096) -> np.ndarray:
        """bool [n]: fins of ``rows`` ([n, len(names)] in the order of ``names``, SI units)
        whose nearest tested fin is feasible, and length >= 3 x depth."""
        q = np.atleast_2d(np.asarray(rows, float))
        if q.shape[1] != len(names):
            raise ValueError(f"rows must have {len(names)} columns {names}, got shape {q.shape}")
        if len(self.tested) == 0:
            raise ValueError("the mode has no tested scenario to classify with")
        idx = [self.space.index(n) for n in names]
        lo, hi = np.asarray(self.space.lower)[idx], np.asarray(self.space.upper)[idx]
        ref = (self.tested[:, idx] - lo) / (hi - lo)
        qs = (q - lo) / (hi - lo)
        near = np.empty(len(q), int)
        for s in range(0, len(q), chunk):
            d = ((qs[s:s + chunk, None, :] - ref[None]) ** 2).sum(-1)
            near[s:s + chunk] = np.argmin(d, axis=1)
        inside = self.feasible[near]
        if "length" in names and "depth" in names:
            inside &= q[:, names.index("length")] >= MIN_ASPECT * q[:, names.index("depth")] - 1e-12
        return inside

    def save(self, path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = dict(tested=self.tested, feasible=self.feasible)
        if self.controller_genes is not None:
            arrays["controller_genes"] = np.asarray(self.controller_genes, float)
        np.savez(path.with_suffix(".npz"), **arrays)
        meta = dict(names=list(self.space.names), lower=list(self.space.lower), upper=list(self.space.upper),
                    base=list(self.space.base), units=list(self.space.units), weight_seed=self.weight_seed,
                    n_tested=int(len(self.tested)), n_feasible=int(self.feasible.sum()),
                    box={k: list(v) for k, v in self.box().items()} if self.feasible.any() else None,
                    info=self.info)
        path.with_suffix(".json").write_text(json.dumps(meta, indent=1, default=float))

    @classmethod
    def load(cls, path) -> "Mode":
        path = Path(path)
        try:
            meta = json.loads(path.with_suffix(".json").read_text())
            with np.load(path.with_suffix(".npz")) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, KeyError) as e:
            raise ValueError(f"cannot read the mode saved at {path} (.json + .npz): {e}") from e
        space = ScenarioSpace(tuple(meta["names"]), tuple(meta["lower"]), tuple(meta["upper"]), tuple(meta["base"]),
                              tuple(meta["units"]))
        return cls(space, arrays["tested"], arrays["feasible"], arrays.get("controller_genes"), meta["weight_seed"],
                   meta.get("info", {}))


def chapter7_mode(tested, feasible, **kw) -> Mode:
    return Mode(CHAPTER7, tested, feasible, **kw)
