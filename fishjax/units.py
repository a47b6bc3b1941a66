"""Unit conversions used at the edges (inputs, tables, plots). Code is SI inside."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    import jax
    import numpy as np

#: a number or an array of them: each conversion returns the kind it is given
Value = TypeVar("Value", float, "np.ndarray", "jax.Array")

DEG = math.pi / 180.0  # rad per degree
CM = 0.01  # m per cm
MM = 0.001  # m per mm
GPA = 1e9  # Pa per GPa
MPA = 1e6  # Pa per MPa
MW = 1e-3  # W per mW


def deg(x: Value) -> Value:
    """Degrees -> radians."""
    return x * DEG


def to_deg(x: Value) -> Value:
    """Radians -> degrees."""
    return x / DEG


def cm(x: Value) -> Value:
    """Centimetres -> metres."""
    return x * CM


def to_cm(x: Value) -> Value:
    """Metres -> centimetres (also m/s -> cm/s)."""
    return x / CM
