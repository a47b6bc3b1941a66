"""Lower a jaxpr to straight-line scalar C: one C variable per array element.

The simulator's step is a graph of elementwise operations on small, statically shaped
arrays (a state of 3 + N numbers, a 2 x 2 force-velocity sum, an 8 x 8 MFAC weight
matrix). ``Lowering`` interprets the jaxpr of such a function (JAX's "writing a custom
jaxpr interpreter" pattern) with every array replaced by a NumPy object array of C
expressions, one per element: structural primitives (slice, squeeze, reshape,
broadcast_in_dim, concatenate, transpose...) only rearrange names and emit nothing,
elementwise primitives emit one C statement per element, reductions and dot_general emit
sums, and nested jaxprs (jit, custom_jvp/vjp calls, cond, fixed-length scan) are inlined
or unrolled. The result is SSA C code that the C compiler vectorises across fish (one fish
per SIMD lane, ``fishjax.engine.build``).

Semantics follow XLA: NaN-propagating max/min, C truncation for float -> int conversion,
``rem`` as C ``fmod`` / ``%`` (sign of the dividend), ``select_n`` by index. A primitive
with no rule raises ``NotImplementedError`` naming it (the caller then falls back to JAX).
"""
from __future__ import annotations

import itertools
import math

import numpy as np
from jax.extend import core as jcore

_TAGS = {
    np.dtype("float32"): "f",
    np.dtype("float64"): "f",
    np.dtype("int32"): "i",
    np.dtype("int64"): "l",
    np.dtype("uint32"): "i",  # counters and indices (< 2^31): int32 arithmetic is exact
    np.dtype("bool"): "b",
}
VTYPES = {"f": "vf", "i": "vi", "l": "vl", "b": "vm"}  # C vector types (build._PRELUDE)


def tag(dtype) -> str:
    """Vector kind of a dtype: f (the loop's real type), i (int32), l (int64), b (mask)."""
    try:
        return _TAGS[np.dtype(dtype)]
    except KeyError:
        raise NotImplementedError(f"dtype {dtype} has no C lowering") from None


def ctype(dtype) -> str:
    return VTYPES[tag(dtype)]


def literal(value, dtype) -> str:
    """An exact C scalar literal of ``value`` in ``dtype`` (hex floats keep every bit)."""
    dtype = np.dtype(dtype)
    if dtype == np.bool_:
        return "-1" if bool(value) else "0"  # mask lanes are all ones or zeros
    if dtype.kind in "iu":
        return str(int(value)) + ("LL" if dtype.itemsize == 8 else "")
    v = float(np.asarray(value, dtype))
    suffix = "f" if dtype == np.float32 else ""
    if math.isnan(v):
        return "(real)NAN"
    if math.isinf(v):
        return f"{'-' if v < 0 else ''}(real)INFINITY"
    return f"{v.hex()}{suffix}" if v >= 0 else f"(-{(-v).hex()}{suffix})"


