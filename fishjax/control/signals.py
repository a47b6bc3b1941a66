"""Open-loop fin commands: sinusoid (eq. 3.4), Matsuoka neural oscillator (model-notes §4) and
the pulse-width-ratio square wave of the electromagnetic actuator (chapter 5.1.5).

A controller is a pytree with ``init_state()``, ``state_derivative(t, state)`` and
``command(t, state)`` (base-hinge angle, rad, for a servo; coil voltage, V, for the
electromagnetic actuator). States are laid out components first,
batch last (shape (k, *batch)), like the fish state. Its state is integrated with the fish by the
same fixed-step scheme, so an oscillator with dynamics is just more ODE state.
"""
from __future__ import annotations

import math
from typing import Protocol

import jax
import jax.numpy as jnp
from jax.typing import ArrayLike

from .. import struct, validate
from ..validate import angular_frequency_meant, degrees_meant, nonnegative, positive, real

#: rad: a command angle past 720 degrees (4 pi rad) was most likely given in degrees. Any
#: amplitude past the servo's angle limit (at most pi/2) only saturates the servo, so a
#: larger one is valid, and chapter 3's genes use it on purpose: amplitude and bias reach
#: 720 degrees (experiments/chapter3). Nothing the dissertation uses goes past that, while a
#: value written in degrees goes past it from 13 degrees up (``amplitude=30``: 1719 degrees).
ANGLE = degrees_meant(4.0 * math.pi)
#: Hz: a tail-beat or coil frequency past 50 Hz was most likely an angular frequency
#: (rad/s). Fish beat their tails at up to about 20-25 Hz (small fish; chapter 3's gene
#: reaches 20 Hz, chapter 5's 5 Hz), the servo's 5 and 10 ms loops pass little past ~30 Hz,
#: and ``fishjax.robots`` treats joints resonating past 50 Hz as rigid; 2 pi f passes 50
#: from f = 8 Hz up.
FREQUENCY = angular_frequency_meant(50.0)


class Controller(Protocol):
    """What ``fishjax.evaluate`` / ``simulate`` drive a fish with (module docstring): a
    pytree with its ODE state (``[k, *batch]``) and its command (rad for a servo, V for the
    electromagnetic actuator) at time ``t`` (s)."""

    def init_state(self) -> jax.Array: ...

    def state_derivative(self, t: jax.typing.ArrayLike, state: jax.Array) -> jax.Array: ...

    def command(self, t: jax.typing.ArrayLike, state: jax.Array) -> jax.Array: ...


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

    Implausible values (accepted with a ``UserWarning`` naming the fix): ``|amplitude|`` or
    ``|bias|`` past 720 degrees (4 pi rad; :data:`ANGLE`: most likely degrees, pass
    ``fishjax.units.deg(30)``), frequency past 50 Hz (:data:`FREQUENCY`: most likely rad/s).
    """

    _limits = dict(amplitude=real("rad"), frequency=nonnegative("Hz"), bias=real("rad"))
    _plausible = dict(amplitude=ANGLE, frequency=FREQUENCY, bias=ANGLE)

    amplitude: ArrayLike
    frequency: ArrayLike
    bias: ArrayLike = 0.0

    def __post_init__(self):
        validate.check_fields(self, self._limits, self._plausible)

    def init_state(self) -> jax.Array:
        return jnp.zeros((0,))

    def state_derivative(self, t: jax.typing.ArrayLike, state: jax.Array) -> jax.Array:
        return state

    def command(self, t: jax.typing.ArrayLike, state: jax.Array) -> jax.Array:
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
    gain mirrors the command). All finite. A ``|gain|`` past 4 pi rad per unit (720 degrees,
    :data:`ANGLE`; chapter 3 uses 1) is accepted with a ``UserWarning``: most likely
    degrees per unit, pass ``fishjax.units.deg(gain)``.
    """

    _limits = dict(a=nonnegative("-"), b=nonnegative("-"), c=nonnegative("-"), tau=positive("s"),
                   T=positive("s"), gain=real("rad"))
    _plausible = dict(gain=ANGLE)

    a: float  # mutual inhibition, -
    b: float  # adaptation, -
    c: float  # tonic input, -
    tau: float  # rising time constant, s
    T: float  # adaptation time constant, s
    gain: ArrayLike = 1.0  # rad per unit output

    def __post_init__(self):
        validate.check_fields(self, self._limits, self._plausible)

    def init_state(self) -> jax.Array:
        return jnp.array([0.1, 0.0, 0.0, 0.0])

    def state_derivative(self, t: jax.typing.ArrayLike, state: jax.Array) -> jax.Array:
        x1, x2, v1, v2 = state[0], state[1], state[2], state[3]
        y1, y2 = jnp.maximum(x1, 0.0), jnp.maximum(x2, 0.0)
        dx1 = (self.c - x1 - self.a * y2 - self.b * v1) / self.tau
        dx2 = (self.c - x2 - self.a * y1 - self.b * v2) / self.tau
        dv1 = (y1 - v1) / self.T
        dv2 = (y2 - v2) / self.T
        return jnp.stack([dx1, dx2, dv1, dv2])

    def command(self, t: jax.typing.ArrayLike, state: jax.Array) -> jax.Array:
        return self.gain * (jnp.maximum(state[0], 0.0) - jnp.maximum(state[1], 0.0))


@struct.dataclass
class PWRSquareWave:
    """Three-level coil drive of the electromagnetic fish (chapter 5.1.5, Fig. 5.5), V.

    Each period 1/frequency starts with +voltage for ``pwr / (2 frequency)`` s, then 0 V
    until half the period, then -voltage for the same time, then 0 V: PWR is the fraction
    of the time the coil is driven (0: constant 0 V; 1: a full square wave). Drives an
    ``ElectromagneticActuator``, whose mean electrical power is P_max x PWR (eq. 5.3).

    Valid ranges (checked on construction): frequency > 0 Hz (it sets the period);
    pwr in [0, 1]; voltage >= 0 V. All finite. A frequency past 50 Hz (:data:`FREQUENCY`;
    chapter 5's gene reaches 5 Hz, and a stroke takes about 50 ms) is accepted with a
    ``UserWarning``: most likely rad/s.
    """

    _limits = dict(frequency=positive("Hz"), pwr=nonnegative("-", 1.0), voltage=nonnegative("V"))
    _plausible = dict(frequency=FREQUENCY)

    frequency: ArrayLike  # Hz
    pwr: ArrayLike  # pulse-width ratio, -, in [0, 1]
    voltage: float = 3.3  # V (section 5.1.5)

    def __post_init__(self):
        validate.check_fields(self, self._limits, self._plausible)

    def init_state(self) -> jax.Array:
        return jnp.zeros((0,))

    def state_derivative(self, t: jax.typing.ArrayLike, state: jax.Array) -> jax.Array:
        return state

    def command(self, t: jax.typing.ArrayLike, state: jax.Array) -> jax.Array:
        phase = jnp.mod(self.frequency * t, 1.0)  # cycles
        second_half = phase >= 0.5
        on = (phase - 0.5 * second_half) < 0.5 * self.pwr
        return jnp.where(on, jnp.where(second_half, -self.voltage, self.voltage), 0.0)
