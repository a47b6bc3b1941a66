"""fishjax: batched, reproducible simulation and evolution of flexible-fin robotic fish.

Importing fishjax before jax exposes every CPU core as a JAX host device (XLA runs one CPU
device's loop on one core), so ``evaluate`` spreads a batch over all cores. Set
``FISHJAX_HOST_DEVICES=1`` (or your own ``XLA_FLAGS``) to opt out. Compiled JAX programs
are cached on disk in ``~/.cache/fishjax/xla`` (``FISHJAX_XLA_CACHE=0`` opts out), the C
kernels in ``~/.cache/fishjax/kernels`` (``fishjax.engine``).
"""
import os as _os
import sys as _sys
from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("fishjax")  # the installed distribution's (pyproject.toml)
except _metadata.PackageNotFoundError:  # run from a source tree that is not installed
    __version__ = "0+unknown"

if "jax" not in _sys.modules and "xla_force_host_platform_device_count" not in _os.environ.get("XLA_FLAGS", ""):
    _n = _os.environ.get("FISHJAX_HOST_DEVICES") or str(_os.cpu_count() or 1)
    _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={_n}").strip()

import jax as _jax

if _os.environ.get("FISHJAX_XLA_CACHE", "1") != "0" and not _jax.config.jax_compilation_cache_dir:
    # persistent XLA cache: a second process reuses the compiled JAX programs (init/finish of the
    # kernel path, the JAX path); FISHJAX_XLA_CACHE=0 or your own jax_compilation_cache_dir opts out
    _jax.config.update("jax_compilation_cache_dir", _os.path.join(_os.path.expanduser("~"), ".cache", "fishjax", "xla"))
    _jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)

from . import control, loops, metrics, plot, robots, search, units
from .cluster import distributed
from .control.signals import Matsuoka, PWRSquareWave, Sinusoid
from .design import evaluate_designs, fish_problem
from .genes import Gene, GeneSpace
from .loops import broadcast_batch, evaluate, follow, simulate, track
from .physics import (
    Body,
    ElectromagneticActuator,
    Fin,
    Fish,
    Servo,
    rectangular_fin,
    segment_fin,
    spring_coefficient,
)

__all__ = [
    "Body", "Fin", "Fish", "Servo", "ElectromagneticActuator", "Sinusoid", "Matsuoka", "PWRSquareWave",
    "rectangular_fin", "segment_fin", "spring_coefficient", "simulate", "evaluate", "track", "follow",
    "broadcast_batch", "fish_problem", "evaluate_designs", "Gene", "GeneSpace", "control", "distributed", "loops", "metrics", "plot", "robots", "search", "units",
]
