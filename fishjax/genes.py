"""Gene spaces: genomes live in [0, 1]^D and decode to named physical parameters.

    space = GeneSpace.create({"amplitude": (0.08, 0.5), "frequency": (0.5, 3.0)})
    params = space.decode(genomes)        # dict name -> array [...], SI units
    genomes = space.encode(params)

Each chapter declares its table (e.g. Table 4.1) as one ``GeneSpace`` in its experiment
module; ``scale="log"`` maps a gene geometrically (for ranges spanning decades),
``integer=True`` rounds after the linear map (sizes such as MFAC's N); ``unit`` names the
unit the bounds (and so the decoded values) are in, e.g. ``"Pa"``, ``"Hz"``, ``"deg"``:
the search reports its answer in it (``RunResult.best_design``, :meth:`GeneSpace.format`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import jax.numpy as jnp


@dataclass(frozen=True)
class Gene:
    name: str
    lower: float
    upper: float
    scale: str = "linear"  # "linear" | "log"
    integer: bool = False
    unit: str = ""  # the unit of lower, upper and the decoded value ("" for a pure number)

    def __post_init__(self):
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)):
            raise ValueError(f"gene {self.name!r}: bounds must be finite, got [{self.lower}, {self.upper}]")
        if not self.upper > self.lower:
            raise ValueError(f"gene {self.name!r}: upper {self.upper} must exceed lower {self.lower}")
        if self.scale not in ("linear", "log"):
            raise ValueError(f"gene {self.name!r}: scale must be 'linear' or 'log', got {self.scale!r}")
        if self.scale == "log" and self.lower <= 0:
            raise ValueError(f"gene {self.name!r}: a log gene needs lower > 0, got {self.lower}")
        if not isinstance(self.unit, str):
            raise ValueError(f"gene {self.name!r}: unit must be a string such as 'Pa' or 'Hz', got {self.unit!r}")

    def decode(self, g):
        g = jnp.clip(g, 0.0, 1.0)
        if self.scale == "log":
            v = self.lower * (self.upper / self.lower) ** g
        else:
            v = self.lower + g * (self.upper - self.lower)
        return jnp.round(v) if self.integer else v

    def encode(self, v):
        v = jnp.asarray(v)
        if self.scale == "log":
            return jnp.log(v / self.lower) / jnp.log(self.upper / self.lower)
        return (v - self.lower) / (self.upper - self.lower)


@dataclass(frozen=True)
class GeneSpace:
    genes: tuple[Gene, ...]

    def __post_init__(self):
        if not self.genes:
            raise ValueError("a GeneSpace needs at least one gene")
        names = [g.name for g in self.genes]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"gene names must be unique, got {twice} more than once")

    @classmethod
    def create(cls, table: dict, **options) -> "GeneSpace":
        """``table``: name -> (lower, upper), (lower, upper, unit) or (lower, upper, dict of
        Gene options such as ``{"scale": "log", "unit": "Pa"}``)."""
        genes = []
        for name, spec in table.items():
            if not isinstance(spec, (tuple, list)) or len(spec) not in (2, 3):
                raise ValueError(f"gene {name!r}: give (lower, upper), (lower, upper, unit) or (lower, upper, "
                                 f"options), got {spec!r}")
            lo, hi, *rest = spec
            extra = rest[0] if rest else {}
            extra = {"unit": extra} if isinstance(extra, str) else dict(extra)
            unknown = sorted(set({**options, **extra}) - {"scale", "integer", "unit"})
            if unknown:
                raise ValueError(f"gene {name!r}: unknown options {unknown}; known: scale, integer, unit")
            genes.append(Gene(name, float(lo), float(hi), **{**options, **extra}))
        return cls(tuple(genes))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(g.name for g in self.genes)

    @property
    def size(self) -> int:
        return len(self.genes)

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(g.unit for g in self.genes)

    def values(self, genomes):
        """genomes [..., D] in [0, 1] -> the decoded values [..., D], each in its gene's unit."""
        return jnp.stack(list(self.decode(genomes).values()), axis=-1)

    def format(self, values) -> str:
        """One line per gene of one design ``values [D]`` (decoded, e.g. a ``RunResult.X``
        row): ``name = value unit``."""
        values = [float(v) for v in jnp.asarray(values).reshape(-1)]
        if len(values) != self.size:
            raise ValueError(f"a design of this space has {self.size} values {self.names}, got {len(values)}")
        width = max(len(n) for n in self.names)
        return "\n".join(f"{g.name:<{width}} = {v:.4g} {g.unit}".rstrip() for g, v in zip(self.genes, values))

    def decode(self, genomes) -> dict:
        """genomes [..., D] in [0, 1] (clipped) -> {name: array [...]}."""
        genomes = jnp.asarray(genomes)
        if genomes.shape[-1] != self.size:
            raise ValueError(f"genomes have {genomes.shape[-1]} genes, this space {self.size}: {self.names}")
        return {g.name: g.decode(genomes[..., i]) for i, g in enumerate(self.genes)}

    def encode(self, params: dict):
        """{name: array [...]} -> genomes [..., D] (inverse of decode, before integer rounding)."""
        return jnp.stack([g.encode(params[g.name]) for g in self.genes], axis=-1)
