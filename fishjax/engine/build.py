"""C source of a whole fixed-step loop, compiled once with the system C compiler and cached.

``loop_source`` turns the per-member jaxprs of a loop's ``step`` and ``sample`` into one C
function that runs the whole swim of every member: members in the lanes of GCC vector
types (blocks of ``LANES``; every SSA value of the step is one vector, so the code is
SIMD by construction and needs no auto-vectoriser), blocks over OpenMP threads, the carry
in block-local vectors for the whole swim, records written every ``per_record`` steps.
``load`` compiles it with ``cc -O3 -march=native`` (no fast-math: NaN and infinity keep
their IEEE meaning, so a diverging member is flagged exactly as on the JAX path) into a
shared library keyed by the SHA-256 of the source, the compiler and the CPU, and loads it
with ctypes. libm functions run per lane through glibc's vector variants (libmvec).

Cache: ``$FISHJAX_KERNEL_CACHE`` or ``~/.cache/fishjax/kernels``. A build writes to a
temporary directory and renames the library into place, so concurrent builds of one
kernel (two processes, two threads) never see a half-written file.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import re
import shutil
import subprocess
import tempfile
import threading

import numpy as np

from .lower import MATH_FUNCTIONS, Lowering, ctype, tag

LANES = {"float": 16, "double": 8}  # members per block: one 64-byte C vector (an AVX-512 register)
FLAGS = ["-O3", "-march=native", "-fopenmp", "-fno-math-errno", "-fno-trapping-math", "-freciprocal-math",
         "-fschedule-insns", "-fsched-pressure", "-fPIC", "-shared", "-w"]
# reciprocal-math: x / y as x * (1 / y) (1.7x: divisions bound the step); schedule-insns with
# sched-pressure: the step is one huge basic block, scheduled before register allocation
# with an eye on register pressure (fewer spills)
if platform.machine() in ("x86_64", "AMD64"):
    FLAGS.append("-mprefer-vector-width=512")  # the lane helpers' loops and libmvec calls in one zmm, not two ymm
LIBS = ["-lmvec", "-lm"]
_MVEC_2_22 = {"sin", "cos", "exp", "log", "pow"}  # glibc's libmvec since 2.22
_MVEC_2_35 = {"tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "expm1", "log1p", "erf", "cbrt"}


def _vector_libm() -> set:
    """The libm functions with a glibc vector variant on this machine (none without glibc)."""
    try:
        major, minor = (int(x) for x in os.confstr("CS_GNU_LIBC_VERSION").split()[1].split(".")[:2])
    except (ValueError, OSError, AttributeError, IndexError):
        return set()
    return (_MVEC_2_22 if (major, minor) >= (2, 22) else set()) | (_MVEC_2_35 if (major, minor) >= (2, 35) else set())


def _prelude(real: str) -> str:
    """Vector types (GCC vector extensions, one lane per member) and the helpers the
    lowering's statements call: masked select, NaN-propagating max/min, libm per lane."""
    f = "f" if real == "float" else ""
    mask = "int32_t" if real == "float" else "int64_t"
    lines = [
        "#include <math.h>",
        "#include <stdint.h>",
        f"#define LANES {LANES[real]}",
        f"typedef {real} real;",
        "typedef real vf __attribute__((vector_size(LANES * sizeof(real))));",
        "typedef int32_t vi __attribute__((vector_size(LANES * 4)));",
        "typedef int64_t vl __attribute__((vector_size(LANES * 8)));",
        f"typedef {mask} vm __attribute__((vector_size(LANES * sizeof(real))));  /* lanes -1 / 0 */",
        "#define fj_cmp_f(x) (x)",
        "#define fj_cmp_b(x) (x)",
        "#define fj_cmp_i(x) __builtin_convertvector((x), vm)",
        "#define fj_cmp_l(x) __builtin_convertvector((x), vm)",
        "static inline vf fj_sel_f(vm m, vf a, vf b) { return (vf)(((vm)a & m) | ((vm)b & ~m)); }",
        "static inline vm fj_sel_b(vm m, vm a, vm b) { return (a & m) | (b & ~m); }",
        "static inline vi fj_sel_i(vm m, vi a, vi b) { vi k = __builtin_convertvector(m, vi); return (a & k) | (b & ~k); }",
        "static inline vl fj_sel_l(vm m, vl a, vl b) { vl k = __builtin_convertvector(m, vl); return (a & k) | (b & ~k); }",
        "static inline vf fj_max_f(vf a, vf b) { return fj_sel_f((a != a) | (a > b), a, b); }",
        "static inline vf fj_min_f(vf a, vf b) { return fj_sel_f((a != a) | (a < b), a, b); }",
    ]
    for t in "il":
        lines.append(f"static inline v{t} fj_max_{t}(v{t} a, v{t} b) {{ return fj_sel_{t}(fj_cmp_{t}(a > b), a, b); }}")
        lines.append(f"static inline v{t} fj_min_{t}(v{t} a, v{t} b) {{ return fj_sel_{t}(fj_cmp_{t}(a < b), a, b); }}")
    lines.append("/* libm per lane; the simd declarations let the compiler call glibc's vector variants */")
    vector = _vector_libm()
    for name in MATH_FUNCTIONS:
        binary = name in ("pow", "atan2", "fmod")
        if name in vector:
            lines.append(f"{real} {name}{f}({real}{', ' + real if binary else ''}) __attribute__((simd(\"notinbranch\")));")
        args, call = ("vf a, vf b", f"{name}{f}(a[l], b[l])") if binary else ("vf a", f"{name}{f}(a[l])")
        lines.append(f"static inline vf fj_{name}({args}) {{ vf r; _Pragma(\"omp simd\") "
                     f"for (int l = 0; l < LANES; l++) r[l] = {call}; return r; }}")
    lines += [
        "static inline vf fj_ldf(const real *p) { vf v; __builtin_memcpy(&v, p, sizeof v); return v; }",
        "static inline vl fj_ldi(const int64_t *p) { vl v; __builtin_memcpy(&v, p, sizeof v); return v; }",
        "static inline void fj_stf(real *p, vf v) { __builtin_memcpy(p, &v, sizeof v); }",
        "static inline void fj_sti(int64_t *p, vl v) { __builtin_memcpy(p, &v, sizeof v); }",
    ]
    return "\n".join(lines) + "\n"


