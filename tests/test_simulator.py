"""Integrator accuracy, batching, precision, chapter-3 trends and bad input."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import fishjax as fj
from fishjax.physics.articulated import dynamics
from fishjax.validate import unchecked

DEG = np.pi / 180
CTRL = fj.Sinusoid(30 * DEG, 0.9)


def proto(n=3, **kw):
    return fj.robots.servo_prototype(n, **kw)


def test_default_dt_converged_and_agrees_with_adaptive_solver():
    with jax.enable_x64(True):
        fish = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), proto(3))
        T, t0 = 4.0, 2.0
        speeds = [float(fj.evaluate(fish, CTRL, T, window_start=t0, dt=dt)["speed"])
                  for dt in (fj.physics.DEFAULT_DT, fj.physics.DEFAULT_DT / 2)]
        assert abs(speeds[0] - speeds[1]) < 0.01 * speeds[1]
        n = 3 + fish.n_segments
        rhs = jax.jit(lambda t, q, qd: dynamics(fish, q, qd, CTRL.command(t, None), jnp)[0])

        def f(t, y):
            return np.concatenate([y[n:], np.asarray(rhs(t, y[:n], y[n:]))])

        sol = solve_ivp(f, (0, T), np.zeros(2 * n), method="DOP853", rtol=1e-9, atol=1e-12, t_eval=[t0, T])
        assert sol.success
        disp = sol.y[:2, 1] - sol.y[:2, 0]
        v_ref = np.hypot(*disp) / (T - t0)
        assert abs(speeds[0] - v_ref) < 0.01 * v_ref


def test_batch_equals_single_evaluation():
    moduli = jnp.array([0.3e9, 1.0e9, 1.9e9, 4.0e9])
    amps = jnp.array([20.0, 30.0, 40.0, 30.0]) * DEG
    batch = fj.evaluate(proto(3, modulus=moduli), fj.Sinusoid(amps, 0.9, 0.1), 4.0)
    assert batch["speed"].shape == (4,)
    for i in range(4):
        one = fj.evaluate(proto(3, modulus=float(moduli[i])), fj.Sinusoid(float(amps[i]), 0.9, 0.1), 4.0)
        for key in ("speed", "water_power", "angular_velocity", "heading"):
            np.testing.assert_allclose(float(batch[key][i]), float(one[key]), rtol=1e-4, atol=1e-7, err_msg=key)
    # one device gives the same numbers as two
    one_dev = fj.evaluate(proto(3, modulus=moduli), fj.Sinusoid(amps, 0.9, 0.1), 4.0, devices=jax.devices()[:1])
    np.testing.assert_allclose(np.asarray(one_dev["speed"]), np.asarray(batch["speed"]), rtol=1e-5)


def test_across_devices_keeps_member_order_pads_chunks_and_uses_every_device():
    from fishjax.engine import across_devices

    calls = []

    def run(index):
        calls.append((len(index), next(iter(jnp.zeros(()).devices()))))
        return {"twice": jnp.asarray(index) * 2, "pair": jnp.stack([index, -index], axis=1)}

    out = across_devices(run, 37, max_chunk=8)
    np.testing.assert_array_equal(out["twice"], 2 * np.arange(37))
    np.testing.assert_array_equal(out["pair"][:, 1], -np.arange(37))
    assert {n for n, _ in calls} == {8} and len(calls) == 5  # 37 -> 5 equal chunks, last padded
    assert {d for _, d in calls} == set(jax.devices())
    with pytest.raises(ValueError, match="n must be a positive"):
        across_devices(run, 0)
    # a nested call from a device thread stays on that thread's device (no deadlock)
    nested = across_devices(lambda index: across_devices(lambda j: 10 * jnp.asarray(index)[j], len(index),
                                                          max_chunk=1), 4, max_chunk=2)
    np.testing.assert_array_equal(nested, 10 * np.arange(4))


def test_float32_agrees_with_float64():
    v32 = float(fj.evaluate(proto(3), CTRL, 4.0, window_start=2.0)["speed"])
    with jax.enable_x64(True):
        fish = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), proto(3))
        v64 = float(fj.evaluate(fish, CTRL, 4.0, window_start=2.0)["speed"])
    assert abs(v32 - v64) < 1e-3 * v64


def test_speed_has_interior_maximum_in_youngs_modulus():
    moduli = jnp.geomspace(0.02e9, 50e9, 16)
    v = np.asarray(fj.evaluate(proto(3, modulus=moduli), CTRL, 10.0, dt=2e-3)["speed"])
    k = int(np.argmax(v))
    assert 0 < k < len(v) - 1
    assert v[k] > 1.15 * v[0] and v[k] > 1.15 * v[-1]
    assert 0.005 < v[k] < 0.05  # order 1 cm/s, as in Figs 3.4-3.6


def test_optimal_spring_rises_with_frequency():
    """Table 3.1's trend: 30 degrees at 0.3, 0.6, 0.9 Hz, 15 s swims, first 5 s excluded."""
    s = jnp.geomspace(1e-5, 2e-2, 24)
    best, top = [], []
    for f in (0.3, 0.6, 0.9):
        v = np.asarray(fj.evaluate(proto(3, stiffness=s), fj.Sinusoid(30 * DEG, f), 15.0, window_start=5.0, dt=2e-3)["speed"])
        best.append(float(s[np.argmax(v)]))
        top.append(v.max())
    assert best[0] < best[1] < best[2]
    assert top[0] < top[1] < top[2]
    assert 0.003 < top[0] and top[2] < 0.1


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(length=-0.08, depth=0.025), "length"),
        (dict(length=0.08, depth=0.0), "depth"),
        (dict(length=float("nan"), depth=0.025), "length"),
        (dict(length=0.05, depth=0.025), "3 x height"),
        (dict(length=0.08, depth=0.025, n_segments=0), "n_segments"),
        (dict(length=0.08, depth=0.025, modulus=-1.0), "modulus"),
    ],
)
def test_bad_fin_input_names_the_parameter(kwargs, match):
    kwargs.setdefault("modulus", 1e9)
    with pytest.raises(ValueError, match=match):
        fj.rectangular_fin(**kwargs)


