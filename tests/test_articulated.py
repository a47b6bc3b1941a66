"""The O(N) articulated-body right-hand side (``articulated.dynamics``) against the dense
mass-matrix oracle (tests/dense_oracle.py), its form (elementwise jaxpr, O(N) size), and
momentum balance in a vacuum."""
from collections import Counter

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from dense_oracle import dense_dynamics

from fishjax import robots
from fishjax.loops.batch import broadcast_batch
from fishjax.physics.articulated import dynamics
from fishjax.physics.fin import FIN_DENSITY, irregular_fin, rectangular_fin, segment_fin
from fishjax.physics.model import Body, ElectromagneticActuator, Fish, Servo
from fishjax.validate import unchecked

BODY_FIELDS = ("surge_mass", "sway_mass", "yaw_inertia", "wetted_area", "drag_coefficient",
               "lift_coefficient", "yaw_drag", "hinge_offset", "water_density")
BODIES = (robots.servo_prototype_body, robots.mfac_fish_body, robots.electromagnetic_fish_body)
TOL = 1e-9  # float64, relative to the magnitude of each output component
FISH, STATES = 40, 25  # 1,000 states per case


def _perturbed(rng, obj, fields, spread):
    return obj.replace(**{f: float(getattr(obj, f)) * float(np.exp(rng.uniform(-spread, spread))) for f in fields})


def random_fish(rng, n, kind, em):
    """A preset body with every constant perturbed (x e^{+-0.5}), a random fin of ``kind``
    (rectangular, irregular per section 3.4, or free segment lists; 1 in 4 massless) and a
    perturbed actuator; float64 NumPy leaves."""
    body = _perturbed(rng, BODIES[rng.integers(len(BODIES))](), BODY_FIELDS, 0.5)
    length, depth = rng.uniform(0.02, 0.10), rng.uniform(0.005, 0.03)
    material = dict(density=0.0 if rng.random() < 0.25 else FIN_DENSITY * np.exp(rng.uniform(-0.5, 0.5)),
                    thickness=rng.uniform(0.5e-3, 2e-3), min_aspect=0)
    lengths = rng.uniform(0.3, 1.7, n) * length / n
    depths = depth * rng.uniform(0.4, 1.0, n)
    if kind == "rectangular" or n == 1:
        fin = rectangular_fin(length, depth, n, stiffness=10 ** rng.uniform(-5, -2), **material)
    elif kind == "irregular":
        fin = irregular_fin(lengths, depths, moduli=10 ** rng.uniform(8, 10.5, n - 1), **material)
    else:
        fin = segment_fin(lengths, depths, 10 ** rng.uniform(-5, -2, n - 1),
                          damping=10 ** rng.uniform(-7, -4, n - 1), **material)
    if em:
        fields = ("stall_torque", "supply_voltage", "max_power", "centering_stiffness", "amplitude_limit",
                  "stop_frequency")
        act = _perturbed(rng, ElectromagneticActuator(), fields, 0.3)
        act = act.replace(rotor_inertia=1e-9 * float(np.exp(rng.uniform(-1, 5))))
    else:
        act = _perturbed(rng, Servo(), ("angle_limit", "rate_limit", "velocity_time_constant",
                                        "position_time_constant"), 0.3)
    return jax.tree.map(lambda x: np.asarray(x, np.float64), Fish(body, fin, act))


def random_states(rng, fish, B):
    """q, qd, command (batch last). The hinge angle reaches 1.6 x the EM hard stop (about a
    third of the states beyond it) or 1.3 rad for the servo; commands beyond the limits."""
    n = fish.n_segments
    em = isinstance(fish.actuator, ElectromagneticActuator)
    lim0 = 1.6 * float(fish.actuator.amplitude_limit) if em else 1.3
    q = np.concatenate([rng.uniform(-1, 1, (2, B)), rng.uniform(-np.pi, np.pi, (1, B)),
                        rng.uniform(-lim0, lim0, (1, B)), rng.uniform(-0.8, 0.8, (n - 1, B))])
    qd = np.concatenate([rng.uniform(-0.5, 0.5, (2, B)), rng.uniform(-4, 4, (1, B)),
                         rng.uniform(-15, 15, (1, B)), rng.uniform(-20, 20, (n - 1, B))])
    command = rng.uniform(-5, 5, B) if em else rng.uniform(-1.5, 1.5, B)
    return q, qd, command


