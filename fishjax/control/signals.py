"""Open-loop fin commands: sinusoid (eq. 3.4), Matsuoka neural oscillator (model-notes §4) and
the pulse-width-ratio square wave of the electromagnetic actuator (chapter 5.1.5).

A controller is a pytree with ``init_state()``, ``state_derivative(t, state)`` and
``command(t, state)`` (base-hinge angle, rad, for a servo; coil voltage, V, for the
electromagnetic actuator). States are laid out components first,
batch last (shape (k, *batch)), like the fish state. Its state is integrated with the fish by the
same fixed-step scheme, so an oscillator with dynamics is just more ODE state.
"""
from __future__ import annotations

import jax.numpy as jnp

from .. import struct, validate
from ..validate import nonnegative, positive, real


@struct.dataclass
class Sinusoid:
    """theta(t) = amplitude sin(2 pi frequency t) + bias (eq. 3.4). rad, Hz, rad.

    Valid ranges (checked on construction): amplitude and bias any finite rad; frequency
    >= 0 Hz (0: the constant command ``bias``). A negative amplitude is accepted, as a
    phase flip: ``-A sin(w t) = A sin(w t + pi)``, the same wave half a period later; with
    ``bias = 0`` a swim from rest is the mirror image of the ``+A`` swim (y, heading and fin
    angles negated, the same speed). Accepted rather than refused because eq. 3.4 is
    defined for it and a gradient step (``fishjax.gradients``) may cross 0. The servo clips
    the command to its angle limit, so a large amplitude saturates (chapter 3's genes reach
    720 degrees).
    """

    _limits = dict(amplitude=real("rad"), frequency=nonnegative("Hz"), bias=real("rad"))

    amplitude: float
    frequency: float
    bias: float = 0.0

    def __post_init__(self):
        validate.check_fields(self, self._limits)

    def init_state(self):
        return jnp.zeros((0,))

    def state_derivative(self, t, state):
        return state

    def command(self, t, state):
        return self.amplitude * jnp.sin(2 * jnp.pi * self.frequency * t) + self.bias


@struct.dataclass
class Matsuoka:
    """Two mutually inhibiting neurons (Matsuoka 1985; chapter 3.1.2).

    tau x1' = c - x1 - a y2 - b v1,  T v1' = y1 - v1,  y = max(0, x), and symmetrically
    for neuron 2; the command is ``gain * (y1 - y2)`` rad. It oscillates for
    1 + tau/T < a < 1 + b. Time constants in s. The state starts at x1 = 0.1 so the
    symmetric equilibrium is left (chapter 3: the MNO has a start-up transient).

    Valid ranges (checked on construction): a, b, c >= 0 (inhibition, adaptation and
    tonic input are non-negative in Matsuoka's model; c = 0 is the silent oscillator);
    tau, T > 0 s (they divide the derivatives); gain any finite rad per unit (a negative
    gain mirrors the command). All finite.
    """

    _limits = dict(a=nonnegative("-"), b=nonnegative("-"), c=nonnegative("-"), tau=positive("s"),
                   T=positive("s"), gain=real("rad"))

    a: float  # mutual inhibition, -
    b: float  # adaptation, -
    c: float  # tonic input, -
    tau: float  # rising time constant, s
    T: float  # adaptation time constant, s
    gain: float = 1.0  # rad per unit output

    def __post_init__(self):
        validate.check_fields(self, self._limits)

    def init_state(self):
        return jnp.array([0.1, 0.0, 0.0, 0.0])

    def state_derivative(self, t, state):
        x1, x2, v1, v2 = state[0], state[1], state[2], state[3]
        y1, y2 = jnp.maximum(x1, 0.0), jnp.maximum(x2, 0.0)
        dx1 = (self.c - x1 - self.a * y2 - self.b * v1) / self.tau
        dx2 = (self.c - x2 - self.a * y1 - self.b * v2) / self.tau
        dv1 = (y1 - v1) / self.T
        dv2 = (y2 - v2) / self.T
        return jnp.stack([dx1, dx2, dv1, dv2])

    def command(self, t, state):
        return self.gain * (jnp.maximum(state[0], 0.0) - jnp.maximum(state[1], 0.0))


@struct.dataclass
class PWRSquareWave:
    """Three-level coil drive of the electromagnetic fish (chapter 5.1.5, Fig. 5.5), V.

    Each period 1/frequency starts with +voltage for ``pwr / (2 frequency)`` s, then 0 V
    until half the period, then -voltage for the same time, then 0 V: PWR is the fraction
    of the time the coil is driven (0: constant 0 V; 1: a full square wave). Drives an
    ``ElectromagneticActuator``, whose mean electrical power is P_max x PWR (eq. 5.3).

    Valid ranges (checked on construction): frequency > 0 Hz (it sets the period);
    pwr in [0, 1]; voltage >= 0 V. All finite.
    """

    _limits = dict(frequency=positive("Hz"), pwr=nonnegative("-", 1.0), voltage=nonnegative("V"))

    frequency: float  # Hz
    pwr: float  # pulse-width ratio, -, in [0, 1]
    voltage: float = 3.3  # V (section 5.1.5)

    def __post_init__(self):
        validate.check_fields(self, self._limits)

    def init_state(self):
        return jnp.zeros((0,))

    def state_derivative(self, t, state):
        return state

    def command(self, t, state):
        phase = jnp.mod(self.frequency * t, 1.0)  # cycles
        second_half = phase >= 0.5
        on = (phase - 0.5 * second_half) < 0.5 * self.pwr
        return jnp.where(on, jnp.where(second_half, -self.voltage, self.voltage), 0.0)