class Lowering:
    """Collects SSA statements ``const V name = expr;`` (V a vector type: one lane per
    member) with common-subexpression reuse; constants are named statements too and
    their values kept in ``constants`` (for static indices)."""

    def __init__(self, prefix="v"):
        self.statements = []  # (name, ctype, expr)
        self.constants = {}  # name -> Python value
        self._cse = {}
        self._prefix = prefix

    def emit(self, dtype, expr: str) -> str:
        key = (ctype(dtype), expr)
        if key in self._cse:
            return self._cse[key]
        name = f"{self._prefix}{len(self.statements)}"
        self.statements.append((name, key[0], expr))
        self._cse[key] = name
        return name

    def const(self, value, dtype) -> str:
        """A vector of ``value`` in every lane."""
        name = self.emit(dtype, f"({ctype(dtype)}){{}} + {literal(value, dtype)}")
        self.constants[name] = value.item() if isinstance(value, np.generic) else value
        return name

    def const_array(self, values, dtype):
        values = np.asarray(values)
        out = np.empty(values.shape, dtype=object)
        for idx in np.ndindex(values.shape):
            out[idx] = self.const(values[idx], dtype)
        return out

    # ------------------------------------------------------------------ interpreter
    def run(self, closed_jaxpr, args):
        """Evaluate ``closed_jaxpr`` on ``args`` (object arrays of C names)."""
        jaxpr = closed_jaxpr.jaxpr if hasattr(closed_jaxpr, "jaxpr") else closed_jaxpr
        consts = getattr(closed_jaxpr, "consts", ())
        env = {}

        def read(v):
            if isinstance(v, jcore.Literal):
                return self.const_array(np.asarray(v.val, v.aval.dtype).reshape(v.aval.shape), v.aval.dtype)
            return env[v]

        for v, c in zip(jaxpr.constvars, consts):
            env[v] = self.const_array(np.asarray(c), v.aval.dtype)
        for v, a in zip(jaxpr.invars, args):
            env[v] = np.asarray(a, dtype=object).reshape(v.aval.shape)
        for eqn in jaxpr.eqns:
            rule = _RULES.get(eqn.primitive.name)
            if rule is None:
                raise NotImplementedError(f"no C lowering for primitive {eqn.primitive.name!r}")
            outs = rule(self, eqn, *[read(v) for v in eqn.invars])
            if not eqn.primitive.multiple_results:
                outs = [outs]
            for v, o in zip(eqn.outvars, outs):
                env[v] = np.asarray(o, dtype=object).reshape(v.aval.shape)
        return [read(v) for v in jaxpr.outvars]

    def elementwise(self, dtype, fmt, *arrays):
        """Apply a C format string elementwise over broadcast object arrays."""
        arrays = np.broadcast_arrays(*[np.asarray(a, dtype=object) for a in arrays])
        out = np.empty(arrays[0].shape, dtype=object)
        for idx in np.ndindex(out.shape):
            out[idx] = self.emit(dtype, fmt.format(*[a[idx] for a in arrays]))
        return out


# ------------------------------------------------------------------------ rules
_RULES = {}


def _rule(*names):
    def register(fn):
        for n in names:
            _RULES[n] = fn
        return fn

    return register


def _out_dtype(eqn, i=0):
    return eqn.outvars[i].aval.dtype


def _in_dtype(eqn, i=0):
    return eqn.invars[i].aval.dtype


def _arith(op):
    return lambda L, eqn, a, b: L.elementwise(_out_dtype(eqn), "{} " + op + " {}", a, b)


def _compare(op):
    def rule(L, eqn, a, b):
        return L.elementwise(np.bool_, f"fj_cmp_{tag(_in_dtype(eqn))}({{}} {op} {{}})", a, b)

    return rule


for _name, _op in {"add": "+", "sub": "-", "mul": "*", "div": "/", "and": "&", "or": "|", "xor": "^"}.items():
    _RULES[_name] = _arith(_op)
for _name, _op in {"lt": "<", "le": "<=", "gt": ">", "ge": ">=", "eq": "==", "ne": "!="}.items():
    _RULES[_name] = _compare(_op)
    _RULES[_name + "_to"] = _compare(_op)  # total order: differs only for NaN (flagged anyway)


@_rule("shift_left", "shift_right_arithmetic", "shift_right_logical")
def _shift(L, eqn, a, b):
    op = "<<" if eqn.primitive.name == "shift_left" else ">>"
    return L.elementwise(_out_dtype(eqn), "{} " + op + " {}", a, b)


@_rule("not")
def _not(L, eqn, a):
    return L.elementwise(_out_dtype(eqn), "~{}", a)


@_rule("neg")
def _neg(L, eqn, a):
    return L.elementwise(_out_dtype(eqn), "-{}", a)


@_rule("max", "min")
def _maxmin(L, eqn, a, b):
    d = _out_dtype(eqn)  # fj_max_f / fj_min_f propagate NaN from either operand, as XLA does
    return L.elementwise(d, f"fj_{eqn.primitive.name}_{tag(d)}({{}}, {{}})", a, b)


@_rule("clamp")
def _clamp(L, eqn, lo, x, hi):
    d = _out_dtype(eqn)
    return L.elementwise(d, f"fj_min_{tag(d)}(fj_max_{tag(d)}({{1}}, {{0}}), {{2}})", lo, x, hi)


