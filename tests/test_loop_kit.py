"""The pieces every loop is built from: ``loops.clock.Clock``, ``loops.guard``, the closed-loop
controllers of ``control.closed_loop`` and the actuator interface of ``articulated.dynamics``."""
import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import fishjax as fj
from fishjax import struct, validate
from fishjax.control import closed_loop
from fishjax.control.pid import PIDParams, pid_init
from fishjax.loops import guard
from fishjax.loops.clock import Clock
from fishjax.physics.model import Fish


def test_one_clock_for_every_loop():
    c = Clock.create(1.0, 1e-3, 0.05, window_start=0.25)
    assert (c.n_records, c.per_record, c.start_step, c.n_steps) == (20, 50, 250, 1000)
    assert c.window == pytest.approx(0.75)
    leaves = c.leaves((3,), jnp.float32)
    assert leaves.per_record.dtype == jnp.int32 and leaves.dt.dtype == jnp.float32 and leaves.dt.shape == (3,)
    assert Clock.create(2.0, 0.02, n_records=4, window_start=0.0).per_record == 25
    with pytest.raises(ValueError, match="record_dt"):
        Clock.create(1.0, 1e-3, 0.0015)
    with pytest.raises(validate.ParameterError, match="n_samples"):
        Clock.create(1.0, 0.1, n_records=3)


def test_the_guard_passes_a_peak_at_its_limit_and_rejects_one_past_it():
    speed = jnp.array([guard.FISH.speed, guard.FISH.speed * 1.001, 0.1, 0.1])
    rate = jnp.array([0.0, 0.0, 0.0, jnp.nan])
    ok = guard.feasible([jnp.zeros((3, 4))], speed, jnp.nan_to_num(rate), guard.FISH, (), )
    np.testing.assert_array_equal(ok, [True, False, True, True])
    ok = guard.feasible([jnp.stack([jnp.zeros(4), rate])], speed, jnp.zeros(4), guard.FISH, ())
    np.testing.assert_array_equal(ok, [True, False, True, False])


@struct.dataclass
class BangParams:
    low: float = 0.5  # Hz
    high: float = 2.0  # Hz


@dataclasses.dataclass(frozen=True)
class BangBang:
    """A two-level frequency: high below the reference, low above it."""

    def init(self, params):
        return jnp.zeros(())

    def step(self, params, state, measurement, reference, dt):
        return jnp.where(reference > measurement, params.high, params.low), state


def test_a_new_controller_is_an_object_and_one_registration(monkeypatch):
    fish = fj.robots.mfac_fish(2)
    p = BangParams()
    runs = {b: fj.track(fish, p, BangBang().init(p), kind=BangBang(), reference_args=0.1, duration=0.4, backend=b)
            for b in ("jax", "cpu-kernel")}
    assert runs["jax"]["feasible"] and set(np.unique(runs["jax"]["record"]["u"])) <= {0.5, 2.0}
    np.testing.assert_allclose(runs["cpu-kernel"]["mae"], runs["jax"]["mae"], rtol=1e-4)
    monkeypatch.setitem(closed_loop.CONTROLLERS[1], "bang", BangBang())
    by_name = fj.track(fish, p, BangBang().init(p), kind="bang", reference_args=0.1, duration=0.4, backend="jax")
    np.testing.assert_array_equal(by_name["mae"], runs["jax"]["mae"])
    with pytest.raises(ValueError, match="kind must be"):
        fj.track(fish, p, BangBang().init(p), kind="bangbang", duration=0.4)


def test_the_kind_names_are_the_controller_objects():
    fish = fj.robots.mfac_fish(2)
    pp = PIDParams.create(k_p=10.0, k_i=2.0, t_s=0.02)
    a = fj.track(fish, pp, pid_init(pp), kind="pid", reference_args=0.1, duration=0.4, backend="jax")
    b = fj.track(fish, pp, pid_init(pp), kind=closed_loop.PID(), reference_args=0.1, duration=0.4, backend="jax")
    np.testing.assert_array_equal(a["record"]["u"], b["record"]["u"])


@struct.dataclass
class Spring:
    """A torque-driven hinge: torque = gain * command - stiffness * phi0 (N m)."""

    gain: float = 1e-3  # N m per unit command
    stiffness: float = 1e-4  # N m/rad
    rotor_inertia: float = 0.0  # kg m^2
    torque_driven = True

    def hinge_torque(self, command, phi0, dphi0, free_acc, per_torque, xp):
        return self.gain * command - self.stiffness * phi0


def test_a_new_actuator_is_one_class():
    fish = fj.robots.mfac_fish(2)
    spring = Fish(fish.body, fish.fin, Spring())
    out = fj.evaluate(spring, fj.Sinusoid(amplitude=1.0, frequency=2.0, bias=0.0), 0.4, dt=5e-4, backend="jax")
    assert out["feasible"] and out["speed"] > 0
    with pytest.raises(TypeError, match="actuator"):
        Fish(fish.body, fish.fin, object())
