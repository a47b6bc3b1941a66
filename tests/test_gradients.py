"""fishjax.gradients: autodiff vs finite differences, the remat memory bound, divergence
reported (never a gradient), optax Adam on the chapter-3 speed-vs-modulus problem, bad input.

Short swims (1-2 s, 3 segments). Tracing a gradient takes 5-10 s and compiling it 20-35 s
cold on a loaded 2-core machine; the persistent XLA cache (fishjax/__init__.py) serves the
compiled programs to later runs (this file: ~50 s on 2 workers warm, ~2 min cold, at load ~6).
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax as fj
from fishjax import gradients as G

GPA = 1e9


def chapter3(duration, remat=True, has_aux=True):
    """theta = {e: modulus in GPa, a: amplitude rad, f: frequency Hz} -> speed (m/s)."""
    f = G.metric_fn("speed", duration=duration, dt=1e-3, window_start=0.0, remat=remat, has_aux=has_aux)
    build = G.prototype_sinusoid(3)
    return lambda th: f(*build({"modulus": th["e"] * GPA, "amplitude": th["a"], "frequency": th["f"]}))


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_gradient_matches_central_differences_and_divergence_is_flagged():
    with jax.enable_x64(True):
        raw = jax.jit(jax.value_and_grad(chapter3(1.0), has_aux=True))  # plain JAX autodiff of metric_fn
        # 15 deg at 0.9 Hz: peak rate 1.48 rad/s, below the servo's limit, so the swim is smooth
        # in every parameter (a clipped rate makes the speed only piecewise smooth)
        th = {"e": jnp.float64(1.9), "a": jnp.float64(np.deg2rad(15.0)), "f": jnp.float64(0.9)}
        (value, aux), grads = raw(th)
        assert bool(aux["feasible"]) and np.isfinite(float(value))
        # the same swim as the batch API (here the C kernel in float64, which reproduces JAX to 1e-9)
        fish, ctrl = G.prototype_sinusoid(3)({"modulus": 1.9 * GPA, "amplitude": th["a"], "frequency": 0.9})
        ref = fj.evaluate(fish, ctrl, 1.0, dt=1e-3, window_start=0.0)
        np.testing.assert_allclose(float(value), float(ref["speed"]), rtol=1e-8)
        forward = jax.jit(lambda th: chapter3(1.0, has_aux=False)(th))  # cheaper than raw for the FD values
        for k in th:
            h = 1e-4 * abs(float(th[k]))
            vp = float(forward({**th, k: th[k] + h}))
            vm = float(forward({**th, k: th[k] - h}))
            fd = (vp - vm) / (2 * h)
            assert abs(fd) > 1e-6, (k, fd)  # a real sensitivity, not a trivially zero one
            assert abs(float(grads[k]) - fd) < 1e-3 * abs(fd), (k, float(grads[k]), fd)
        # a traced parameter out of range (negative modulus) and a diverging swim (5000 GPa at
        # 1 ms): the value and every gradient of plain jax.grad are NaN -- never a silent zero --
        # and value_and_grad's post-processing reports feasible False
        for bad in ({**th, "e": jnp.float64(-1.0)}, {**th, "e": jnp.float64(5000.0)}):
            (value, aux), grads = raw(bad)
            assert not bool(aux["feasible"]) and np.isnan(float(value))
            assert all(np.isnan(float(v)) for v in grads.values()), grads
            value, grads, ok = G.checked((value, aux), grads)
            assert not bool(ok) and np.isnan(float(value))


def _residual_bytes(fn, th):
    """Bytes of the residuals reverse mode keeps from the forward pass (the leaves of the vjp
    closure), from shapes only: nothing is compiled or run."""
    pullback = jax.eval_shape(lambda th: jax.vjp(fn, th)[1], th)
    return sum(int(np.prod(x.shape)) * np.dtype(x.dtype).itemsize for x in jax.tree.leaves(pullback))


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_remat_memory_grows_with_records_not_steps():
    th = {"e": jnp.float32(1.9), "a": jnp.float32(0.5), "f": jnp.float32(0.9)}
    scalar = lambda T, remat: (lambda th: chapter3(T, remat)(th)[0])
    r1, r2 = _residual_bytes(scalar(1.0, True), th), _residual_bytes(scalar(2.0, True), th)
    per_record = (r2 - r1) / 20  # 20 more records (50 ms) of 50 steps each
    # at most one carry per record: float32 q and q' (3 + N each), 12 window sums, 3 pose
    carry = 4 * (2 * 6 + 12 + 3)
    assert 0 < per_record <= carry, per_record
    # without remat (measured: 3.8 MB at 1 s, 7.7 MB at 2 s) every step's residuals stay, tens of
    # carries per step; tracing it costs another ~5 s, so only the remat side is traced here


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_adam_improves_speed_from_poor_start():
    """Chapter-3 problem 3.2 (speed vs Young's modulus, 30 deg at 0.9 Hz, gene g in [0, 1] ->
    E = 5 GPa x g) from stiff starts (4-5 GPa: 1.65-1.7 cm/s in 3 s swims; the optimum is
    ~1.1 GPa): Adam moves every start down the modulus axis and speeds it up."""
    # 2 ms RK4 steps: converged for these fins and gaits (docs/model.md), half the cost of 1 ms
    f = G.metric_fn("speed", duration=1.0, dt=2e-3, record_dt=0.1, window_start=0.0, has_aux=True)
    build = G.prototype_sinusoid(3)
    fn = lambda th: f(*build({"modulus": th["gene"] * 5 * GPA}))
    import optax

    starts = {"gene": jnp.array([0.8, 1.0], jnp.float32)}
    out = G.ascend(fn, starts, steps=6, optimizer=optax.adam(0.1), lower=0.01, upper=1.0)
    assert out["value"].shape == (6, 2) and out["theta"]["gene"].shape == (6, 2)
    assert bool(np.all(out["feasible"]))
    first, best = np.asarray(out["value"][0]), np.asarray(out["best_value"])
    assert np.all(best > first * 1.05), (first, best)
    assert np.all(np.asarray(out["best_theta"]["gene"]) < np.asarray(starts["gene"]) - 0.3)


def test_ascend_backs_off_infeasible_steps():
    """A toy objective (no swim): maximise x, feasible only for x < 0.8. Adam overshoots the
    boundary; those evaluations are recorded infeasible, never used, and the start backs
    off and creeps up to the boundary."""
    import optax

    fn = lambda th: (th["x"], dict(feasible=th["x"] < 0.8))
    out = G.ascend(fn, {"x": jnp.array([0.0, 0.5], jnp.float32)}, steps=40, optimizer=optax.adam(0.1))
    value, ok = np.asarray(out["value"]), np.asarray(out["feasible"])
    assert (~ok).any() and ok[0].all()
    assert np.all(np.isnan(value[~ok])) and np.all(value[ok] < 0.8)
    best = np.asarray(out["best_value"])
    assert np.all((best > 0.75) & (best < 0.8)), best
    np.testing.assert_allclose(np.asarray(out["best_theta"]["x"]), best)
    # minimising instead walks away from the boundary, always feasible
    down = G.ascend(fn, {"x": jnp.array([0.5], jnp.float32)}, steps=5, maximize=False, lower=-1.0)
    assert bool(np.all(down["feasible"])) and float(down["best_value"][0]) < 0.5


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="metric"):
        G.metric_fn("fastness")
    with pytest.raises(ValueError, match="duration"):
        G.metric_fn("speed", duration=-1.0)
    with pytest.raises(ValueError, match="dt"):
        G.metric_fn("speed", dt=0.0)
    with pytest.raises(ValueError, match="integrator"):
        G.metric_fn("speed", integrator="rk45")
    with pytest.raises(ValueError, match="initial_speed"):
        G.metric_fn("speed", initial_speed="fast")
    with pytest.raises(ValueError, match="record_dt"):
        G.metric_fn("speed", 1.0, 1e-3, record_dt=0.0015)(*G.prototype_sinusoid(3)({}))
    batch = fj.robots.servo_prototype(3, modulus=jnp.array([1e9, 2e9]))
    with pytest.raises(ValueError, match="jax.vmap"):
        G.metric_fn("speed", 1.0)(batch, fj.Sinusoid(0.5, 0.9))
    fish, ctrl = G.prototype_sinusoid(3)({})
    with pytest.raises(ValueError, match="fish.fin.stiffness"):
        G.select(fish, ctrl, ["fish.fin.stiffness"])
    with pytest.raises(ValueError, match="young"):
        G.prototype_sinusoid(3, young=1e9)
    with pytest.raises(ValueError, match="leading axis"):
        G.ascend(lambda th: (th["x"], dict(feasible=True)), {"x": jnp.float32(1.0)}, 2)


def test_select_rebuilds_the_chosen_leaves():
    fish, ctrl = G.prototype_sinusoid(3)({})
    names = G.leaf_names(fish, ctrl)
    assert "fish.fin.joint_stiffness" in names and "controller.frequency" in names
    theta, build = G.select(fish, ctrl, ["fish.body.drag_coefficient", "controller.amplitude"])
    f2, c2 = build({"fish.body.drag_coefficient": jnp.float32(0.5), "controller.amplitude": jnp.float32(0.1)})
    assert float(f2.body.drag_coefficient) == 0.5 and float(c2.amplitude) == pytest.approx(0.1)
    assert float(f2.body.surge_mass) == float(fish.body.surge_mass)
    np.testing.assert_array_equal(np.asarray(f2.fin.joint_stiffness), np.asarray(fish.fin.joint_stiffness))
    assert float(theta["fish.body.drag_coefficient"]) == pytest.approx(float(fish.body.drag_coefficient))