def relative_error(new, ref):
    """max |new - ref| per component, over that component's largest |ref| in the batch."""
    new, ref = np.asarray(new), np.asarray(ref)
    scale = np.max(np.abs(ref), axis=-1, keepdims=True)
    return float(np.max(np.abs(new - ref) / np.where(scale > 0, scale, 1.0)))


def compare(fish, q, qd, command, anchored, new=None):
    """Largest relative error of qdd and each aux entry against the dense oracle."""
    qdd, aux = new if new is not None else dynamics(fish, q, qd, command, np, anchored)
    qdd_ref, aux_ref = dense_dynamics(fish, q, qd, command, np, anchored)
    assert set(aux) == set(aux_ref)
    errors = {"qdd": relative_error(qdd, qdd_ref)}
    errors.update({k: relative_error(aux[k], aux_ref[k]) for k in aux_ref})
    return errors, qdd, aux


@pytest.mark.parametrize("anchored", [False, True], ids=["free", "anchored"])
@pytest.mark.parametrize("em", [False, True], ids=["servo", "electromagnetic"])
def test_matches_dense_oracle_on_random_fish_and_states(em, anchored):
    rng = np.random.default_rng(1000 + 2 * em + anchored)
    worst = Counter()
    beyond_stop = stop_engaged = 0
    for k in range(FISH):
        n = 1 + k % 8
        fish = random_fish(rng, n, ("rectangular", "irregular", "segment")[k % 3], em)
        q, qd, command = random_states(rng, fish, STATES)
        errors, qdd, aux = compare(fish, q, qd, command, anchored)
        for key, e in errors.items():
            worst[key] = max(worst[key], e)
        assert np.all(np.isfinite(qdd)) and qdd.shape == (3 + n, STATES)
        if anchored:
            assert np.all(qdd[:3] == 0.0)  # the body is held
        if em:  # the hard stop: states beyond it, and the stop torque really acting
            act = fish.actuator
            drive = (act.stall_torque / act.supply_voltage) * command - act.coil_damping * qd[3] \
                - act.centering_stiffness * q[3]
            beyond_stop += int(np.sum(np.abs(q[3]) > act.amplitude_limit))
            stop_engaged += int(np.sum(np.abs(aux["torque"] - drive) > 1e-6 * np.abs(drive) + 1e-30))
    print(f"max relative error vs dense oracle ({'EM' if em else 'servo'}, anchored={anchored}):", dict(worst))
    assert max(worst.values()) < TOL, dict(worst)
    if em:
        assert beyond_stop > 250 and stop_engaged > 150, (beyond_stop, stop_engaged)


def test_jit_jax_numpy_batch_shapes_and_batched_fish():
    """jax.numpy under jit, batch () and (B,), and fish leaves batched (core..., B): equal
    to the oracle (float64), shapes as documented."""
    with jax.enable_x64(True):
        rng = np.random.default_rng(7)
        for em in (False, True):
            fish = random_fish(rng, 4, "irregular", em)
            for anchored in (False, True):
                rhs = jax.jit(lambda f, q, qd, c, a=anchored: dynamics(f, q, qd, c, jnp, a))
                q, qd, command = random_states(rng, fish, 6)
                errors, _, _ = compare(fish, q, qd, command, anchored, new=rhs(fish, q, qd, command))
                assert max(errors.values()) < TOL, errors
                for b in range(2):  # batch shape (): one state
                    qdd, aux = rhs(fish, q[:, b], qd[:, b], command[b])
                    assert qdd.shape == (7,) and aux["fin_force"].shape == (2,) and aux["torque"].shape == ()
                    qdd_ref, aux_ref = dense_dynamics(fish, q[:, b], qd[:, b], command[b], np, anchored)
                    np.testing.assert_allclose(qdd, qdd_ref, rtol=TOL, atol=TOL * np.max(np.abs(qdd_ref)))
                    for k in aux_ref:
                        np.testing.assert_allclose(aux[k], aux_ref[k], rtol=TOL, atol=TOL * np.max(np.abs(aux_ref[k])))
        # a batch of fish: leaves (core..., B) as the simulator lays them out
        B = 5
        (batch,), _, _ = broadcast_batch(robots.servo_prototype(4, modulus=np.geomspace(0.2e9, 5e9, B)))
        batch = jax.tree.map(lambda x: np.moveaxis(np.asarray(x, np.float64), 0, -1), batch)
        assert batch.fin.segment_length.shape == (4, B) and batch.body.surge_mass.shape == (B,)
        q, qd, command = random_states(rng, batch, B)
        new = jax.jit(lambda f, q, qd, c: dynamics(f, q, qd, c, jnp))(batch, q, qd, command)
        errors, _, _ = compare(batch, q, qd, command, False, new=new)
        assert max(errors.values()) < TOL, errors