_UNARY_MATH = ("sin", "cos", "tan", "sqrt", "exp", "log", "log1p", "expm1", "tanh", "floor", "ceil",
               "asin", "acos", "atan", "sinh", "cosh", "erf", "cbrt")
MATH_FUNCTIONS = _UNARY_MATH + ("fabs", "round", "rint", "pow", "atan2", "fmod")  # build._PRELUDE


@_rule(*_UNARY_MATH)
def _unary_math(L, eqn, a):
    return L.elementwise(_out_dtype(eqn), f"fj_{eqn.primitive.name}({{}})", a)


@_rule("abs")
def _abs(L, eqn, a):
    d = _out_dtype(eqn)
    if tag(d) == "f":
        return L.elementwise(d, "fj_fabs({})", a)
    zero = L.const(0, d)
    return L.elementwise(d, f"fj_sel_{tag(d)}(fj_cmp_{tag(d)}({{0}} < {zero}), -{{0}}, {{0}})", a)


@_rule("sign")
def _sign(L, eqn, a):
    d = _out_dtype(eqn)
    t, one, zero = tag(d), L.const(1, d), L.const(0, d)
    return L.elementwise(d, f"fj_sel_{t}(fj_cmp_{t}({{0}} > {zero}), {one}, "
                            f"fj_sel_{t}(fj_cmp_{t}({{0}} < {zero}), -{one}, {{0}}))", a)


@_rule("rsqrt")
def _rsqrt(L, eqn, a):
    d = _out_dtype(eqn)
    return L.elementwise(d, f"{L.const(1, d)} / fj_sqrt({{}})", a)


@_rule("logistic")
def _logistic(L, eqn, a):
    d = _out_dtype(eqn)
    one = L.const(1, d)
    return L.elementwise(d, f"{one} / ({one} + fj_exp(-{{}}))", a)


@_rule("square")
def _square(L, eqn, a):
    return L.elementwise(_out_dtype(eqn), "{0} * {0}", a)


@_rule("integer_pow")
def _integer_pow(L, eqn, a):
    d, y = _out_dtype(eqn), eqn.params["y"]
    if y == 0:
        return np.broadcast_to(L.const(1, d), a.shape)
    out, base, n = None, a, abs(y)  # square-and-multiply, as XLA expands it
    while n:
        if n & 1:
            out = base if out is None else L.elementwise(d, "{} * {}", out, base)
        n >>= 1
        if n:
            base = L.elementwise(d, "{0} * {0}", base)
    return out if y > 0 else L.elementwise(d, f"{L.const(1, d)} / {{}}", out)


@_rule("pow", "atan2")
def _binary_math(L, eqn, a, b):
    return L.elementwise(_out_dtype(eqn), f"fj_{eqn.primitive.name}({{}}, {{}})", a, b)


@_rule("rem")
def _rem(L, eqn, a, b):
    d = _out_dtype(eqn)
    return L.elementwise(d, "fj_fmod({}, {})" if tag(d) == "f" else "{} % {}", a, b)


@_rule("round")
def _round(L, eqn, a):
    method = int(eqn.params.get("rounding_method", 0))  # 0: away from zero, 1: to nearest even
    return L.elementwise(_out_dtype(eqn), ("fj_round" if method == 0 else "fj_rint") + "({})", a)


@_rule("is_finite")
def _is_finite(L, eqn, a):
    inf = L.const(np.inf, _in_dtype(eqn))
    return L.elementwise(np.bool_, f"({{0}} == {{0}}) & (fj_fabs({{0}}) != {inf})", a)


@_rule("select_n")
def _select_n(L, eqn, pred, *cases):
    d = _out_dtype(eqn)
    if len(cases) == 1:
        return np.broadcast_to(cases[0], eqn.outvars[0].aval.shape)
    if np.dtype(_in_dtype(eqn)) == np.bool_:
        return L.elementwise(d, f"fj_sel_{tag(d)}({{0}}, {{2}}, {{1}})", pred, *cases)
    return _select_index(L, d, pred, cases, _in_dtype(eqn))


