"""Building fins from dimensions and material: eq. 3.3, the beam discretisation, damping.

Stiffness. Eq. 3.3 gives the fin's spring coefficient ``s = E d h^3 / (12 L)`` (N m/rad)
from Young's modulus E (Pa), height d, thickness h and length L (m). A chain of N rigid
segments has N-1 passive joints; giving each ``K = (N-1) s`` makes the chain's rotational
compliance under a tip moment equal the beam's, ``L / (E I)``, for every N, so 3, 5 and 10
segments describe the same fin (``s`` itself is the chapter-3 gene).

Bending thickness. The dissertation's own (E, s) pairs (1.9 GPa -> 1.35e-3 N m for the
8 x 2.5 cm fin, section 3.2.3; 7.55 GPa, 14 x 1.43 cm -> 1.73e-3 N m) satisfy eq. 3.3 only
with h = 0.30 mm, not the fin's 1 mm (a factor 37 in stiffness). We keep the real 1 mm for
the fin's mass and use ``bending_thickness = 0.30 mm`` in eq. 3.3, so moduli mean what they
mean in the dissertation. See docs/model.md.

Damping. Each passive joint gets ``c = 2 zeta sqrt(K I)``, with I the inertia (fin material
plus Lighthill added mass) of the segment just beyond the joint about it: a fixed damping
ratio (default 0.2) of the joint's local mode, so stiff and soft fins ring down alike and
no mode is damped harder than it rings (basing I on the whole fin beyond the joint
overdamped the short-segment modes: eigenvalues of -1.4e4 /s at N = 8, an explicit
integrator's worst case); ``damping`` overrides it (N m s/rad).
"""
from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import readings, validate
from ..validate import nonnegative, positive
from .model import MAX_SEGMENTS, Fin

BENDING_THICKNESS = 0.30e-3  # m, fitted to the dissertation's (E, s) pairs; see above
FIN_DENSITY = 1170.0  # kg/m^3, 3D-printed photopolymer / ABS (VeroWhite data sheet 1.17-1.18)
DAMPING_RATIO = 0.2  # - (ours)
WATER_DENSITY = 1000.0  # kg/m^3


def spring_coefficient(modulus: jax.typing.ArrayLike, length: jax.typing.ArrayLike, depth: jax.typing.ArrayLike,
                       bending_thickness: jax.typing.ArrayLike = BENDING_THICKNESS) -> Any:
    """Eq. 3.3: s = E d h^3 / (12 L), N m/rad (E in Pa >= 0, lengths in m > 0)."""
    _check("modulus", modulus, nonnegative("Pa"))
    _check("length", length, positive("m"))
    _check("depth", depth, positive("m"))
    _check("bending_thickness", bending_thickness, positive("m"))
    return modulus * depth * bending_thickness**3 / (12.0 * length)


def _check(name, value, rng):
    """Reject concrete bad input with the parameter name, unit and valid range (a traced
    value is left to ``validate.within``); returns the value as a NumPy array or None."""
    return validate.check(name, value, rng)


def _segments(name, n):
    if not 1 <= n <= MAX_SEGMENTS:
        raise validate.ParameterError(f"{name} must give N = 1..{MAX_SEGMENTS} segments, got {n}")