def _primitives(jaxpr, counts):
    for eqn in jaxpr.eqns:
        counts[eqn.primitive.name] += 1
        for value in eqn.params.values():
            for sub in value if isinstance(value, (list, tuple)) else (value,):
                if hasattr(sub, "jaxpr") and hasattr(sub, "consts"):
                    _primitives(sub.jaxpr, counts)
                elif hasattr(sub, "eqns"):
                    _primitives(sub, counts)
    return counts


# what the right-hand side may use (its C lowering works scalar by scalar): elementwise
# arithmetic and math, static indexing of q, one stack per output; "jit" is jnp.clip's wrapper
ELEMENTWISE = {"add", "sub", "mul", "div", "neg", "integer_pow", "sqrt", "sin", "cos", "abs", "select_n",
               "max", "min", "clamp", "gt", "lt", "ge", "le", "eq", "ne", "convert_element_type",
               "broadcast_in_dim", "slice", "squeeze", "stack", "jit", "pjit"}


@pytest.mark.parametrize("em", [False, True], ids=["servo", "electromagnetic"])
def test_jaxpr_is_elementwise_with_one_cos_sin_per_angle_and_linear_in_n(em):
    sizes = {}
    for n in (2, 4, 8):
        fish = random_fish(np.random.default_rng(n), n, "segment", em)
        for shape in ((), (3,)):
            for anchored in (False, True):
                q, c = jnp.zeros((3 + n,) + shape, jnp.float32), jnp.zeros(shape, jnp.float32)
                jaxpr = jax.make_jaxpr(lambda f, q, qd, c, a=anchored: dynamics(f, q, qd, c, jnp, a))(fish, q, q, c)
                counts = _primitives(jaxpr.jaxpr, Counter())
                assert set(counts) <= ELEMENTWISE, set(counts) - ELEMENTWISE
                assert counts["cos"] == counts["sin"] == n + 1  # heading + every segment, once each
                assert counts["stack"] == 2  # qdd and fin_force, at the very end
                sizes[n, shape, anchored] = sum(v for k, v in counts.items() if k not in ("slice", "squeeze"))
    for shape in ((), (3,)):
        for anchored in (False, True):
            s2, s4, s8 = (sizes[n, shape, anchored] for n in (2, 4, 8))
            assert s8 - s4 == 2 * (s4 - s2), (s2, s4, s8)  # arithmetic exactly linear in N: O(N)


def vacuum_fish(rng, n, em):
    """No water, equal surge and sway mass: every force is internal (springs, dampers,
    actuator torque, hard stop), so linear and angular momentum are conserved."""
    with unchecked():
        body = Body(surge_mass=0.2, sway_mass=0.2, yaw_inertia=3e-4, wetted_area=0.0, drag_coefficient=0.0,
                    lift_coefficient=0.0, yaw_drag=0.0, hinge_offset=0.05, water_density=0.0)
    fin = segment_fin(rng.uniform(0.01, 0.03, n), rng.uniform(0.005, 0.01, n), rng.uniform(1e-3, 3e-3, n - 1),
                      density=1200.0, thickness=2e-3, damping=rng.uniform(1e-5, 1e-4, n - 1),
                      water_density=0.0, min_aspect=0)
    act = ElectromagneticActuator(rotor_inertia=2e-7) if em else Servo()
    return jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), Fish(body, fin, act))


