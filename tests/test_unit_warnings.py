"""An angle or frequency that is valid but implausible in its unit warns (UserWarning naming
the parameter, value, unit and fix); a plausible one, a traced one under jit and a batch of
plausible ones stay silent; nothing changes the value. Hard-limited angles (the servo's)
already raise, and say when the value would fit in degrees."""
import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import fishjax as fj
from fishjax import units, validate
from fishjax.control import signals


@pytest.fixture(autouse=True)
def _every_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        yield


def _silent(build):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning fails the test
        return build()


def test_degrees_given_as_radians_warn():
    with pytest.warns(UserWarning) as rec:
        s = fj.Sinusoid(amplitude=30, frequency=1.0)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "Sinusoid.amplitude" in msg and "(rad)" in msg and "= 30 " in msg and "fishjax.units.deg(30)" in msg
    assert rec[0].filename == __file__  # points at the caller's line
    assert s.amplitude == 30  # accepted unchanged
    with pytest.warns(UserWarning, match=r"Sinusoid\.bias .*fishjax\.units\.deg\(-40\)"):
        fj.Sinusoid(0.5, 1.0, bias=-40.0)
    with pytest.warns(UserWarning, match=r"Matsuoka\.gain .*fishjax\.units\.deg\(30\)"):
        fj.Matsuoka(a=2.5, b=2.5, c=1.0, tau=0.1, T=0.2, gain=30.0)
    with pytest.warns(UserWarning, match=r"Sinusoid\.amplitude"):
        fj.Sinusoid(0.5, 1.0).replace(amplitude=45)


def test_angular_frequency_given_as_hertz_warns():
    with pytest.warns(UserWarning, match=r"Sinusoid\.frequency \(Hz\) = 60 .*rad/s.*60 / \(2 \* math\.pi\)"):
        fj.Sinusoid(0.5, 60)
    with pytest.warns(UserWarning, match=r"PWRSquareWave\.frequency \(Hz\) = 100"):
        fj.PWRSquareWave(100.0, 0.5)


def test_plausible_values_are_silent():
    _silent(lambda: fj.Sinusoid(amplitude=units.deg(30), frequency=0.9))
    _silent(lambda: fj.Sinusoid(amplitude=-units.deg(90), frequency=20.0, bias=units.deg(720)))
    _silent(lambda: fj.PWRSquareWave(5.0, 0.4))
    _silent(lambda: fj.Matsuoka(a=2.5, b=2.5, c=1.0, tau=0.1, T=0.2, gain=1.0))
    # chapter 3's genes at the top of their range, in float32 (float32(4 pi) > 4 pi)
    amp = jnp.linspace(0.0, units.deg(720.0), 64, dtype=jnp.float32)
    s = _silent(lambda: fj.Sinusoid(amplitude=amp, frequency=jnp.full(64, 20.0, jnp.float32), bias=amp))
    np.testing.assert_array_equal(s.amplitude, amp)


def test_a_batch_warns_for_its_implausible_member():
    amp = np.full(8, 0.5)
    amp[5] = 25.0
    with pytest.warns(UserWarning, match=r"25\.0 at index \[5\] of an array of shape \(8,\).*deg\(25\)"):
        fj.Sinusoid(amplitude=amp, frequency=1.0)


def test_silent_under_jit_and_results_unchanged():
    def command(a, f):
        s = fj.Sinusoid(a, f)
        return s.command(0.1, s.init_state())

    out = _silent(lambda: jax.jit(command)(30.0, 60.0))  # traced: nothing to look at
    assert float(out) == pytest.approx(30.0 * math.sin(2 * math.pi * 60.0 * 0.1), abs=1e-3)
    _silent(lambda: jax.vmap(command)(jnp.full(4, 30.0), jnp.full(4, 60.0)))
    _silent(lambda: jax.jit(lambda s: s.command(0.1, s.init_state()))(fj.Sinusoid(0.5, 1.0)))


def test_hard_limited_angles_hint_degrees():
    with pytest.raises(validate.ParameterError, match=r"Servo\.angle_limit .*got 55 \(in degrees\? pass "
                                                      r"fishjax\.units\.deg\(55\)\)"):
        fj.Servo(angle_limit=55)
    with pytest.raises(validate.ParameterError) as err:
        fj.Servo(angle_limit=500.0)  # not an angle in degrees either: no hint
    assert "degrees" not in str(err.value)


def test_thresholds_and_helper():
    assert signals.ANGLE.limit == pytest.approx(units.deg(720.0))
    assert signals.FREQUENCY.limit == 50.0
    assert not validate.warn_implausible("x", jnp.zeros(3), "rad", signals.ANGLE)
    assert not validate.warn_implausible("x", jax.ShapeDtypeStruct((3,), jnp.float32), "rad", signals.ANGLE)
    with pytest.warns(UserWarning, match=r"^x \(rad\) = -20 "):
        assert validate.warn_implausible("x", -20, "rad", signals.ANGLE)