def segment_fin(
    segment_length: jax.typing.ArrayLike,
    segment_depth: jax.typing.ArrayLike,
    joint_stiffness: jax.typing.ArrayLike,
    *,
    thickness: jax.typing.ArrayLike = 1e-3,
    density: jax.typing.ArrayLike = FIN_DENSITY,
    damping: jax.typing.ArrayLike | None = None,
    damping_ratio: jax.typing.ArrayLike = DAMPING_RATIO,
    min_aspect: float = 3.0,
    water_density: jax.typing.ArrayLike = WATER_DENSITY,
) -> Fin:
    """A fin from per-segment lengths and depths (m) and per-joint stiffness (N m/rad).

    The general (irregular, section 3.4) constructor; ``rectangular_fin`` builds on it.
    Concrete inputs are validated here; traced inputs are left to the feasible flag.
    ``min_aspect``: the model holds for length >= 3 x height (Lighthill's slender-body
    theory, section 3.4); pass 0 to skip the check.
    Segment counts N = 1..MAX_SEGMENTS (15).
    """
    length_np = _check("segment_length", segment_length, positive("m"))
    depth_np = _check("segment_depth", segment_depth, positive("m"))
    _check("joint_stiffness", joint_stiffness, nonnegative("N m/rad"))
    _check("thickness", thickness, positive("m"))
    _check("density", density, nonnegative("kg/m^3"))
    _check("damping_ratio", damping_ratio, nonnegative("-"))
    _check("min_aspect", min_aspect, nonnegative("-"))
    _check("water_density", water_density, nonnegative("kg/m^3"))
    seg_l, seg_d = jnp.asarray(segment_length), jnp.asarray(segment_depth)
    if seg_l.ndim < 1 or seg_l.shape[-1] < 1:
        raise validate.ParameterError(f"segment_length must have N = 1..{MAX_SEGMENTS} entries (one per "
                                      f"segment), got shape {seg_l.shape}")
    n = seg_l.shape[-1]
    _segments("segment_length (one entry per segment)", n)
    K = jnp.asarray(joint_stiffness)
    if seg_d.shape[-1:] != (n,):
        raise ValueError(f"segment_depth must have {n} entries (one per segment), got shape {seg_d.shape}")
    if K.shape[-1:] != (n - 1,) and not (n == 1 and K.size == 0):
        raise ValueError(f"joint_stiffness must have {n - 1} entries (one per joint), got shape {K.shape}")
    if min_aspect and length_np is not None and depth_np is not None:
        total = np.sum(length_np, axis=-1)
        height = np.max(depth_np, axis=-1)
        if np.any(total < min_aspect * height):
            raise ValueError(
                f"fin length {np.round(total, 5)} m must be >= {min_aspect:g} x height "
                f"{np.round(height, 5)} m "
                "(elongated-body model, section 3.4); pass min_aspect=0 to allow it"
            )
    # inertia about joint k of the segment just beyond it (uniform rod about its end)
    line_mass = 0.25 * jnp.pi * water_density * seg_d**2 + density * seg_d * thickness
    inertia = (line_mass * seg_l**3 / 3.0)[..., 1:]
    if damping is None:
        c = 2.0 * damping_ratio * jnp.sqrt(K * inertia)
    else:
        _check("damping", damping, nonnegative("N m s/rad"))
        c = jnp.broadcast_to(jnp.asarray(damping, K.dtype), K.shape)
    dtype = jnp.result_type(seg_l, float)
    return Fin(
        segment_length=seg_l.astype(dtype),
        segment_depth=jnp.broadcast_to(seg_d, seg_l.shape).astype(dtype),
        thickness=jnp.asarray(thickness, dtype),
        density=jnp.asarray(density, dtype),
        joint_stiffness=K.astype(dtype),
        joint_damping=c.astype(dtype),
        energy_consistent=jnp.asarray(readings.get("energy_consistent"), dtype),
    )


def joint_share(n_segments: int) -> int:
    """Each of a uniform fin's N - 1 joints gets this many times eq. 3.3's s: N - 1 (the joints
    in series have the fin's compliance; primary), or 1 under the ``joints_in_series = 0``
    reading (docs/model.md). 3.10's irregular fins define each joint from its span and keep
    the series form."""
    return n_segments - 1 if readings.get("joints_in_series") else 1


