"""Input validation shared by every public constructor: no bad input becomes data.

One rule everywhere: a *concrete* value (Python number, NumPy array or scalar, concrete JAX
array, list of numbers) that is not a finite real number in its parameter's valid range is
rejected at once, with an error naming the parameter, its unit and the range:

    Body.surge_mass (kg) must be finite and in (0, inf), got -0.25

A value of the wrong kind (string, complex, bool, None, an arbitrary object, a ragged list)
raises :class:`ParameterTypeError` (a ``TypeError`` that is also a ``ValueError``, so either
``except`` catches it) naming the parameter; a complex value is never silently cast to its
real part. Out-of-range values raise :class:`ParameterError` (a ``ValueError``); an angle
that is out of range in radians but would be in range in degrees says so.

A valid value that is implausible in its unit (``Sinusoid(amplitude=30)``: 30 rad, 1719
degrees, where degrees were meant) is accepted with a ``UserWarning`` naming the
parameter, the value, the unit and the fix (:func:`warn_implausible`, thresholds given and
argued by each class: :class:`Plausible`). Only concrete values are looked at, as for the
checks: never a tracer under ``jit``, and a batch warns only if one of its members is
implausible.

Left alone, because they are not user input:

- JAX tracers (values under ``jit``/``vmap``/``grad``): a traced bad value cannot be seen
  here; :func:`within` computes the same checks as a traced boolean per batch member, so a
  simulator can flag such members infeasible;
- instances that JAX or flax *rebuild* (``tree_unflatten`` behind ``jax.tree.map``, ``jit``
  outputs, ``grad`` cotangents, ``eval_shape`` and ``ShapeDtypeStruct`` leaves, placeholder
  ``object()`` leaves), so a gradient or a tree of shapes with "bad" numbers is still a
  valid pytree: ``fishjax.struct`` rebuilds pytrees without calling the constructor (the
  same on a jit's first and its cached calls: a fin built with a NaN modulus inside a user's
  ``jit`` is flagged infeasible by the simulator on every call), and :func:`rebuilt`
  recognises the other rebuilds from the caller;
- anything built inside ``with unchecked():`` -- for deliberate out-of-model cases such as
  a vacuum (``water_density = 0``) energy-conservation check, and trees that hold no
  parameter values (the core ranks of ``loops.batch.leaf_ranks``).
"""
from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import math
import operator
import sys
import types
import warnings
from typing import NamedTuple

import jax
import numpy as np


class ParameterError(ValueError):
    """A parameter value outside its valid range (the message names it, its unit and range)."""


class ParameterTypeError(TypeError, ValueError):
    """A parameter of the wrong kind (string, complex, bool, None, object, ragged sequence)."""


def _num(x) -> str:
    return "inf" if x == math.inf else "-inf" if x == -math.inf else f"{x:g}"


class Range(NamedTuple):
    """Valid values of one parameter: ``unit`` (for the message), bounds, open or closed,
    and whether only integers are allowed. Every value must also be finite."""

    unit: str = ""
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    integer: bool = False

    def text(self) -> str:
        lo = "(" if self.low_open or self.low == -math.inf else "["
        hi = ")" if self.high_open or self.high == math.inf else "]"
        return f"{lo}{_num(self.low)}, {_num(self.high)}{hi}"

    def holds(self, x, xp=np):
        """Elementwise: finite, inside the bounds (and integral if ``integer``). Works on
        NumPy and (traced) JAX arrays alike (``xp`` = numpy or jax.numpy)."""
        ok = xp.isfinite(x)
        ok = ok & ((x > self.low) if self.low_open else (x >= self.low))
        ok = ok & ((x < self.high) if self.high_open else (x <= self.high))
        if self.integer:
            ok = ok & (x == xp.round(x))
        return ok


def positive(unit: str, high: float = math.inf) -> Range:
    """(0, high]: masses, lengths, time constants, densities."""
    return Range(unit, 0.0, high, low_open=True)