def _select_index(L, d, index, cases, index_dtype):
    out = cases[-1]
    for j in reversed(range(len(cases) - 1)):
        c = L.const(j, index_dtype)
        out = L.elementwise(d, f"fj_sel_{tag(d)}(fj_cmp_{tag(index_dtype)}({{0}} == {c}), {{1}}, {{2}})",
                            index, cases[j], out)
    return out


@_rule("convert_element_type")
def _convert(L, eqn, a):
    src, dst = tag(_in_dtype(eqn)), tag(_out_dtype(eqn))
    if np.dtype(_in_dtype(eqn)).kind == "f" and np.dtype(_out_dtype(eqn)).kind == "f" and \
            np.dtype(_in_dtype(eqn)) != np.dtype(_out_dtype(eqn)):
        raise NotImplementedError("float32 <-> float64 conversion inside one loop has no C lowering")
    if src == dst:
        return a
    if dst == "b":
        zero = L.const(0, _in_dtype(eqn))
        return L.elementwise(np.bool_, f"fj_cmp_{src}({{}} != {zero})", a)
    if src == "b":  # mask lanes are -1 / 0
        return L.elementwise(_out_dtype(eqn), f"__builtin_convertvector(-{{}}, {VTYPES[dst]})", a)
    return L.elementwise(_out_dtype(eqn), f"__builtin_convertvector({{}}, {VTYPES[dst]})", a)


@_rule("optimization_barrier", "copy", "copy_p")
def _identity(L, eqn, *args):
    return list(args) if eqn.primitive.multiple_results else args[0]


@_rule("reduce_precision", "stop_gradient")
def _first(L, eqn, a, *rest):
    return a


# ------------------------------------------------------------------ structural
@_rule("broadcast_in_dim")
def _broadcast_in_dim(L, eqn, a):
    shape, dims = eqn.params["shape"], eqn.params["broadcast_dimensions"]
    expanded = [1] * len(shape)
    for i, d in enumerate(dims):
        expanded[d] = a.shape[i]
    return np.broadcast_to(a.reshape(expanded), shape)


@_rule("reshape")
def _reshape(L, eqn, a, *dyn):
    return a.reshape(eqn.params["new_sizes"])


@_rule("squeeze")
def _squeeze(L, eqn, a):
    return a.reshape(eqn.outvars[0].aval.shape)


@_rule("expand_dims")
def _expand_dims(L, eqn, a):
    return a.reshape(eqn.outvars[0].aval.shape)


@_rule("slice")
def _slice(L, eqn, a):
    start, limit = eqn.params["start_indices"], eqn.params["limit_indices"]
    strides = eqn.params["strides"] or (1,) * a.ndim
    return a[tuple(slice(s, e, st) for s, e, st in zip(start, limit, strides))]


@_rule("concatenate")
def _concatenate(L, eqn, *arrays):
    return np.concatenate(arrays, axis=eqn.params["dimension"])


@_rule("stack")
def _stack(L, eqn, *arrays):
    return np.stack(arrays, axis=eqn.params["axis"])


@_rule("transpose")
def _transpose(L, eqn, a):
    return np.transpose(a, eqn.params["permutation"])


@_rule("rev")
def _rev(L, eqn, a):
    return np.flip(a, axis=eqn.params["dimensions"])


@_rule("iota")
def _iota(L, eqn):
    p = eqn.params
    shape, dim, d = p["shape"], p["dimension"], p["dtype"]
    return L.const_array(np.indices(shape)[dim], d)


def _index(L, arr, low, high):
    """A start index clamped to [low, high] as XLA does: an int, or a C name if traced."""
    name = np.asarray(arr).reshape(-1)[0]
    if name in L.constants:
        return int(np.clip(int(L.constants[name]), low, high))
    return name


