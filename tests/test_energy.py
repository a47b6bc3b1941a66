"""The fish's energy budget and the passivity of the reactive (water) forces.

shaft work = change of (kinetic + spring) energy + joint damping loss + work done on the
water (+ body drag loss): the articulated-body recursion, the diagnostics' powers and the
energies below are written independently, so the budget closing is a real check. The
water's work on the fin can never exceed what its added mass gives back: the fin puts
``dE_added/dt + m v_perp^2 |v_par| / 2`` into the water (docs/model.md, "Passivity"), so
the integral of ``water_power`` from rest is at least the added kinetic energy at the end,
for every design of a random box over the chapter-3/4/5/7 gene ranges. The text's reading
(``Fin.energy_consistent = 0``) fails that for some chapter-4 designs, which shows the test
can fail.
"""
from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fishjax import robots
from fishjax.control.signals import Sinusoid
from fishjax.experiments.chapter4.e4_1 import TABLE_4_1, make_fish
from fishjax.experiments.chapter5.e5_1 import TABLE_5_1, design
from fishjax.loops.batch import batch_last, broadcast_batch
from fishjax.physics.articulated import dynamics
from fishjax.physics.model import ElectromagneticActuator, Fish, velocity_terms
from fishjax.units import CM, DEG, GPA

DESIGNS = 64  # per chapter: 4 x 64 = 256


def energies(fish, q, qd):
    """(mechanical energy: body Kirchhoff + fin material + rotor kinetic + spring, J;
    added kinetic energy of the fin's water, J), batch-last state."""
    T = velocity_terms(fish, q, qd, jnp)
    body = fish.body
    u, v = T.cp * qd[0] + T.sp * qd[1], -T.sp * qd[0] + T.cp * qd[1]
    mech = 0.5 * (body.surge_mass * u**2 + body.sway_mass * v**2 + body.yaw_inertia * qd[2] ** 2)
    added = 0.0
    for i in range(T.N):
        vt = T.Vx[i] * T.tx[i] + T.Vy[i] * T.ty[i]
        vn = T.Vx[i] * T.nx[i] + T.Vy[i] * T.ny[i]
        w, L = T.omega[i], T.L[i]
        normal = L * vn**2 + 2.0 * vn * w * T.l2[i] + w * w * T.l3[i]  # integral of (vn + w s)^2
        mech = mech + 0.5 * T.mu[i] * (L * vt**2 + normal)
        added = added + 0.5 * T.m_w[i] * normal
    if isinstance(fish.actuator, ElectromagneticActuator):
        mech = mech + 0.5 * fish.actuator.rotor_inertia * T.omega[0] ** 2
    for k in range(T.N - 1):
        mech = mech + 0.5 * fish.fin.joint_stiffness[k] * q[4 + k] ** 2
    return mech, added


def budget(fish, controller, duration, dt):
    """Integrate from rest (RK4; trapezoidal power integrals). Leaves batch-first.
    Returns NumPy arrays: shaft work, water work (fin -> water), damping loss, drag loss
    (J) and the final mechanical and added energies (J)."""
    (fish, controller), _, _ = broadcast_batch(fish, controller)
    fish, controller = batch_last(fish), batch_last(controller)
    works, mech, added = (np.asarray(a, np.float64) for a in _budget(fish, controller, int(round(duration / dt)), dt))
    shaft, water, damp = works
    drag = shaft - water - damp - mech  # the budget's remainder: the body's drag, lift and yaw-drag loss
    return dict(shaft=shaft, water=water, damp=damp, drag=drag, mech=mech, added=added)


@functools.partial(jax.jit, static_argnums=(2, 3))
def _budget(fish, controller, steps, dt):
    """(works [3, batch], mech, added) of ``budget``; the fish and controller are arguments,
    not constants folded into the program."""
    N = fish.fin.segment_length.shape[0]
    batch = fish.fin.segment_length.shape[1:]

    def rhs(t, y):
        q, qd = y
        qdd, aux = dynamics(fish, q, qd, controller.command(t, None), jnp)
        return (qd, qdd), aux

    def powers(t, y):
        q, qd = y
        (_, _), aux = rhs(t, y)
        damp = sum(fish.fin.joint_damping[k] * qd[4 + k] ** 2 for k in range(N - 1))
        mech, added = energies(fish, q, qd)
        return jnp.stack([aux["actuator_power"], aux["water_power"], damp + 0.0 * mech])

    def step(y, k):
        t = k * dt
        k1, _ = rhs(t, y)
        k2, _ = rhs(t + dt / 2, jax.tree.map(lambda a, b: a + dt / 2 * b, y, k1))
        k3, _ = rhs(t + dt / 2, jax.tree.map(lambda a, b: a + dt / 2 * b, y, k2))
        k4, _ = rhs(t + dt, jax.tree.map(lambda a, b: a + dt * b, y, k3))
        y1 = jax.tree.map(lambda a, b1, b2, b3, b4: a + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4), y, k1, k2, k3, k4)
        return y1, 0.5 * dt * (powers(t, y) + powers(t + dt, y1))

    y0 = (jnp.zeros((3 + N,) + batch), jnp.zeros((3 + N,) + batch))
    y, works = jax.lax.scan(step, y0, jnp.arange(steps))
    mech, added = energies(fish, *y)
    return works.sum(0), mech, added