def test_bad_shapes_and_settings_are_rejected():
    with pytest.raises(ValueError, match="segment_depth"):
        fj.segment_fin([0.02, 0.02, 0.02], [0.01, 0.01], [1e-3, 1e-3])
    with pytest.raises(ValueError, match="joint_stiffness"):
        fj.segment_fin([0.02, 0.02, 0.02], [0.005] * 3, [1e-3])
    with pytest.raises(ValueError, match="batch size"):
        fj.evaluate(proto(3, modulus=jnp.array([1e9, 2e9])), fj.Sinusoid(jnp.array([0.1, 0.2, 0.3]), 1.0), 1.0)
    with pytest.raises(ValueError, match="record_dt"):
        fj.evaluate(proto(), CTRL, 1.0, dt=3e-3, record_dt=0.05)
    with pytest.raises(ValueError, match="window_start"):
        fj.evaluate(proto(), CTRL, 1.0, window_start=2.0)


def test_diverging_simulation_is_flagged_not_returned():
    stiff = proto(3, stiffness=2.0)  # far stiffer than any experiment: unstable at dt = 5 ms
    m = fj.evaluate(stiff, CTRL, 4.0, dt=5e-3)
    assert not bool(m["feasible"])
    assert np.isnan(float(m["speed"])) and np.isnan(float(m["efficiency"]))
    ok = fj.evaluate(stiff, CTRL, 4.0)
    assert bool(ok["feasible"]) and np.isfinite(float(ok["speed"]))


