"""The edges a bad-input probe found after the bad-input corpus, one test (or two) per edge.

1. the default step of ``evaluate`` / ``track`` swims every corner of the documented ranges
   (N = 1 and 15, modulus 0 and 1e12 Pa, the fastest documented sinusoid: 720 deg at 20 Hz)
   and leaves a fish that is fine at the default bit-identical;
2. errors name what the user wrote (``modulus``; an experiment setting such as ``s_max``);
3. a fin built under a user's ``jax.jit`` gets the same answer on the first and the cached call;
4. ``gradients.value_and_grad`` takes a metric with or without ``has_aux``;
5. a negative sinusoid amplitude is a phase flip (documented), not an error.

Short swims (0.2-0.5 s) on the default (C kernel) backend.
"""
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax as fj
from fishjax import cli, experiments, gradients, robots, validate
from fishjax.control.pid import PIDParams, pid_init
from fishjax.loops.speed import track
from fishjax.physics.fin import rectangular_fin
from fishjax.physics.integrator import DEFAULT_DT, MAX_HALVINGS, default_dt, default_step
from fishjax.physics.model import Body, Fish, Servo

SLOW = fj.Sinusoid(math.radians(30.0), 0.9)  # the chapter-3 gait
FASTEST = (math.radians(720.0), 20.0)  # chapter 3's gene box corner: 720 deg at 20 Hz (section 3.1.3)
STIFFEST = 1e12  # Pa: about diamond's modulus, the top of the documented range


def _members(fish, ctrl, index):
    return jax.tree.map(lambda x: jnp.asarray(x)[np.asarray(index)], fj.broadcast_batch(fish, ctrl)[0])


# ------------------------------------------------------------------ 1. the default step


@pytest.mark.parametrize("n", [1, 15])
def test_default_step_swims_every_corner_of_the_documented_ranges(n):
    moduli = np.repeat([0.0, 1.9e9, STIFFEST], 2)  # x (the chapter-3 gait, the fastest sinusoid)
    fish = robots.servo_prototype(n, modulus=jnp.asarray(moduli))
    ctrl = fj.Sinusoid(jnp.asarray([SLOW.amplitude, FASTEST[0]] * 3), jnp.asarray([SLOW.frequency, FASTEST[1]] * 3))
    m = fj.evaluate(fish, ctrl, 0.5)
    assert m["feasible"].all() and np.isfinite(m["speed"]).all(), (n, m["feasible"])
    steps = default_step(fj.broadcast_batch(fish)[0][0].fin, default_dt(n))
    if n == 15:  # the reported cases: the 1.9 GPa fin at the 1 ms the old default gave a batch of < 10
        # (it read the batch size as N), the 1e12 Pa fin at any fixed table step
        assert steps[-1] < default_dt(n) and steps[0] == default_dt(n)
        assert not fj.evaluate(fish, ctrl, 0.5, dt=1e-3)["feasible"][2:].any()
        assert not fj.evaluate(fish, ctrl, 0.5, dt=default_dt(n))["feasible"][4:].any()


def test_a_fine_fish_keeps_the_default_step_bit_identical():
    # a soft and a stiff 15-segment fin in one call: the stiff one gets a finer step, the soft
    # one exactly what it gets alone at the segment-count default
    fish = robots.servo_prototype(15, modulus=jnp.asarray([1.9e9, STIFFEST]))
    mixed = fj.evaluate(fish, SLOW, 0.5)
    alone = fj.evaluate(*_members(fish, SLOW, [0]), 0.5, dt=default_dt(15))
    for key in ("speed", "efficiency"):
        assert mixed[key][0] == alone[key][0], key
    np.testing.assert_array_equal(mixed["record"]["x"][0], alone["record"]["x"][0])
    assert mixed["feasible"].all()


def test_the_default_step_follows_the_segments_not_the_batch_size():
    # 16 members of a 3-segment fin: the 1 ms default of N = 3 (it used to read the batch size as
    # N, running this batch at 0.25 ms and a 15-segment fin alone at 1 ms)
    fish = robots.servo_prototype(3, modulus=jnp.geomspace(0.1e9, 10e9, 16))
    default = fj.evaluate(fish, SLOW, 0.5)
    np.testing.assert_array_equal(default["speed"], fj.evaluate(fish, SLOW, 0.5, dt=1e-3)["speed"])
    one = fj.evaluate(robots.servo_prototype(15), SLOW, 0.5)  # batch size 1, N = 15: 0.25 ms
    assert one["speed"] == fj.evaluate(robots.servo_prototype(15), SLOW, 0.5, dt=default_dt(15))["speed"]


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_track_default_step_swims_a_stiff_fin_and_keeps_1_ms_for_the_others():
    pid = PIDParams.create(k_p=10.0, k_i=10.0, t_s=0.1)
    fish = robots.mfac_fish(15, modulus=jnp.asarray([3.0e9, STIFFEST]))
    ref = 0.1  # m/s
    out = track(fish, pid, pid_init(pid), None, 0.5, kind="pid", reference_args=ref)
    assert out["feasible"].all()
    fixed = track(fish, pid, pid_init(pid), None, 0.5, kind="pid", reference_args=ref, dt=DEFAULT_DT)
    assert not fixed["feasible"].any()  # the old fixed 1 ms default diverges for both
    soft = track(robots.mfac_fish(3), pid, pid_init(pid), None, 0.5, kind="pid", reference_args=ref)
    fixed = track(robots.mfac_fish(3), pid, pid_init(pid), None, 0.5, kind="pid", reference_args=ref, dt=DEFAULT_DT)
    assert soft["mae"] == fixed["mae"]