def box(chapter, key, n=DESIGNS):
    """(fish, controller) for ``n`` random designs over a chapter's gene ranges (batch-first)."""
    if chapter == 4:
        p = TABLE_4_1.decode(jax.random.uniform(key, (n, TABLE_4_1.size)))
        return make_fish(p, 3), Sinusoid(amplitude=p["amplitude"], frequency=p["frequency"])
    if chapter == 5:
        return design(TABLE_5_1.decode(jax.random.uniform(key, (n, TABLE_5_1.size))))
    k1, k2, k3, k4 = jax.random.split(key, 4)
    amp = jax.random.uniform(k1, (n,), minval=5 * DEG, maxval=55 * DEG)
    freq = jax.random.uniform(k2, (n,), minval=0.5, maxval=3.0)
    modulus = jax.random.uniform(k3, (n,), minval=0.1 * GPA, maxval=5.0 * GPA)
    if chapter == 3:  # the servo prototype's 8.0 x 2.5 cm fin over section 3.2.1's moduli
        fish = jax.vmap(lambda e: robots.servo_prototype(3, modulus=e))(modulus)
        return fish, Sinusoid(amplitude=amp, frequency=freq)
    length, depth = jax.random.uniform(k4, (2, n), minval=jnp.array([[2.0 * CM], [0.5 * CM]]),
                                       maxval=jnp.array([[9.0 * CM], [3.0 * CM]]))
    fish = jax.vmap(lambda l, d, e: robots.chapter7_fish(l, d, e))(length, depth, modulus)
    return fish, Sinusoid(amplitude=amp, frequency=freq)


def with_reading(fish, energy_consistent):
    return dataclasses.replace(fish, fin=dataclasses.replace(fish.fin, energy_consistent=energy_consistent))


@pytest.mark.parametrize("chapter", [3, 4, 5, 7])
def test_water_never_returns_more_than_the_added_mass_holds(chapter):
    """For every design, work into the water from rest >= the added kinetic energy at the
    end (up to the integrator's accuracy, 1e-4 of the shaft work), and the budget closes."""
    fish, ctrl = box(chapter, jax.random.PRNGKey(chapter))
    b = budget(with_reading(fish, 1.0), ctrl, duration=2.0, dt=2.5e-4)
    scale = np.abs(b["shaft"]) + 1e-12
    assert np.all(np.isfinite(b["shaft"]))
    assert np.all(b["water"] - b["added"] >= -1e-4 * scale), np.min((b["water"] - b["added"]) / scale)
    assert np.all(b["damp"] >= 0)
    if chapter != 5:  # the coil's hard stop is not smooth: RK4 at 0.25 ms misses up to 27 % of a
        # 0.2 mW design's budget (5 % at 0.1 ms), so its remainder is no measure of drag
        assert np.all(b["drag"] >= -1e-4 * scale), np.min(b["drag"] / scale)  # drag only takes energy


def test_the_text_reading_draws_energy_from_still_water():
    """Eqs. 3.1-3.2 as written: the same check fails for some chapter-4 designs (long,
    flexible, lightly damped fins), so the check above can fail."""
    fish, ctrl = box(4, jax.random.PRNGKey(4))
    b = budget(with_reading(fish, 0.0), ctrl, duration=2.0, dt=2.5e-4)
    gain = (b["added"] - b["water"]) / (np.abs(b["shaft"]) + 1e-12)
    assert np.sum(gain > 1e-2) >= 1


def test_without_water_and_damping_energy_is_conserved():
    """Water (density -> 0), drag and damping off: the shaft's work is the change of
    mechanical energy to the integrator's accuracy; with damping on, energy minus shaft
    work only falls (the loss is the damping's)."""
    fish = robots.servo_prototype(3, modulus=1.0 * GPA)
    body = dataclasses.replace(fish.body, water_density=1e-9, drag_coefficient=0.0, lift_coefficient=0.0,
                               yaw_drag=0.0)
    fin = dataclasses.replace(fish.fin, density=1250.0)
    dry = Fish(body, dataclasses.replace(fin, joint_damping=0.0 * fin.joint_damping), fish.actuator)
    wet_free = jax.tree.map(lambda x: jnp.asarray(x)[None], (dry, Sinusoid(amplitude=0.4, frequency=1.5)))
    b = budget(*wet_free, duration=1.5, dt=2.5e-4)
    # float32 rounding over 6,000 steps (it grows as dt falls: 2.1e-5 at 2.5e-4 s, 3.3e-5 at 1.25e-4 s)
    assert abs(b["shaft"][0] - b["mech"][0]) <= 3e-5 * np.abs(b["shaft"][0])
    damped = Fish(body, dataclasses.replace(fin, joint_damping=fin.joint_damping + 2e-4), fish.actuator)
    b = budget(*jax.tree.map(lambda x: jnp.asarray(x)[None], (damped, Sinusoid(amplitude=0.4, frequency=1.5))),
               duration=1.5, dt=2.5e-4)
    assert b["damp"][0] > 1e-3 * b["shaft"][0]
    assert abs(b["shaft"][0] - b["mech"][0] - b["damp"][0]) <= 2e-4 * np.abs(b["shaft"][0])  # float32