def momenta(fish, q, qd):
    """Linear momentum (x, y) and angular momentum about the origin of each part (body,
    each segment as a uniform rod from independent kinematics, the EM rotor): (parts, 3)."""
    b, f = fish.body, fish.fin

    def centres(q):  # segment mass centres and angles
        p = jnp.stack([q[0] - b.hinge_offset * jnp.cos(q[2]), q[1] - b.hinge_offset * jnp.sin(q[2])])
        th, out = q[2], []
        for i in range(f.segment_length.shape[0]):
            th = th + q[3 + i]
            t = -jnp.stack([jnp.cos(th), jnp.sin(th)])
            out.append((p + 0.5 * f.segment_length[i] * t, th))
            p = p + f.segment_length[i] * t
        return out

    pos, vel = jax.jvp(centres, (q,), (qd,))
    cross = lambda r, v: r[0] * v[1] - r[1] * v[0]
    m = b.surge_mass
    parts = [jnp.stack([m * qd[0], m * qd[1], m * cross(q[:2], qd[:2]) + b.yaw_inertia * qd[2]])]
    for i, ((c, _), (v, w)) in enumerate(zip(pos, vel)):
        mass = f.density * f.thickness * f.segment_depth[i] * f.segment_length[i]
        spin = mass * f.segment_length[i] ** 2 / 12 * w  # a rod about its centre
        parts.append(jnp.stack([mass * v[0], mass * v[1], mass * cross(c, v) + spin]))
    if isinstance(fish.actuator, ElectromagneticActuator):
        parts.append(jnp.stack([0.0, 0.0, fish.actuator.rotor_inertia * (qd[2] + qd[3])]))
    return jnp.stack(parts)


@pytest.mark.parametrize("em", [False, True], ids=["servo", "electromagnetic"])
def test_momentum_is_conserved_in_a_vacuum(em):
    """d/dt of the total momentum along (q', q'') is zero, while each part's rate is not."""
    with jax.enable_x64(True):
        rng = np.random.default_rng(3)
        for n in (1, 3, 6):
            fish = vacuum_fish(rng, n, em)
            for _ in range(3):
                q, qd, command = (jnp.asarray(a[:, 0] if a.ndim > 1 else a[0]) for a in random_states(rng, fish, 1))
                qdd, _ = dynamics(fish, q, qd, command, jnp)
                rates = jax.jvp(lambda q, qd, fish=fish: momenta(fish, q, qd), (q, qd), (qd, qdd))[1]
                scale = jnp.sum(jnp.abs(rates), axis=0)
                assert float(jnp.min(scale[:2])) > 1e-6  # the parts really accelerate
                np.testing.assert_array_less(np.abs(np.asarray(jnp.sum(rates, axis=0))), 1e-10 * np.asarray(scale))


def test_rest_without_springs_or_command_stays_at_rest():
    """A bent fin at rest, springs off, servo commanded to where it is: no force, no motion."""
    rng = np.random.default_rng(5)
    for k, em in enumerate((False, True, False)):
        fish = random_fish(rng, 5, ("segment", "irregular", "rectangular")[k], em)
        fish = fish.replace(fin=fish.fin.replace(joint_stiffness=0 * fish.fin.joint_stiffness))
        q, _, _ = random_states(rng, fish, 8)
        q[3] = np.clip(q[3], -0.4, 0.4)  # within both the servo limit and the EM hard stop
        # servo: command = hinge angle; EM: the voltage that balances the centering magnet
        act = fish.actuator
        command = q[3] * act.centering_stiffness * act.supply_voltage / act.stall_torque if em else q[3]
        for anchored in (False, True):
            qdd, aux = dynamics(fish, q, np.zeros_like(q), command, np, anchored)
            assert np.max(np.abs(qdd)) < 1e-12 and np.max(np.abs(aux["torque"])) < 1e-15
            assert np.max(np.abs(aux["fin_force"])) < 1e-15 and np.max(np.abs(aux["water_power"])) < 1e-15
        # and a spring alone moves it (the check above can fail)
        q[4] = 0.3
        spring = fish.replace(fin=fish.fin.replace(joint_stiffness=0 * fish.fin.joint_stiffness + 1e-3))
        assert np.max(np.abs(dynamics(spring, q, np.zeros_like(q), command, np)[0])) > 1e-3