def test_a_search_step_is_a_maximum_so_a_stiff_fin_cannot_swim_a_spurious_speed():
    """The 3.10 case: a 5-segment fin of 0.68 cm x 1.04 cm segments at 2.5 GPa
    (fastest joint rate x 1 ms = 0.81) is unresolved at a fixed 1 ms and ~1-2 cm/s at every step
    that resolves it. What the fixed step returns depends on the CPU's rounding: on the machine
    that found it a bounded, spurious ~45 cm/s that no divergence test catches (the 3.10 DE found
    it in 2 of 40 runs), on another a divergence, flagged infeasible. ``max_dt`` (what the
    searches pass) swims it at the finer step and a softer fin at exactly ``max_dt``."""
    from fishjax.physics import irregular_fin

    n = 5
    fin = irregular_fin(jnp.full((2, n), 0.006841820199042559), jnp.full((2, n), 0.010419336147606373),
                        moduli=jnp.asarray([[2510224384.0] * (n - 1), [0.3e9] * (n - 1)]), min_aspect=0.0)
    fish = Fish(robots.chapter7_fish_body(), fin, Servo(rate_limit=2.47))  # the servo 3.10 ran on then
    ctrl = fj.Sinusoid(0.31327545642852783, 2.145016670227051)  # the 3.10 baseline's run-best genes
    swim = dict(duration=10.0, window_start=5.0)  # 3.10's
    with pytest.warns(RuntimeWarning, match="max_dt"):
        fixed = fj.evaluate(fish, ctrl, dt=1e-3, **swim)
    searched = fj.evaluate(fish, ctrl, max_dt=1e-3, **swim)
    fine = fj.evaluate(fish, ctrl, dt=1.25e-4, **swim)
    assert not fixed["feasible"][0] or fixed["speed"][0] > 5 * fine["speed"][0]  # never the fine swim
    assert searched["feasible"].all() and fine["feasible"].all()
    assert abs(searched["speed"][0] - fine["speed"][0]) < 0.05 * fine["speed"][0]
    assert searched["speed"][1] == fixed["speed"][1]  # the soft fin: exactly 1 ms


@pytest.mark.parametrize("n", [2, 5, 15])
def test_host_checks_on_numpy_give_the_traced_path_s_bits(n):
    """``validate.within`` and ``fin.joint_rates`` compute on NumPy for a concrete fin (no
    compile on the host path) and on JAX under ``jit``: the same bits, and the same members
    flagged (a NaN and a negative modulus among them)."""
    modulus = jnp.asarray(np.geomspace(1e6, 1e11, 12), jnp.float32)
    fin = jax.vmap(lambda e: rectangular_fin(0.08, 0.025, n, modulus=e))(modulus)
    with validate.unchecked():  # bad members on purpose
        bad = fin.replace(joint_stiffness=fin.joint_stiffness.at[3].set(jnp.nan).at[7].set(-1.0))
    for f in (fin, bad):
        host = validate.within(f, batch_last=False)
        assert isinstance(host, np.ndarray)
        np.testing.assert_array_equal(host, jax.jit(lambda f: validate.within(f, batch_last=False))(f))
    assert validate.within(bad, batch_last=False).tolist() == [i not in (3, 7) for i in range(12)]
    rates = fj.physics.joint_rates(fin)
    assert isinstance(rates, np.ndarray) and rates.dtype == np.float32
    np.testing.assert_array_equal(rates, jax.jit(fj.physics.joint_rates)(fin))


def test_a_fin_too_stiff_for_any_default_step_names_the_step_to_pass():
    fin = rectangular_fin(0.01, 0.003, 15, modulus=STIFFEST)  # needs 1/2048 of the default
    fish = Fish(robots.servo_prototype_body(), fin, Servo())
    with pytest.raises(validate.ParameterError, match=r"dt: .*too stiff.*pass dt=\S+ explicitly") as err:
        fj.evaluate(fish, SLOW, 0.5)
    assert str(err.value).count("\n") == 0 and "1/2048 of the default" in str(err.value)
    assert 2048 > 2 ** MAX_HALVINGS


# ------------------------------------------------------------------ 2. errors name what the user wrote


@pytest.mark.parametrize("bad", [float("nan"), -1e9])
def test_a_bad_modulus_is_named_with_its_range(bad):
    for build in (lambda: robots.servo_prototype(15, modulus=bad), lambda: rectangular_fin(0.08, 0.025, 3, modulus=bad)):
        with pytest.raises(validate.ParameterError, match=r"^modulus \(Pa\) must be finite and in \[0, inf\)"):
            build()