def rectangular_fin(
    length: jax.typing.ArrayLike,
    depth: jax.typing.ArrayLike,
    n_segments: int = 5,
    *,
    modulus: jax.typing.ArrayLike | None = None,
    stiffness: jax.typing.ArrayLike | None = None,
    bending_thickness: jax.typing.ArrayLike = BENDING_THICKNESS,
    **kwargs: Any,
) -> Fin:
    """Uniform fin of ``length`` x ``depth`` m in ``n_segments`` equal segments.

    Flexibility from Young's ``modulus`` (Pa, via eq. 3.3; >= 0, 0 a free hinge; the default
    step of ``fishjax.evaluate`` follows stiff fins, tested on the prototype fin up to
    1e12 Pa, about diamond's) or directly from the spring coefficient ``stiffness`` s
    (N m/rad, the chapter-3 gene); joints get (N-1) s each (the ``joints_in_series`` reading; 0:
    s each, docs/sensitivity.md). Other keywords go to ``segment_fin``.
    ``n_segments``: an integer 1..MAX_SEGMENTS (15).
    """
    n_segments = validate.count("n_segments", n_segments, 1, MAX_SEGMENTS)
    if (modulus is None) == (stiffness is None):
        raise ValueError("give exactly one of modulus (Pa) or stiffness (N m/rad)")
    _check("length", length, positive("m"))
    _check("depth", depth, positive("m"))
    if modulus is not None:
        _check("modulus", modulus, nonnegative("Pa"))
        _check("bending_thickness", bending_thickness, positive("m"))
        stiffness = spring_coefficient(modulus, length, depth, bending_thickness)
    else:
        _check("stiffness", stiffness, nonnegative("N m/rad"))
    length, depth, stiffness = (jnp.asarray(a, float) for a in (length, depth, stiffness))
    ones = jnp.ones(n_segments)
    seg_l = (length / n_segments)[..., None] * ones
    seg_d = depth[..., None] * ones
    K = (joint_share(n_segments) * stiffness)[..., None] * jnp.ones(n_segments - 1)
    return segment_fin(seg_l, seg_d, K, **kwargs)


# --------------------------------------------------------------------- irregular fins (3.4)


def joint_rates(fin, water_density=WATER_DENSITY):
    """Local natural frequency sqrt(K / I) (rad/s) of each passive joint, shape (..., N-1):
    I is the inertia (fin material + Lighthill added mass) of the segment beyond the joint
    about it, as for the damping. The fastest of them bounds a stable explicit step
    (``physics.integrator.stable_dt``). A concrete fin gives a NumPy array, a traced one a
    JAX array."""
    xp = validate.array_module(fin)
    seg_l, seg_d = xp.asarray(fin.segment_length), xp.asarray(fin.segment_depth)
    per_member = lambda x: xp.asarray(x)[..., None]  # a scalar per member (batch-first: (..., 1))
    line_mass = 0.25 * np.pi * water_density * seg_d**2 + per_member(fin.density) * seg_d * per_member(fin.thickness)
    # x x x and x (1/3): what XLA computes for x**3 and x / 3, so NumPy gives the same bits
    inertia = (line_mass * (seg_l * seg_l * seg_l) * (1.0 / 3.0))[..., 1:]
    return xp.sqrt(xp.asarray(fin.joint_stiffness) / inertia)


def joint_spans(segment_length):
    """Share of the fin length, m, whose bending compliance joint k carries: (..., N-1).

    ``span_k = L (l_k + l_{k+1}) / sum_j (l_j + l_{j+1})`` with L the total length: each
    joint stands for the beam around it (in proportion to the two segments it joins) and
    the spans add up to L, so a uniform chain keeps the beam's tip compliance L / (E I).
    Equal segments give L / (N-1) for every joint, the spacing ``rectangular_fin`` uses.
    """
    seg_l = jnp.asarray(segment_length)
    pair = seg_l[..., :-1] + seg_l[..., 1:]
    return jnp.sum(seg_l, axis=-1, keepdims=True) * pair / jnp.sum(pair, axis=-1, keepdims=True)