_NAME = re.compile(r"\b[vs]\d+\b")


def _body(lowering: Lowering, outputs, store):
    """C statements of ``lowering`` needed by ``outputs`` (dead code removed), then stores."""
    needed = set()
    stack = [o for o in outputs if _NAME.fullmatch(str(o))]
    defs = {name: expr for name, _, expr in lowering.statements}
    while stack:
        name = stack.pop()
        if name in needed or name not in defs:
            continue
        needed.add(name)
        stack.extend(_NAME.findall(defs[name]))
    lines = [f"const {t} {name} = {expr};" for name, t, expr in lowering.statements if name in needed]
    lines += [store(i, o) for i, o in enumerate(outputs)]
    return "\n        ".join(lines)


class Slots:
    """Where each scalar of a flattened pytree lives: (kind, index) with kind 'f' (real
    buffer) or 'i' (integer buffer, int64), in leaf order and C order within a leaf."""

    def __init__(self, avals):
        self.avals = list(avals)
        self.slots, counts = [], {"f": 0, "i": 0}
        for aval in self.avals:
            kind = "f" if np.dtype(aval.dtype).kind == "f" else "i"
            size = int(np.prod(aval.shape, dtype=int))
            self.slots.append([(kind, counts[kind] + e) for e in range(size)])
            counts[kind] += size
        self.n_f, self.n_i = counts["f"], counts["i"]


def _from_buffer(t, vector):
    """C expression converting a stored real (vf) or int64 (vl) vector to kind ``t``."""
    if t == "b":
        return f"__builtin_convertvector({vector} != 0, vm)"
    return f"__builtin_convertvector({vector}, vi)" if t == "i" else vector


def _to_buffer(t, name):
    if t == "b":
        return f"__builtin_convertvector(-{name}, vl)"
    return f"__builtin_convertvector({name}, vl)" if t == "i" else name


def _load(lowering, avals, slots, vector):
    """Object arrays of C names reading every scalar of ``avals``; ``vector(kind, idx)``
    is the C expression of the stored vector (vf for kind 'f', vl for kind 'i')."""
    out = []
    for aval, leaf_slots in zip(avals, slots):
        names = [lowering.emit(aval.dtype, _from_buffer(tag(aval.dtype), vector(kind, idx))) for kind, idx in leaf_slots]
        out.append(np.array(names, dtype=object).reshape(aval.shape))
    return out