@pytest.mark.parametrize("eid, key, value, unit", [("3.5", "s_max", -0.018, "N m/rad"), ("3.2", "e_max_gpa", -1.0, "GPa"),
                                                   ("3.1", "e_max_gpa", 0.0, "GPa")])
def test_a_bad_gene_bound_setting_is_named_as_the_user_wrote_it(capsys, tmp_path, eid, key, value, unit):
    message = rf"setting '{key}' \({unit}\) must be finite and in \(0, inf\), got {value!r}"
    with pytest.raises(validate.ParameterError, match=message):
        experiments.run_experiment(eid, tmp_path / "py", quick=True, **{key: value})
    assert cli.main(["run", eid, "--quick", "--set", f"{key}={value}", "--out", str(tmp_path / "cli")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"setting '{key}'" in err and "gene 'value'" not in err


# ------------------------------------------------------------------ 3. same input, same answer


def test_a_fin_built_under_jit_gets_the_same_answer_on_the_first_and_the_cached_call():
    build = jax.jit(lambda e: robots.servo_prototype(3, modulus=e))  # a new function: the first call traces
    answers = []
    for modulus in (float("nan"), float("nan"), -1e9, 1.9e9, -1e9):
        fish = build(jnp.float32(modulus))  # a rebuilt jit output: never checked, first call or cached
        answers.append(bool(fj.evaluate(fish, SLOW, 0.2)["feasible"]))
    assert answers == [False, False, False, True, False]
    grad = jax.jit(jax.grad(lambda fish: -jnp.sum(fish.fin.joint_stiffness) - fish.body.surge_mass))
    for _ in range(2):  # a cotangent fish holds negative "masses": fine on the cached call too
        assert float(grad(robots.servo_prototype(3)).body.surge_mass) == -1.0
    with pytest.raises(validate.ParameterError, match="surge_mass"):  # a user's construction is still checked
        Body(**{**{k: 1.0 for k in Body._limits}, "surge_mass": -1.0})


# ------------------------------------------------------------------ 4. value_and_grad, with or without aux


def test_value_and_grad_takes_a_metric_with_or_without_aux():
    build = gradients.prototype_sinusoid(1)
    kw = dict(duration=0.2, dt=5e-3, window_start=0.0)
    plain = gradients.metric_fn("speed", **kw)  # no has_aux: the value is NaN where infeasible
    without = jax.jit(gradients.value_and_grad(lambda th: plain(*build(th))))
    value, grads, ok = without({"amplitude": jnp.float32(0.5)})
    assert bool(ok) and np.isfinite(float(grads["amplitude"])) and float(grads["amplitude"]) != 0.0
    np.testing.assert_allclose(float(value), float(fj.evaluate(*build({"amplitude": 0.5}), **kw)["speed"]), rtol=1e-5)
    nan = without({"amplitude": jnp.float32(jnp.nan)})  # out of range: flagged, NaN value and gradient
    assert not bool(nan[2]) and np.isnan(float(nan[0])) and np.isnan(float(nan[1]["amplitude"]))
    # the two forms agree (the has_aux one on a cheap function: test_gradients.py differentiates swims with it)
    metric = lambda th: jnp.sin(th["a"]) * th["a"]
    forms = [gradients.value_and_grad(f)({"a": jnp.float32(0.7)})
             for f in (metric, lambda th: (metric(th), dict(feasible=jnp.isfinite(metric(th)))))]
    assert [(float(v), float(g["a"]), bool(k)) for v, g, k in forms[:1]] * 2 == \
        [(float(v), float(g["a"]), bool(k)) for v, g, k in forms]
    with pytest.raises(validate.ParameterTypeError, match=r"has_aux=True.*got an array of shape \(2,\)") as err:
        gradients.value_and_grad(lambda th: jnp.stack([th["a"]] * 2))({"a": jnp.float32(0.7)})
    assert str(err.value).count("\n") == 0


# ------------------------------------------------------------------ 5. negative amplitudes


def test_a_negative_amplitude_is_the_phase_flip_and_swims_the_mirror_image():
    f = 0.9
    t = jnp.linspace(0.0, 3.0, 61)
    neg, pos = fj.Sinusoid(-0.52, f), fj.Sinusoid(0.52, f)
    np.testing.assert_allclose(neg.command(t, None), 0.52 * jnp.sin(2 * jnp.pi * f * t + jnp.pi), atol=1e-5)
    np.testing.assert_allclose(neg.command(t, None), pos.command(t + 0.5 / f, None), atol=1e-5)
    m = fj.evaluate(robots.servo_prototype(3), fj.Sinusoid(jnp.asarray([-0.52, 0.52]), f), 0.5)
    assert m["feasible"].all()
    np.testing.assert_allclose(m["speed"][0], m["speed"][1], rtol=1e-6)
    np.testing.assert_allclose(m["record"]["x"][0], m["record"]["x"][1], rtol=1e-6, atol=1e-9)
    for key in ("y", "psi", "hinge"):
        np.testing.assert_allclose(m["record"][key][0], -m["record"][key][1], rtol=1e-6, atol=1e-9)