def _take(L, eqn, a, starts, sizes):
    """``a[starts : starts + sizes]`` for constant or traced starts: a traced start selects
    among every valid position (arrays here are small)."""
    idx_dtype = eqn.invars[1].aval.dtype if len(eqn.invars) > 1 else np.int32
    st = [_index(L, s, 0, n - k) for s, n, k in zip(starts, a.shape, sizes)]
    if all(isinstance(v, int) for v in st):
        return a[tuple(slice(v, v + k) for v, k in zip(st, sizes))]
    d = eqn.outvars[0].aval.dtype
    out = np.empty(tuple(sizes), dtype=object)
    ranges = [[v] if isinstance(v, int) else list(range(n - k + 1)) for v, n, k in zip(st, a.shape, sizes)]
    clamped = [v if isinstance(v, int) else L.emit(idx_dtype, f"fj_min_{tag(idx_dtype)}(fj_max_{tag(idx_dtype)}("
                                                   f"{v}, {L.const(0, idx_dtype)}), {L.const(n - k, idx_dtype)})")
               for v, n, k in zip(st, a.shape, sizes)]
    for pos in np.ndindex(*sizes):
        value = None
        for combo in itertools.product(*ranges):
            elem = a[tuple(c + p for c, p in zip(combo, pos))]
            if value is None:
                value = elem
                continue
            cond = None
            for c, v in zip(combo, clamped):
                if isinstance(v, int):
                    continue
                test = L.emit(np.bool_, f"fj_cmp_{tag(idx_dtype)}({v} == {L.const(c, idx_dtype)})")
                cond = test if cond is None else L.emit(np.bool_, f"{cond} & {test}")
            value = L.emit(d, f"fj_sel_{tag(d)}({cond}, {elem}, {value})")
        out[pos] = value
    return out


def _select_position(L, d, array, axes_starts, fixed):
    """``array[fixed + starts]`` where ``axes_starts`` maps axis -> (traced C name of the
    clamped start, its dtype, the number of valid starts); one select per candidate."""
    axes = list(axes_starts)
    value = None
    for combo in itertools.product(*[range(axes_starts[a][2]) for a in axes]):
        index = list(fixed)
        for a, c in zip(axes, combo):
            index[a] += c
        elem = array[tuple(index)]
        if value is None:
            value = elem
            continue
        cond = None
        for a, c in zip(axes, combo):
            name, idt, _ = axes_starts[a]
            test = L.emit(np.bool_, f"fj_cmp_{tag(idt)}({name} == {L.const(c, idt)})")
            cond = test if cond is None else L.emit(np.bool_, f"{cond} & {test}")
        value = L.emit(d, f"fj_sel_{tag(d)}({cond}, {elem}, {value})")
    return value


@_rule("gather")
def _gather(L, eqn, operand, indices):
    """XLA gather (CLIP / PROMISE_IN_BOUNDS modes), elementwise: a traced start index
    selects among every valid start (the operands here are small tables)."""
    p = eqn.params
    dn, sizes = p["dimension_numbers"], p["slice_sizes"]
    if "FILL" in str(p["mode"]):
        if not all(n in L.constants for n in indices.reshape(-1)):
            raise NotImplementedError("gather in FILL_OR_DROP mode with traced indices has no C lowering")
    d, idt = eqn.outvars[0].aval.dtype, eqn.invars[1].aval.dtype
    out_shape = eqn.outvars[0].aval.shape
    offset_dims = tuple(dn.offset_dims)
    skip = set(dn.collapsed_slice_dims) | set(dn.operand_batching_dims)
    window_dims = [a for a in range(operand.ndim) if a not in skip]
    out = np.empty(out_shape, dtype=object)
    for pos in np.ndindex(*out_shape):
        batch_pos = tuple(v for i, v in enumerate(pos) if i not in offset_dims)
        offsets = [pos[i] for i in offset_dims]
        starts = indices[batch_pos]  # (len(start_index_map),)
        fixed, traced = [0] * operand.ndim, {}
        for k, a in enumerate(dn.start_index_map):
            hi = operand.shape[a] - sizes[a]
            name = starts[k]
            if name in L.constants:
                fixed[a] = int(np.clip(int(L.constants[name]), 0, hi))
            elif hi > 0:
                clamped = L.emit(idt, f"fj_min_{tag(idt)}(fj_max_{tag(idt)}({name}, {L.const(0, idt)}), "
                                      f"{L.const(hi, idt)})")
                traced[a] = (clamped, idt, hi + 1)
        for ob, ib in zip(dn.operand_batching_dims, dn.start_indices_batching_dims):
            batch_axes = [i for i in range(indices.ndim - 1)]
            fixed[ob] = batch_pos[batch_axes.index(ib)]
        for a, o in zip(window_dims, offsets):
            fixed[a] += o
        out[pos] = _select_position(L, d, operand, traced, fixed)
    return out


