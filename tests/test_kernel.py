"""The C kernel (fishjax.engine.lower and .build, reached through fishjax.engine) against the JAX definition.

The kernel is generated from the loop's jaxpr, so in float64 it must reproduce the JAX path
to rounding (any mistranslated primitive shows up far above 1e-9); in float32 the two
differ only by operation order and libm (XLA's vs glibc's sin/cos), within the float32 noise
of the JAX path itself. Every feature the experiments run in bulk is covered.
"""
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax as fj
from fishjax import engine
from fishjax.control.mfac import decode_ch6, mfac_init
from fishjax.control.pid import PIDParams, pid_init
from fishjax.control.references import ch6_reference
from fishjax.engine import build
from fishjax.loops.speed import track
from fishjax.physics.fin import irregular_fin

METRICS = ("speed", "path_speed", "heading", "angular_velocity", "turning_radius", "water_power",
           "effective_power", "actuator_power", "actuator_abs_power", "thrust")
RECORD = ("x", "y", "psi", "hinge", "command", "tip")


def _ref_ch6(t, _):
    return ch6_reference(t)


def _scaled_error(a, b):
    """max |a - b| / max |b| over the finite members (0 when both are all zero)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(b)
    scale = np.max(np.abs(b[ok])) if ok.any() else 1.0
    return float(np.max(np.abs(a[ok] - b[ok])) / (scale if scale > 0 else 1.0)) if ok.any() else 0.0


def _open_loop_cases():
    """(name, fish, controller, evaluate keywords) for every open-loop feature."""
    key = jax.random.PRNGKey(3)
    k1, k2, k3 = jax.random.split(key, 3)
    B = 12
    moduli = jnp.geomspace(0.3e9, 8e9, B)
    servo = fj.robots.servo_prototype(n_segments=3, modulus=moduli)  # 3 segments, as the irregular fin: one compile
    sinus = fj.Sinusoid(amplitude=jax.random.uniform(k1, (B,), minval=0.2, maxval=0.9),
                        frequency=jax.random.uniform(k2, (B,), minval=0.5, maxval=3.0),
                        bias=jax.random.uniform(k3, (B,), minval=-0.2, maxval=0.2))
    fin = irregular_fin(jnp.array([0.03, 0.025, 0.015]), jnp.array([0.025, 0.02, 0.012]),
                        moduli=jnp.stack([moduli, 0.5 * moduli], axis=-1), min_aspect=0.0)
    irregular = fj.Fish(fj.robots.servo_prototype_body(), fin, fj.Servo())
    matsuoka = fj.Matsuoka(a=2.5, b=2.5, c=1.0, tau=jnp.linspace(0.05, 0.2, B), T=0.3, gain=0.6)
    em = fj.robots.electromagnetic_fish(length=jnp.linspace(0.032, 0.04, B), height=0.01, spring=1e-4)
    pwr = fj.PWRSquareWave(frequency=jnp.linspace(1.0, 5.0, B), pwr=jnp.linspace(0.1, 0.9, B))
    return [
        ("servo-sinusoid", servo, sinus, dict(dt=2e-3)),
        ("irregular-fin", irregular, sinus, dict(dt=1e-3)),
        ("matsuoka", servo, matsuoka, dict(dt=2e-3)),
        ("electromagnetic-pwr", em, pwr, dict(dt=5e-4)),
        ("anchored", servo, sinus, dict(dt=2e-3, anchored=True)),
        ("euler", servo, sinus, dict(dt=5e-4, integrator="euler")),
    ]


CASE_NAMES = [c[0] for c in _open_loop_cases()]


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
@pytest.mark.parametrize("name", CASE_NAMES)
def test_kernel_reproduces_the_jax_definition_in_float64(name):
    with jax.enable_x64(True):
        _, fish, ctrl, kw = next(c for c in _open_loop_cases() if c[0] == name)
        fish, ctrl = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), (fish, ctrl))
        ref = fj.evaluate(fish, ctrl, duration=0.5, record_dt=0.05, backend="jax", devices=jax.devices()[:1], **kw)
        out = fj.evaluate(fish, ctrl, duration=0.5, record_dt=0.05, backend="cpu-kernel", **kw)
    assert out["speed"].dtype == np.float64
    np.testing.assert_array_equal(out["feasible"], ref["feasible"])
    assert ref["feasible"].any()
    for k in METRICS:
        assert _scaled_error(out[k], ref[k]) < 1e-9, (name, k, _scaled_error(out[k], ref[k]))
    for k in RECORD:
        assert _scaled_error(out["record"][k], ref["record"][k]) < 1e-9, (name, k)


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_kernel_agrees_with_jax_in_float32_within_its_own_rounding():
    _, fish, ctrl, kw = _open_loop_cases()[0]
    ref = fj.evaluate(fish, ctrl, duration=1.0, backend="jax", **kw)
    out = fj.evaluate(fish, ctrl, duration=1.0, backend="cpu-kernel", **kw)
    np.testing.assert_array_equal(out["feasible"], ref["feasible"])
    for k in METRICS:
        assert _scaled_error(out[k], ref[k]) < 1e-5, (k, _scaled_error(out[k], ref[k]))
    for k in RECORD:
        assert _scaled_error(out["record"][k], ref["record"][k]) < 1e-5, k


def test_one_nan_member_is_flagged_and_leaves_the_others_bit_identical():
    _, fish, ctrl, kw = _open_loop_cases()[0]
    clean = fj.evaluate(fish, ctrl, duration=1.0, backend="cpu-kernel", **kw)
    poison = lambda path, x: x.at[5].set(jnp.nan) if "joint_stiffness" in jax.tree_util.keystr(path) else x
    bad = jax.tree_util.tree_map_with_path(poison, fish)  # past the constructors' checks: a traced-like leaf
    for backend in ("cpu-kernel", "jax"):
        out = fj.evaluate(bad, ctrl, duration=1.0, backend=backend, **kw)
        assert not out["feasible"][5] and np.isnan(out["speed"][5])
        assert out["feasible"][np.arange(12) != 5].all()
    out = fj.evaluate(bad, ctrl, duration=1.0, backend="cpu-kernel", **kw)
    others = np.arange(12) != 5
    for k in METRICS:
        np.testing.assert_array_equal(out[k][others], clean[k][others])


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_diverging_members_are_flagged_identically():
    """At a 10 ms step the stiffest fins diverge, the rest swim: both paths flag the same
    members, in float64 and float32. (At the very edge of stability rounding decides: at
    20 ms, 0.05-20 GPa, 1 of 12 members differed in float64 and 3 in float32, because an
    unstable integration amplifies any difference; docs/model.md.) 10 records of 25 steps:
    the compiled loop of the float64 servo case (dt is runtime data)."""
    kw = dict(duration=2.5, dt=1e-2, record_dt=0.25)
    flags = {}
    for x64 in (True, False):
        with jax.enable_x64(x64):
            dtype = jnp.float64 if x64 else jnp.float32
            fish = fj.robots.servo_prototype(n_segments=3, modulus=jnp.geomspace(0.05e9, 200e9, 12))
            ctrl = fj.Sinusoid(amplitude=jnp.full(12, 0.5), frequency=jnp.full(12, 1.0), bias=jnp.zeros(12))
            fish, ctrl = jax.tree.map(lambda x, dtype=dtype: jnp.asarray(x, dtype), (fish, ctrl))
            ref = fj.evaluate(fish, ctrl, backend="jax", devices=jax.devices()[:1], **kw)
            out = fj.evaluate(fish, ctrl, backend="cpu-kernel", **kw)
        assert ref["feasible"].any() and not ref["feasible"].all()
        np.testing.assert_array_equal(out["feasible"], ref["feasible"])
        assert np.isnan(out["speed"][~out["feasible"]]).all()
        flags[x64] = out["feasible"]
    np.testing.assert_array_equal(flags[True], flags[False])


@pytest.mark.parametrize("kind", ["mfac", "pid"])
def test_closed_loop_kernel_matches_jax_with_damage_switch(kind):
    B = 16
    fish = fj.robots.mfac_fish(3)
    damaged = fj.robots.mfac_fish(3, length=0.06, min_aspect=0.0)
    if kind == "mfac":
        params = decode_ch6(jax.random.uniform(jax.random.PRNGKey(0), (B, 5)))
        state = jax.vmap(lambda p: mfac_init(jax.random.PRNGKey(1), p))(params)
        after = params.replace(eta=params.eta * 0.0)
    else:
        params = jax.vmap(lambda kp: PIDParams.create(k_p=1.0, k_i=0.5, t_s=0.05))(jnp.ones(B))
        params = params.replace(k_p=jnp.linspace(2.0, 30.0, B))
        state = jax.vmap(pid_init)(params)
        after = params
    kw = dict(kind=kind, dt=2e-3, fish_after=damaged, controller_params_after=after, switch_time=2.0)
    ref = track(fish, params, state, _ref_ch6, 4.0, backend="jax", **kw)
    out = track(fish, params, state, _ref_ch6, 4.0, backend="cpu-kernel", **kw)
    np.testing.assert_array_equal(out["feasible"], ref["feasible"])
    assert ref["feasible"].all()
    assert np.max(np.abs(out["mae"] - ref["mae"]) / ref["mae"]) < 1e-4
    assert _scaled_error(out["record"]["y"], ref["record"]["y"]) < 1e-4
    np.testing.assert_array_equal(out["record"]["r"], ref["record"]["r"])


def test_batches_of_one_bucket_share_one_compiled_finish_and_keep_each_member_s_bits():
    """The kernel's init and finish run on the batch padded to a power of two: batches of 5,
    6 and 7 reuse the programs compiled for 8 (no new compile), and every member's metrics
    and record are bit-identical to the same member's in the batch of 8."""
    moduli, freqs = np.geomspace(0.3e9, 8e9, 8), np.linspace(0.5, 2.5, 8)
    swim = lambda b: fj.evaluate(fj.robots.servo_prototype(n_segments=3, modulus=moduli[:b]),
                                 fj.Sinusoid(amplitude=np.full(b, 0.5), frequency=freqs[:b], bias=np.full(b, 0.1)),
                                 duration=1.0, dt=2e-3, backend="cpu-kernel")
    full = swim(8)
    compiled = lambda: sum(k.init._cache_size() + k.finish._cache_size() + (k.finish_padded._cache_size() if k.finish_padded else 0)
                           for k in engine._kernels.values())
    before = compiled()
    for b in (5, 6, 7):
        part = swim(b)
        for k in METRICS:
            np.testing.assert_array_equal(part[k], full[k][:b], err_msg=k)
        for k in RECORD:
            np.testing.assert_array_equal(part["record"][k], full["record"][k][:b], err_msg=k)
    assert compiled() == before