def test_nan_parameter_inside_a_batch_is_infeasible():
    with pytest.raises(ValueError, match="Sinusoid.amplitude"):  # concrete: rejected at once
        fj.Sinusoid(jnp.array([0.5, jnp.nan]), 1.0)
    with unchecked():  # past the constructor: the simulator must flag it
        ctrl = fj.Sinusoid(jnp.array([0.5, jnp.nan]), 1.0)
    m = fj.evaluate(proto(3, modulus=jnp.array([1e9, 2e9])), ctrl, 2.0)
    assert list(np.asarray(m["feasible"])) == [True, False]


def test_anchored_massless_model_gives_thrust_and_interior_optimum():
    """Section 3.2.1's mathematical model: massless fin, body held; thrust peaks at an
    intermediate modulus."""
    moduli = jnp.geomspace(0.02e9, 50e9, 12)
    m = fj.evaluate(proto(3, modulus=moduli, density=0.0), CTRL, 6.0, anchored=True, dt=2e-3)
    thrust = np.asarray(m["thrust"])
    assert np.all(np.asarray(m["speed"]) < 1e-9)  # the body does not move
    k = int(np.argmax(thrust))
    assert 0 < k < len(thrust) - 1 and thrust[k] > 0


def test_numpy_and_python_time_arguments_are_one_compile_key_and_bad_ones_are_named():
    fish, ctrl = fj.robots.servo_prototype(3), fj.Sinusoid(0.5, 0.9)
    speeds = [float(fj.evaluate(fish, ctrl, duration=d, dt=2e-3)["speed"])
              for d in (np.float32(1.0), 1.0, np.float64(1.0), 1)]
    assert len(set(speeds)) == 1 and np.isfinite(speeds[0])
    for bad in ("1", np.array([1.0, 2.0]), 1.0 + 0j, None):
        with pytest.raises(ValueError, match="duration"):
            fj.evaluate(fish, ctrl, duration=bad)


def test_default_dt_follows_the_segment_count_so_fine_fins_swim():
    from fishjax.physics.integrator import DEFAULT_DT, default_dt

    assert default_dt(3) == default_dt(9) == DEFAULT_DT
    assert default_dt(15) < default_dt(12) < DEFAULT_DT
    fish = fj.robots.servo_prototype(15, modulus=jnp.geomspace(0.1e9, 10e9, 16))
    ctrl = fj.Sinusoid(np.deg2rad(30.0), 0.9)
    assert fj.evaluate(fish, ctrl, 1.0)["feasible"].all()  # default dt for N = 15
    assert not fj.evaluate(fish, ctrl, 1.0, dt=DEFAULT_DT)["feasible"].all()  # 1 ms is too coarse


def test_the_engine_counts_the_member_steps_it_simulates_by_loop_kind():
    """The cost counter behind every summary's ``member_steps`` (benchmarks/reproduction_cost.py):
    12 fish x 0.5 s at 1 ms are 6000 swim steps, grouped by step: a stiff member swum at 0.5 ms
    costs twice its share."""
    from fishjax import engine

    fish = fj.robots.servo_prototype(3, modulus=jnp.linspace(1e9, 3e9, 12))
    before = engine.member_steps()
    fj.evaluate(fish, CTRL, 0.5, dt=1e-3)
    after = engine.member_steps()
    assert after["swim"] - before.get("swim", 0) == 12 * 500
    assert {k: v for k, v in after.items() if k != "swim"} == {k: v for k, v in before.items() if k != "swim"}
    stiff = fj.robots.servo_prototype(15, modulus=jnp.asarray([1.9e9, 1e12]))  # default step: 0.25 ms and finer
    steps = fj.physics.integrator.default_step(fj.broadcast_batch(stiff)[0][0].fin, fj.physics.integrator.default_dt(15))
    before = engine.member_steps()["swim"]
    fj.evaluate(stiff, CTRL, 0.5)
    assert engine.member_steps()["swim"] - before == int(round(float(np.sum(0.5 / steps))))