def nonnegative(unit: str, high: float = math.inf) -> Range:
    """[0, high]: coefficients and stiffnesses where 0 means "none"."""
    return Range(unit, 0.0, high)


def real(unit: str, low: float = -math.inf, high: float = math.inf) -> Range:
    """Any finite real in [low, high]."""
    return Range(unit, low, high)


# ------------------------------------------------------------------ rebuilt by JAX?

_UNCHECKED = contextvars.ContextVar("fishjax_validate_unchecked", default=False)


@contextlib.contextmanager
def unchecked():
    """Build parameter objects without validation (this thread/context only), for cases
    deliberately outside the model's valid range, e.g. a vacuum energy-conservation test.
    Nothing here makes such a value meaningful: the simulator may still flag it."""
    token = _UNCHECKED.set(True)
    try:
        yield
    finally:
        _UNCHECKED.reset(token)


# Frames that only pass the construction through: this module, dataclass-generated
# __init__ ("<string>"), dataclasses.replace, flax's replace, our classes' own
# __init__/__post_init__.
_THROUGH_MODULES = {__name__, "dataclasses", "flax.struct", "fishjax.struct"}
_THROUGH_FUNCTIONS = {"__init__", "__post_init__", "replace"}
# Callers that rebuild pytrees rather than take user input (fishjax's own builders of trees that
# hold no parameter values, such as ``loops.batch.leaf_ranks``, build them ``unchecked()``).
_REBUILDERS = ("jax", "jaxlib", "flax")


def rebuilt() -> bool:
    """True when the object under construction is being rebuilt by JAX/flax machinery
    (``tree_unflatten`` and friends) or inside :func:`unchecked`, not built by a user."""
    if _UNCHECKED.get():
        return True
    frame = sys._getframe(1)
    while frame is not None:
        module = frame.f_globals.get("__name__", "")
        if not _through(frame):
            return any(module == p or module.startswith(p + ".") for p in _REBUILDERS)
        frame = frame.f_back
    return False


def _through(frame) -> bool:
    """Whether ``frame`` is part of an object's construction (this module, generated or
    JAX-internal code, fishjax's ``__init__`` / ``__post_init__`` / ``replace``), not its caller."""
    module, code = frame.f_globals.get("__name__", ""), frame.f_code
    return (module in _THROUGH_MODULES or code.co_filename.startswith("<")
            or (code.co_name in _THROUGH_FUNCTIONS and module.startswith("fishjax.")))


# ------------------------------------------------------------------ concrete checks


def _abstract(value) -> bool:
    """A tracer or an abstract value (ShapedArray, ShapeDtypeStruct): nothing to check."""
    if isinstance(value, jax.core.Tracer):
        return True
    return (not isinstance(value, (np.ndarray, np.generic, jax.Array))
            and hasattr(value, "shape") and hasattr(value, "dtype"))


def _kind(value) -> str:
    return type(value).__name__


def _show(value, arr, bad) -> str:
    """The offending value for the message: the value itself, or its first bad entry."""
    if arr.ndim == 0:
        return repr(value) if isinstance(value, (int, float)) else repr(arr.item())
    index = tuple(int(i) for i in np.argwhere(bad)[0])
    return f"{arr[index].item()!r} at index {list(index)} of an array of shape {arr.shape}"