# ------------------------------------------------------------------ lowering of primitives
def _probe_loop():
    """A loop whose step exercises primitives the fish does not: interp (gather with a
    traced index), integer arithmetic, rem, sign, NaN-propagating max/min, reductions,
    dot_general, cumsum, select on int predicates."""
    def init(p):
        return dict(x=p["x0"], acc=jnp.zeros_like(p["x0"]), n=jnp.zeros(p["x0"].shape, jnp.int32),
                    m=jnp.zeros(p["x0"].shape + (3,), p["x0"].dtype))

    def step(p, c, k):
        x = c["x"]
        xs = jnp.array([0.0, 1.0, 2.5, 4.0], x.dtype)
        ys = jnp.array([1.0, -2.0, 3.0, 0.5], x.dtype)
        v = jnp.interp(jnp.mod(x, 4.0), xs, ys) + jnp.sign(x - 1.0) * jnp.maximum(x, p["w"][..., 0])
        v = v + jnp.minimum(jnp.abs(x), 3.0) ** 3 - jnp.sum(p["w"] * p["w"], axis=-1)
        m = jnp.cumsum(p["w"], axis=-1) + jnp.einsum("...i,...ij->...j", p["w"], p["M"])
        n = c["n"] + jnp.where((k % 3) == 0, 2, -1) * (c["n"] // 2 + 1)
        v = v + jnp.max(m, axis=-1) * 0.01 + jnp.clip(n, -5, 5).astype(x.dtype)
        return dict(x=0.5 * x + 0.1 * jnp.tanh(v) + 0.01 * jnp.floor(v), acc=c["acc"] + v, n=n % 97, m=m)

    def sample(p, c, j):
        return dict(x=c["x"], n=c["n"], j=j)

    def finish(p, c, rec):
        return dict(c, rec=rec)

    return engine.Loop(init=init, step=step, sample=sample, finish=finish, n_records=5, per_record=7)


def test_lowering_of_extra_primitives_matches_jax():
    loop = _probe_loop()
    key = jax.random.PRNGKey(7)
    B = 20
    with jax.enable_x64(True):
        params = dict(x0=jax.random.uniform(key, (B,), jnp.float64, -3, 6),
                      w=jax.random.normal(key, (B, 3), jnp.float64),
                      M=jax.random.normal(jax.random.PRNGKey(1), (B, 3, 3), jnp.float64))
        ref = engine.run(loop, params, B, backend="jax", devices=jax.devices()[:1])
        out = engine.run(loop, params, B, backend="cpu-kernel")
    for k in ("x", "acc", "m"):
        np.testing.assert_allclose(out[k], ref[k], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out["n"], ref["n"])
    np.testing.assert_array_equal(out["rec"]["n"], ref["rec"]["n"])
    np.testing.assert_allclose(out["rec"]["x"], ref["rec"]["x"], rtol=1e-12)


def test_unsupported_primitive_falls_back_to_jax_with_a_warning():
    def step(p, c, k):
        return jax.lax.while_loop(lambda z: jnp.all(z < c + 1.0), lambda z: z + p, c)

    loop = engine.Loop(init=lambda p: jnp.zeros_like(p), step=step, sample=lambda p, c, j: c,
                       finish=lambda p, c, r: c, n_records=2, per_record=2)
    params = jnp.full((4,), 0.3, jnp.float32)
    with pytest.raises(NotImplementedError, match="while"):
        engine.run(loop, params, 4, backend="cpu-kernel")
    with pytest.warns(RuntimeWarning, match="while"):
        out = engine.run(loop, params, 4, backend="auto")
    np.testing.assert_allclose(out, engine.run(loop, params, 4, backend="jax"))


# ------------------------------------------------------------------ backend choice and the cache
def test_backend_choice_and_no_compiler_falls_back_with_a_warning(monkeypatch):
    assert engine.resolve_backend("jax") == "jax"
    with pytest.raises(ValueError, match="backend"):
        engine.resolve_backend("gpu-kernel")
    monkeypatch.setenv("FISHJAX_BACKEND", "jax")
    assert engine.resolve_backend(None) == "jax"
    monkeypatch.delenv("FISHJAX_BACKEND")
    monkeypatch.setattr(build, "compiler", lambda: None)
    engine._warned.clear()
    with pytest.warns(RuntimeWarning, match="C compiler"):
        assert engine.resolve_backend("auto") == "jax"


_SOURCE = """
#include <stdint.h>
typedef float real;
void fj_run(int64_t n, const real *pf, const int64_t *pi, real *gf, int64_t *gi, real *rf, int64_t *ri,
            int32_t n_records, int32_t per_record) {{ for (int64_t i = 0; i < n; i++) gf[i] = pf[i] * {factor}f; }}
"""


def _call(fn, factor_in):
    p = np.full(4, factor_in, np.float32)
    g = np.zeros(4, np.float32)
    dummy = np.zeros(1, np.int64)
    fn(4, p.ctypes.data, dummy.ctypes.data, g.ctypes.data, dummy.ctypes.data, g.ctypes.data, dummy.ctypes.data, 0, 0)
    return g


def test_cache_builds_once_per_source(tmp_path, monkeypatch):
    monkeypatch.setenv("FISHJAX_KERNEL_CACHE", str(tmp_path))
    fn2, _ = build.load(_SOURCE.format(factor="2.0"))
    assert len(list(tmp_path.glob("*.so"))) == 1
    fn2_again, _ = build.load(_SOURCE.format(factor="2.0"))
    assert len(list(tmp_path.glob("*.so"))) == 1
    fn3, _ = build.load(_SOURCE.format(factor="3.0"))  # a changed source is a new kernel
    assert len(list(tmp_path.glob("*.so"))) == 2
    np.testing.assert_array_equal(_call(fn2, 1.5), 3.0)
    np.testing.assert_array_equal(_call(fn3, 1.5), 4.5)


def test_two_processes_building_one_kernel_at_once_both_get_a_working_library(tmp_path):
    script = textwrap.dedent(f"""
        import ctypes, sys
        import numpy as np
        sys.path.insert(0, {os.path.dirname(os.path.dirname(os.path.abspath(__file__)))!r})
        from fishjax.engine import build
        fn, _ = build.load({_SOURCE.format(factor="5.0")!r})
        p, g, d = np.full(4, 2.0, np.float32), np.zeros(4, np.float32), np.zeros(1, np.int64)
        fn(4, p.ctypes.data, d.ctypes.data, g.ctypes.data, d.ctypes.data, g.ctypes.data, d.ctypes.data, 0, 0)
        assert (g == 10.0).all()
        print("ok")
    """)
    env = dict(os.environ, FISHJAX_KERNEL_CACHE=str(tmp_path), JAX_PLATFORMS="cpu")
    procs = [subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(3)]
    results = [p.communicate(timeout=300) for p in procs]
    for p, (out, err) in zip(procs, results):
        assert p.returncode == 0 and out.strip() == "ok", err
    assert len(list(tmp_path.glob("*.so"))) == 1
    assert not [d for d in tmp_path.iterdir() if d.is_dir()]  # no temporary build left behind


# ------------------------------------------------------------------ every library loop, both backends
def test_the_waypoint_and_aquatic_loops_run_the_jax_definition_on_the_kernel():
    """The two loops the open-loop and speed-loop cases above leave out: a waypoint course
    (MIMO MFAC, turning) and the aquatic robot (7.7), float64, kernel vs lax.scan."""
    from fishjax.control import closed_loop, mimo
    from fishjax.loops import aquatic as aquatic_loop
    from fishjax.loops import waypoints as wp
    from fishjax.modes.aquatic import AQUATIC

    with jax.enable_x64(True):
        fish = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), fj.robots.chapter7_fish(0.08, 0.026, 3e9, 3))
        p = mimo.MIMOMFACParams.create()
        runs = {b: wp.follow(fish, p, closed_loop.mimo_init("mfac", p), [[0.5, 0.2], [1.0, 0.0]], 4.0, kind="mfac",
                             backend=b) for b in ("jax", "cpu-kernel")}
        for k in ("cross_track", "energy"):
            assert _scaled_error(runs["cpu-kernel"][k], runs["jax"][k]) < 1e-9, k
        for k in ("x", "y", "psi", "frequency", "turn"):
            assert _scaled_error(runs["cpu-kernel"]["record"][k], runs["jax"]["record"][k]) < 1e-9, k
        g = jax.random.uniform(jax.random.key(0), (16, 10), jnp.float64)
        m, a = AQUATIC.decode_model(g[:, :6]), AQUATIC.decode_action(g[:, 6:])
        angles = 6.0 * g[:, :2]
        sims = {b: aquatic_loop.simulate(m, a, angles, duration=2.0, dt=0.02, n_samples=4, backend=b)
                for b in ("jax", "cpu-kernel")}
        np.testing.assert_array_equal(sims["jax"]["diverged"], sims["cpu-kernel"]["diverged"])
        for k in ("observation", "flipper", "energy"):
            assert _scaled_error(sims["cpu-kernel"][k], sims["jax"][k]) < 1e-9, k
