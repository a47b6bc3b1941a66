"""The calibrated constants (``fishjax.readings.CALIBRATED``) give the numbers they were fitted
on, by the rules of scripts/calibrate.py: a constant left behind by a model change fails here."""
import pytest

from fishjax import readings
from fishjax.reproduce import calibrate

# EM: the Best Speed design's speed is not monotone in C_D (docs/model.md), hence 5 %
TOLERANCE = dict(prototype_drag=0.02, rotor_inertia=0.03, electromagnetic_drag=0.05, mfac_drag=0.02,
                 chapter7_drag=0.02, max_power_mw=0.01)


@pytest.mark.parametrize("name", list(calibrate.FITS))
def test_each_default_gives_its_target(name):
    measure, target, _ = calibrate.FITS[name]
    value = readings.CALIBRATED[name]
    if target is None:  # a rule, not a fit: the constant is the measurement
        assert value == pytest.approx(measure(), rel=TOLERANCE[name])
    else:
        assert measure(value) == pytest.approx(target, rel=TOLERANCE[name])


def test_a_fit_moves_with_its_reading():
    """The rule's MAX_POWER rises with the servo limit it is read at (a faster sinusoid at the
    same amplitude), faster than the frequency itself (measured: ~f^1.8 below the primary 1.79
    rad/s, ~f^3.5 above it, toward the fin's resonance)."""
    powers = []
    rates = (1.43, 1.79, 2.15)
    for rate in rates:
        with readings.use(servo_rate_limit=rate):
            powers.append(calibrate.max_power_mw())
    assert powers[0] < rates[0] / rates[1] * powers[1] and powers[2] > rates[2] / rates[1] * powers[1], powers