@_rule("dynamic_slice")
def _dynamic_slice(L, eqn, a, *starts):
    return _take(L, eqn, a, starts, eqn.params["slice_sizes"])


@_rule("dynamic_update_slice")
def _dynamic_update_slice(L, eqn, a, update, *starts):
    st = [_index(L, s, 0, n - k) for s, n, k in zip(starts, a.shape, update.shape)]
    if not all(isinstance(v, int) for v in st):
        raise NotImplementedError("dynamic_update_slice with a traced index has no C lowering")
    out = a.copy()
    out[tuple(slice(v, v + k) for v, k in zip(st, update.shape))] = update
    return out


@_rule("pad")
def _pad(L, eqn, a, value):
    config = eqn.params["padding_config"]
    out = np.full(eqn.outvars[0].aval.shape, np.asarray(value).reshape(()).item(), dtype=object)
    index = []
    for (lo, hi, interior), n in zip(config, a.shape):
        if lo < 0 or hi < 0:
            raise NotImplementedError("pad with negative padding has no C lowering")
        index.append(slice(lo, lo + (n - 1) * (interior + 1) + 1 if n else lo, interior + 1))
    out[tuple(index)] = a
    return out


# ------------------------------------------------------------------ reductions
def _fold(L, d, items, op):
    items = list(items)
    if not items:
        raise NotImplementedError("reduction over an empty axis")
    while len(items) > 1:  # pairwise tree: short dependency chains
        nxt = [op(items[i], items[i + 1]) for i in range(0, len(items) - 1, 2)]
        if len(items) % 2:
            nxt.append(items[-1])
        items = nxt
    return items[0]


def _reduce(combine):
    def rule(L, eqn, a):
        d, axes = _out_dtype(eqn), tuple(eqn.params["axes"])
        keep = [i for i in range(a.ndim) if i not in axes]
        moved = np.moveaxis(a, keep, range(len(keep))).reshape([a.shape[i] for i in keep] + [-1])
        out = np.empty(moved.shape[:-1], dtype=object)
        for idx in np.ndindex(out.shape):
            out[idx] = _fold(L, d, moved[idx], lambda x, y: combine(L, d, x, y))
        return out

    return rule


_RULES["reduce_sum"] = _reduce(lambda L, d, x, y: L.emit(d, f"{x} + {y}"))
_RULES["reduce_prod"] = _reduce(lambda L, d, x, y: L.emit(d, f"{x} * {y}"))
_RULES["reduce_max"] = _reduce(lambda L, d, x, y: L.emit(d, f"fj_max_{tag(d)}({x}, {y})"))
_RULES["reduce_min"] = _reduce(lambda L, d, x, y: L.emit(d, f"fj_min_{tag(d)}({x}, {y})"))
_RULES["reduce_and"] = _reduce(lambda L, d, x, y: L.emit(d, f"{x} & {y}"))
_RULES["reduce_or"] = _reduce(lambda L, d, x, y: L.emit(d, f"{x} | {y}"))


@_rule("cumsum", "cumprod", "cummax", "cummin")
def _cumulative(L, eqn, a):
    d, axis, reverse = _out_dtype(eqn), eqn.params["axis"], eqn.params.get("reverse", False)
    op = {"cumsum": "{} + {}", "cumprod": "{} * {}", "cummax": f"fj_max_{tag(d)}({{}}, {{}})",
          "cummin": f"fj_min_{tag(d)}({{}}, {{}})"}[eqn.primitive.name]
    moved = np.moveaxis(a, axis, -1)
    out = np.empty(moved.shape, dtype=object)
    for idx in np.ndindex(moved.shape[:-1]):
        order = range(moved.shape[-1])[::-1] if reverse else range(moved.shape[-1])
        acc = None
        for i in order:
            acc = moved[idx + (i,)] if acc is None else L.emit(d, op.format(acc, moved[idx + (i,)]))
            out[idx + (i,)] = acc
    return np.moveaxis(out, -1, axis)