def loop_source(step_jaxpr, sample_jaxpr, params: Slots, carry: Slots, record: Slots, real: str) -> str:
    """C source of ``fj_run``: the loop ``for j: record[j] = sample(p, c, j); for s: c = step(p, c, k)``.

    ``step_jaxpr(params..., carry..., k) -> carry...`` and ``sample_jaxpr(params...,
    carry..., j) -> record...`` are closed jaxprs of one member (flattened leaves).
    """
    param_vector = lambda kind, idx: f"fj_ld{kind}(p{kind} + (int64_t){idx} * n + i0)"
    carry_vector = lambda kind, idx: f"c{kind}[{idx}]"

    def lower(jaxpr, index_name, prefix):
        L = Lowering(prefix)
        args = _load(L, params.avals, params.slots, param_vector)
        args += _load(L, carry.avals, carry.slots, carry_vector)
        index_aval = jaxpr.jaxpr.invars[-1].aval
        args.append(np.array(L.emit(index_aval.dtype, f"({ctype(index_aval.dtype)}){{}} + {index_name}"), dtype=object))
        outs = L.run(jaxpr, args)
        tags = [tag(v.aval.dtype) for v in jaxpr.jaxpr.outvars]
        return L, [(t, o) for t, leaf in zip(tags, outs) for o in np.asarray(leaf, dtype=object).reshape(-1)]

    Ls, step_out = lower(step_jaxpr, "k", "v")
    carry_slots = [s for leaf in carry.slots for s in leaf]
    step_body = _body(Ls, [o for _, o in step_out], lambda e, o: (
        f"c{carry_slots[e][0]}[{carry_slots[e][1]}] = {_to_buffer(step_out[e][0], o)};"))

    Lr, rec_out = lower(sample_jaxpr, "j", "s")
    rec_slots = [s for leaf in record.slots for s in leaf]
    n_rec = {"f": record.n_f, "i": record.n_i}
    rec_body = _body(Lr, [o for _, o in rec_out], lambda e, o: (
        f"fj_st{rec_slots[e][0]}(r{rec_slots[e][0]} + ((int64_t)j * {n_rec[rec_slots[e][0]]} + {rec_slots[e][1]}) * n + i0, "
        f"{_to_buffer(rec_out[e][0], o)});"))

    # the stores of one step must not overwrite carry entries its statements still read:
    # every carry entry is read into a const vector at the top, before any store
    return _prelude(real) + f"""
void fj_run(int64_t n, const real *restrict pf, const int64_t *restrict pi,
            real *restrict gf, int64_t *restrict gi, real *restrict rf, int64_t *restrict ri,
            int32_t n_records, int32_t per_record)
{{
  const int64_t n_blocks = n / LANES;
  #pragma omp parallel for schedule(dynamic, 1)
  for (int64_t b = 0; b < n_blocks; b++) {{
    const int64_t i0 = b * LANES;
    vf cf[{max(carry.n_f, 1)}]; vl ci[{max(carry.n_i, 1)}];
    for (int s = 0; s < {carry.n_f}; s++) cf[s] = fj_ldf(gf + (int64_t)s * n + i0);
    for (int s = 0; s < {carry.n_i}; s++) ci[s] = fj_ldi(gi + (int64_t)s * n + i0);
    for (int32_t j = 0; j < n_records; j++) {{
      {{
        {rec_body}
      }}
      for (int32_t s = 0; s < per_record; s++) {{
        const int32_t k = j * per_record + s;
        {step_body}
      }}
    }}
    for (int s = 0; s < {carry.n_f}; s++) fj_stf(gf + (int64_t)s * n + i0, cf[s]);
    for (int s = 0; s < {carry.n_i}; s++) fj_sti(gi + (int64_t)s * n + i0, ci[s]);
  }}
}}
"""


# ------------------------------------------------------------------ build and cache
def compiler():
    """The C compiler to use (``$CC``, else cc / gcc / clang on PATH), or None."""
    for name in [os.environ.get("CC"), "cc", "gcc", "clang"]:
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def cache_dir() -> str:
    return os.environ.get("FISHJAX_KERNEL_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "fishjax", "kernels")


def _machine_id() -> str:
    """CPU identity for the cache key (-march=native code must not run on another CPU)."""
    flags = ""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(("flags", "model name")):
                    flags += line
                if line.startswith("flags"):
                    break
    except OSError:
        pass
    return platform.machine() + platform.processor() + flags


_loaded = {}
_lock = threading.Lock()


def load(source: str):
    """Compile ``source`` (cached by content, compiler and CPU) and return its ``fj_run``."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC, or install gcc)")
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    key = hashlib.sha256("\0".join([source, cc, version, " ".join(FLAGS + LIBS), _machine_id()]).encode()).hexdigest()[:32]
    with _lock:
        if key in _loaded:
            return _loaded[key]
        os.makedirs(cache_dir(), exist_ok=True)
        path = os.path.join(cache_dir(), f"fj_{key}.so")
        if not os.path.exists(path):
            with tempfile.TemporaryDirectory(dir=cache_dir()) as tmp:
                src = os.path.join(tmp, "kernel.c")
                with open(src, "w") as f:
                    f.write(source)
                out = os.path.join(tmp, "kernel.so")
                libs = LIBS if _vector_libm() else [lib for lib in LIBS if lib != "-lmvec"]
                done = subprocess.run([cc, *FLAGS, src, "-o", out, *libs], capture_output=True, text=True)
                if done.returncode != 0:
                    raise RuntimeError(f"C kernel build failed ({cc}):\n{done.stderr[-2000:]}")
                os.replace(out, path)  # atomic: a concurrent build of the same key is identical
        lib = ctypes.CDLL(path)
        fn = lib.fj_run
        fn.restype = None
        fn.argtypes = [ctypes.c_int64] + [ctypes.c_void_p] * 6 + [ctypes.c_int32, ctypes.c_int32]
        _loaded[key] = (fn, lib)
        return _loaded[key]