def aspect_margin(segment_length, segment_depth, min_aspect=3.0):
    """Elongation margin ``sum(l) - min_aspect * max(d)``, m (>= 0: the slender-body model holds).

    Section 3.4 / eq. 4.1: the fin must be at least ``min_aspect`` (3) times longer than
    its height; an irregular fin's height is its deepest segment.
    """
    seg_l, seg_d = jnp.asarray(segment_length), jnp.asarray(segment_depth)
    return jnp.sum(seg_l, axis=-1) - min_aspect * jnp.max(seg_d, axis=-1)


def _per(name, value, count, unit):
    """``value`` as an array with a trailing axis of ``count`` (a 0-d value is shared)."""
    arr = jnp.asarray(value, float)
    if arr.ndim == 0:
        return jnp.broadcast_to(arr, (count,))
    if arr.shape[-1] != count:
        raise ValueError(f"{name} ({unit}) needs a trailing axis of {count} entries (or one shared "
                         f"scalar), got shape {arr.shape}")
    return arr


def irregular_fin(
    segment_lengths,
    segment_depths,
    *,
    moduli=None,
    stiffnesses=None,
    bending_thickness=BENDING_THICKNESS,
    **kwargs,
):
    """Fin of section 3.4 (Fig. 3.15): own length and depth per segment, own flexibility per joint.

    ``segment_lengths`` (..., N) m, ``segment_depths`` (..., N) m or one shared scalar.
    Flexibility per passive joint (..., N-1) (or one shared scalar), exactly one of:
    ``moduli`` E_k, Pa (the dissertation's E1..E4), giving ``K_k = E_k d_k h^3 / (12 span_k)``
    with d_k the mean depth of the two segments the joint joins and ``span_k`` from
    :func:`joint_spans`; or ``stiffnesses`` s_k, N m/rad, eq. 3.3's whole-fin coefficient
    as ``rectangular_fin(stiffness=)`` reads it, giving ``K_k = s_k L / span_k``. Equal
    segments with one E (or s) reproduce ``rectangular_fin`` exactly. Leading axes are
    batch axes (broadcast together). Other keywords (``min_aspect``, ``damping_ratio``,
    ``thickness``...) go to :func:`segment_fin`.
    """
    if (moduli is None) == (stiffnesses is None):
        raise ValueError("give exactly one of moduli (Pa, one per joint) or stiffnesses (N m/rad, one per joint)")
    _check("segment_lengths", segment_lengths, positive("m"))
    _check("segment_depths", segment_depths, positive("m"))
    _check("bending_thickness", bending_thickness, positive("m"))
    seg_l = jnp.asarray(segment_lengths, float)
    if seg_l.ndim < 1 or seg_l.shape[-1] < 2:
        raise ValueError(f"segment_lengths (m) needs a trailing axis of >= 2 segments, got shape {seg_l.shape}")
    n = seg_l.shape[-1]
    _segments("segment_lengths (one entry per segment)", n)
    seg_d = _per("segment_depths", segment_depths, n, "m")
    if moduli is not None:
        _check("moduli", moduli, nonnegative("Pa"))
        flex = _per("moduli", moduli, n - 1, "Pa")
    else:
        _check("stiffnesses", stiffnesses, nonnegative("N m/rad"))
        flex = _per("stiffnesses", stiffnesses, n - 1, "N m/rad")
    batch = jnp.broadcast_shapes(seg_l.shape[:-1], seg_d.shape[:-1], flex.shape[:-1])
    seg_l, seg_d = jnp.broadcast_to(seg_l, batch + (n,)), jnp.broadcast_to(seg_d, batch + (n,))
    flex = jnp.broadcast_to(flex, batch + (n - 1,))
    span = joint_spans(seg_l)
    if moduli is not None:
        joint_depth = 0.5 * (seg_d[..., :-1] + seg_d[..., 1:])
        K = flex * joint_depth * bending_thickness**3 / (12.0 * span)
    else:
        K = flex * jnp.sum(seg_l, axis=-1, keepdims=True) / span
    return segment_fin(seg_l, seg_d, K, **kwargs)