def as_real(label: str, value, unit: str = ""):
    """``value`` as a float NumPy array, or None when it is a tracer or abstract value.

    Raises :class:`ParameterTypeError` naming ``label`` for strings, complex values (the
    imaginary part would be dropped), bools, None, objects and ragged sequences."""
    if _abstract(value):
        return None
    name = f"{label} ({unit})" if unit else label
    if isinstance(value, (str, bytes)):
        raise ParameterTypeError(f"{name} must be a real number, got the {_kind(value)} {value!r}")
    if value is None:
        raise ParameterTypeError(f"{name} must be a real number, got None")
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists, objects NumPy cannot convert
        raise ParameterTypeError(f"{name} must be a real number or an array of them, got "
                                 f"{_kind(value)} {value!r:.80}") from exc
    if arr.dtype.kind == "c":
        raise ParameterTypeError(f"{name} must be real, got {value!r:.80} ({_kind(value)} of complex dtype: "
                                 "its imaginary part would be dropped)")
    if arr.dtype.kind == "b":
        raise ParameterTypeError(f"{name} must be a real number, got the bool {value!r:.80}")
    if arr.dtype.kind not in "iuf" and not jax.numpy.issubdtype(arr.dtype, jax.numpy.floating):
        raise ParameterTypeError(f"{name} must be a real number or an array of them, got "
                                 f"{_kind(value)} {value!r:.80} (dtype {arr.dtype})")
    # floats keep their precision, so a float32 bound such as float32(pi/2) is compared in float32
    return arr if arr.dtype.kind == "f" else arr.astype(float if arr.dtype.kind in "iu" else np.float32)


def check(label: str, value, rng: Range, *, scalar: bool = False):
    """Validate one concrete parameter; returns it as a float NumPy array (None for a
    tracer or abstract value, which is left to :func:`within`).

    ``label`` names the parameter (``"Body.surge_mass"``); ``rng`` gives unit and range;
    ``scalar`` also requires a single value."""
    arr = as_real(label, value, rng.unit)
    if arr is None:
        return None
    name = f"{label} ({rng.unit})" if rng.unit else label
    if scalar and arr.size != 1:
        raise ParameterError(f"{name} must be a single number, got an array of shape {arr.shape}")
    bad = ~rng.holds(arr)
    if np.any(bad):
        kind = "an integer" if rng.integer else "finite"
        hint = ""
        if rng.unit == "rad" and np.all(rng.holds(arr * (math.pi / 180.0))):
            shown = f"{float(arr.reshape(-1)[0]):g}" if arr.size == 1 else "..."
            hint = f" (in degrees? pass fishjax.units.deg({shown}))"
        raise ParameterError(f"{name} must be {kind} and in {rng.text()}, got {_show(value, arr, bad)}{hint}")
    return arr


def count(label: str, value, low: int = 1, high: int = sys.maxsize) -> int:
    """An integer count (segments, generations...) in [low, high]; bools, floats and
    arrays of more than one value are rejected with ``label`` and the range."""
    try:
        if isinstance(value, (bool, np.bool_)) or _abstract(value):
            raise TypeError
        n = operator.index(value)
    except TypeError as exc:
        raise ParameterTypeError(f"{label} must be an integer in [{low}, {high}], got "
                                 f"{_kind(value)} {value!r:.80}") from exc
    if not low <= n <= high:
        raise ParameterError(f"{label} must be an integer in [{low}, {high}], got {n}")
    return n


def check_fields(obj, limits: dict, plausible: dict | None = None) -> None:
    """``__post_init__`` helper: check every field of ``obj`` named in ``limits``
    ({field: Range}), then warn about the implausible ones of ``plausible``
    ({field: Plausible}, :func:`warn_implausible`); skipped when JAX rebuilds the object
    (see :func:`rebuilt`)."""
    if rebuilt():
        return
    owner = type(obj).__name__
    plausible = plausible or {}
    for name, rng in limits.items():
        value = getattr(obj, name)
        if check(f"{owner}.{name}", value, rng) is not None and name in plausible:
            warn_implausible(f"{owner}.{name}", value, rng.unit, plausible[name])


# ------------------------------------------------------------------ plausibility warnings


class Plausible(NamedTuple):
    """Where a valid value stops being plausible in its unit: ``|value| > limit`` most
    likely means the value was given in ``meant`` (another unit); ``fix`` is the call that
    converts it, formatted with ``value``. The class that uses it argues its ``limit``."""

    limit: float
    meant: str
    fix: str


def degrees_meant(limit: float) -> Plausible:
    """An angle (rad) past ``limit`` rad: most likely degrees (``fishjax.units.deg``)."""
    return Plausible(limit, "degrees", "fishjax.units.deg({value:g})")