@_rule("dot_general")
def _dot_general(L, eqn, a, b):
    d = _out_dtype(eqn)
    (ca, cb), (ba, bb) = eqn.params["dimension_numbers"]
    fa = [i for i in range(a.ndim) if i not in ca and i not in ba]
    fb = [i for i in range(b.ndim) if i not in cb and i not in bb]
    A = np.transpose(a, list(ba) + fa + list(ca))
    B = np.transpose(b, list(bb) + fb + list(cb))
    nb, nfa, nfb = len(ba), len(fa), len(fb)
    shape_out = A.shape[: nb + nfa] + B.shape[nb: nb + nfb]
    out = np.empty(shape_out, dtype=object)
    for idx in np.ndindex(shape_out):
        bi, ai, bj = idx[:nb], idx[nb: nb + nfa], idx[nb + nfa:]
        xs, ys = A[bi + ai].reshape(-1), B[bi + bj].reshape(-1)
        prods = [L.emit(d, f"{x} * {y}") for x, y in zip(xs, ys)]
        out[idx] = _fold(L, d, prods, lambda x, y: L.emit(d, f"{x} + {y}")) if prods else L.const(0, d)
    return out


# ------------------------------------------------------------------ nested jaxprs
#: jits by this name are XLA fusion barriers (``physics.model._barrier``): identities here
BARRIERS = ("fishjax_barrier",)


@_rule("jit", "pjit", "closed_call", "core_call", "remat", "checkpoint", "custom_lin")
def _call(L, eqn, *args):
    if eqn.params.get("name") in BARRIERS:
        return list(args)
    sub = eqn.params.get("jaxpr") or eqn.params.get("call_jaxpr")
    return L.run(sub, args)


@_rule("custom_jvp_call")
def _custom_jvp(L, eqn, *args):
    return L.run(eqn.params["call_jaxpr"], args)


@_rule("custom_vjp_call", "custom_vjp_call_jaxpr")
def _custom_vjp(L, eqn, *args):
    sub = eqn.params.get("call_jaxpr") or eqn.params.get("fun_jaxpr")
    return L.run(sub, args)


@_rule("cond")
def _cond(L, eqn, index, *args):
    """Both branches are evaluated and the results selected (lanes may disagree)."""
    branches = [L.run(br, args) for br in eqn.params["branches"]]
    outs = []
    for i, v in enumerate(eqn.outvars):
        outs.append(_select_index(L, v.aval.dtype, index, [br[i] for br in branches], eqn.invars[0].aval.dtype))
    return outs


@_rule("scan")
def _scan(L, eqn, *args):
    """A fixed-length scan, unrolled (e.g. the four RK4 stages)."""
    p = eqn.params
    n_consts, n_carry, length = p["num_consts"], p["num_carry"], p["length"]
    if length > 64:
        raise NotImplementedError(f"scan of length {length} is too long to unroll in C")
    consts, carry, xs = args[:n_consts], list(args[n_consts:n_consts + n_carry]), args[n_consts + n_carry:]
    ys = []
    order = range(length)[::-1] if p.get("reverse", False) else range(length)
    for i in order:
        out = L.run(p["jaxpr"], list(consts) + carry + [x[i] for x in xs])
        carry, y = out[:n_carry], out[n_carry:]
        ys.append(y)
    if p.get("reverse", False):
        ys = ys[::-1]
    n_ys = len(eqn.outvars) - n_carry
    stacked = [np.stack([y[i] for y in ys]) if ys else np.empty(eqn.outvars[n_carry + i].aval.shape, object)
               for i in range(n_ys)]
    return carry + stacked
