"""Unit conversions used at the edges (inputs, tables, plots). Code is SI inside."""
import math

DEG = math.pi / 180.0  # rad per degree
CM = 0.01  # m per cm
MM = 0.001  # m per mm
GPA = 1e9  # Pa per GPa
MPA = 1e6  # Pa per MPa
MW = 1e-3  # W per mW


def deg(x):
    """Degrees -> radians."""
    return x * DEG


def to_deg(x):
    """Radians -> degrees."""
    return x / DEG


def cm(x):
    """Centimetres -> metres."""
    return x * CM


def to_cm(x):
    """Metres -> centimetres (also m/s -> cm/s)."""
    return x / CM