def angular_frequency_meant(limit: float) -> Plausible:
    """A frequency (Hz) past ``limit`` Hz: most likely an angular frequency (rad/s)."""
    return Plausible(limit, "rad/s (an angular frequency)", "{value:g} / (2 * math.pi)")


def _caller_level() -> int:
    """``stacklevel`` of the first frame outside the construction (the user's call):
    past this module, dataclass-generated ``__init__``, ``dataclasses.replace`` and
    fishjax's ``__init__`` / ``__post_init__`` / ``replace``."""
    level = 1
    frame: types.FrameType | None = sys._getframe(1)
    while frame is not None:
        if not _through(frame):
            return level
        level, frame = level + 1, frame.f_back
    return level


def warn_implausible(label: str, value, unit: str, plausible: Plausible) -> bool:
    """Warn (``UserWarning``) when a concrete ``value`` (or any member of a batch) has
    ``|value| > plausible.limit``: the message names the parameter ``label``, the value,
    its ``unit`` and the fix. Never raises for a real value, never looks at a tracer or
    abstract value (``jit``, ``vmap``), changes nothing; True when it warned."""
    arr = as_real(label, value, unit)
    if arr is None or arr.size == 0:
        return False
    # a relative margin: a float32 gene at the limit itself (float32(4 pi) > 4 pi) is plausible
    high = np.abs(arr) > plausible.limit * (1.0 + 1e-6)
    if not np.any(high):
        return False
    x = float(arr.item() if arr.ndim == 0 else arr[tuple(np.argwhere(high)[0])])
    name = f"{label} ({unit})" if unit else label
    fix = plausible.fix.format(value=x)
    warnings.warn(f"{name} = {_show(value, arr, high)} is implausible in {unit or 'its unit'} (|value| > "
                  f"{plausible.limit:g}); if it is in {plausible.meant}, pass {fix} instead (accepted as "
                  "it is: the value is valid)", UserWarning, stacklevel=_caller_level())
    return True


# ------------------------------------------------------------------ traced checks


def array_module(*trees):
    """NumPy when every leaf of ``trees`` is concrete, else ``jax.numpy``: host-side
    arithmetic on concrete values then compiles nothing (each eager JAX op compiles once per
    shape), while traced values stay traceable."""
    import jax.numpy as jnp

    return jnp if any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(trees)) else np


def within(tree, *, batch_last: bool = True):
    """Traced feasibility of the parameters: a boolean array over the batch, False for a
    member with any parameter outside its ``Range`` (NaN and inf included).

    ``tree``: a parameter object with a ``_limits`` table (``Body``, ``Fin``, ``Servo``,
    ``ElectromagneticActuator``, the signals), a ``Fish``, or a tuple/list of them.
    Leaves may be tracers (a JAX array back), or all concrete (a NumPy array back, the same
    values). ``batch_last``: leaves laid out components first, batch last
    (the simulator's layout: a Fin segment array is (N, *batch)); else batch first
    ((*batch, N), the layout ``fishjax.evaluate`` takes). Fields declared with
    ``metadata={"rank": k}`` have k core axes; the others are scalars per member."""
    checked = []  # (value, Range, rank)

    def visit(node):
        if isinstance(node, (tuple, list)):
            for n in node:
                visit(n)
            return
        if not dataclasses.is_dataclass(node):
            return
        limits = getattr(type(node), "_limits", {})
        for f in dataclasses.fields(node):
            value = getattr(node, f.name)
            if dataclasses.is_dataclass(value):
                visit(value)
            elif f.name in limits:
                checked.append((value, limits[f.name], f.metadata.get("rank", 0)))

    visit(tree)
    xp = array_module([v for v, _, _ in checked])
    out = xp.asarray(True)
    for value, rng, rank in checked:
        x = xp.asarray(value)
        ok = rng.holds(x, xp)
        if rank:
            ok = xp.all(ok, axis=tuple(range(rank)) if batch_last else tuple(range(x.ndim - rank, x.ndim)))
        out = out & ok
    return out
