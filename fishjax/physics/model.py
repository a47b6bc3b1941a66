"""Planar robotic fish with an N-segment flexible caudal fin: parameters and the ODE.

Generalised coordinates ``q = (x, y, psi, phi_0 .. phi_{N-1})`` (world frame, m and rad):
body centre of mass, heading, and the fin joint angles, each relative to the previous
segment (``phi_0`` is the actuated base hinge). The equations of motion are

    M(q) q'' = Q(t, q, q')

with ``M`` the body's rigid + added-mass inertia (Kirchhoff form, model-notes §1) plus the
fin's material inertia plus the acceleration part of Lighthill's reactive force (eq. 3.1,
an added mass ``m = pi/4 rho d^2`` per unit length acting normal to each segment), and
``Q`` holding every velocity-dependent term: Lighthill's remaining terms and the tip force
(eq. 3.2), body drag, lift and drag moment, joint springs and dampers, and the actuator
torque. The reactive force is integrated exactly along each rigid segment (it is linear in
the arc length), so no finite differences or delays appear: one explicit ODE.
``articulated.dynamics`` solves it in O(N) by an articulated-body recursion
without forming ``M``; ``velocity_terms`` below holds every term of ``Q`` (and the
segment inertias), shared with the dense mass-matrix solve kept as the test oracle
(tests/dense_oracle.py).

The actuator is a position ``Servo`` (chapters 3, 4, 6, 7: it prescribes the hinge
acceleration) or an ``ElectromagneticActuator`` (chapter 5: coil torque from a voltage,
centering magnet, hard stop); ``dynamics`` reads an actuator only through its interface:
``torque_driven`` (static), then ``hinge_acceleration`` or ``hinge_torque`` and
``rotor_inertia``.

The right-hand side is written once against a NumPy-like namespace ``xp`` with any
leading batch axes, so the same source runs as the JAX simulator (``xp = jax.numpy``)
and as the batched NumPy twin used by the benchmark.
"""
from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import jax
import numpy as np

from .. import readings, struct, validate
from ..validate import nonnegative, positive

# ----------------------------------------------------------------------------- parameters
#
# Every parameter class validates concrete values in ``__post_init__`` against its
# ``_limits`` table ({field: validate.Range}): a bad value raises at once, naming the field,
# its unit and range; ``validate.within`` evaluates the same table on traced values.

#: rad/s: the chapter-3 servo's angular-velocity limit. Section 3.1.2 names the limit without
#: a number; section 3.3.1 brackets it: at 0.9 Hz and 30 deg the hinge cannot reach the
#: amplitude and moves as a triangle wave (Fig. 3.9), while the 0.6 Hz run reaches it. A
#: position servo with a rate clip (``Servo``) misses amplitude A at f only when r < 4.553 A f,
#: so 1.43 < r < 2.15 rad/s; we take the midpoint (the least worst-case error; docs/model.md,
#: "Servo"; docs/sensitivity.md re-judges other values).
SERVO_RATE_LIMIT = readings.PRIMARY["servo_rate_limit"]  # 1.79
#: rad/s: a base with no rate limit. Chapters 4, 6 and 7 simulate Wang's model in Simulink,
#: which "does not limit power supplied at the base of the caudal fin" (section 4.1.2); 1e3 rad/s
#: is 100 x the fastest command of Table 4.1 (0.5 rad at 3 Hz: 9.4 rad/s), so it never binds.
NO_RATE_LIMIT = 1.0e3

MAX_SEGMENTS = 15  # fin segments N = 1..15: the right-hand side is unrolled over N (its
# compiled size grows ~N^3: N = 100 took minutes and ~5 GB before it was killed)


@struct.dataclass
class Body:
    """Rigid body with added mass (model-notes §1). SI units.

    Valid ranges (checked on construction): the masses and the yaw inertia > 0 (the mass
    matrix must be positive definite); wetted area, drag, lift and yaw-drag coefficients
    and the hinge offset >= 0 (0: that term is absent; a negative one would feed energy
    in); water density > 0 (kg/m^3; Lighthill's forces and the drag scale with it).
    All finite.
    """

    _limits = dict(
        surge_mass=positive("kg"),
        sway_mass=positive("kg"),
        yaw_inertia=positive("kg m^2"),
        wetted_area=nonnegative("m^2"),
        drag_coefficient=nonnegative("-"),
        lift_coefficient=nonnegative("1/rad"),
        yaw_drag=nonnegative("kg m^2"),
        hinge_offset=nonnegative("m"),
        water_density=positive("kg/m^3"),
    )

    surge_mass: float  # m1 = body mass + surge added mass, kg
    sway_mass: float  # m2 = body mass + sway added mass, kg
    yaw_inertia: float  # J3 = body yaw inertia + added yaw inertia, kg m^2
    wetted_area: float  # S, reference area of drag and lift, m^2
    drag_coefficient: float  # C_D, -
    lift_coefficient: float  # C_L, per rad of sideslip
    yaw_drag: float  # K_D in M_D = -K_D r |r|, kg m^2 (N m s^2)
    hinge_offset: float  # distance from centre of mass back to the fin hinge, m
    water_density: float = 1000.0  # rho, kg/m^3

    def __post_init__(self):
        validate.check_fields(self, self._limits)


@struct.dataclass
class Fin:
    """Caudal fin of N rigid segments joined by N-1 torsional springs and dampers.

    Segment arrays have a trailing axis of length N (segment 0 at the body), joint arrays of
    length N-1 (joint k joins segment k to segment k+1); N = 1..MAX_SEGMENTS (15).

    Valid ranges (checked on construction): segment lengths, depths and the thickness
    > 0 (m); material density >= 0 (kg/m^3, 0 = massless fin); joint stiffness
    (N m/rad) and damping (N m s/rad) >= 0; ``munk_moment`` in [0, 1]. All finite. Build
    fins with ``rectangular_fin``, ``segment_fin`` or ``irregular_fin``.

    ``energy_consistent`` chooses how Lighthill's reactive forces are applied (docs/model.md,
    "Passivity"); values between blend the two readings.

    * 0, eqs. 3.1-3.2 as the text writes them: ``-m d/dt(v_perp n)`` along every segment,
      ``[-m v_perp^2 / 2 m_hat + m v_perp v_par n]`` at the tip. It is not passive: the
      water can do net work on the fin (6 of 186 converged chapter-4 swims drew energy from
      still water).
    * 1 (default): two terms make it so. Each segment's added mass carries the moment
      ``-m v_par integral(v_perp ds)`` of the impulse it drags along (Kirchhoff's ``V x P``,
      the Munk moment; the body's ``(m1 - m2) u v`` is the same term), which the convective
      part of Lighthill's local force puts there; without it the power ``m omega v_par
      integral(v_perp ds)`` is not a total derivative. And the tip's momentum flux ``m v_perp
      v_par n`` is an outflow: it acts while water leaves past the tip (``v_par < 0``), not
      while the tip moves along its own axis into its wake (``v_par > 0``, where eq. 3.2
      returns energy). Then the water's work on the fin is the change of its added kinetic
      energy plus ``m v_perp^2 |v_par| / 2`` shed at the tip, never less.
    """

    _limits = dict(
        segment_length=positive("m"),
        segment_depth=positive("m"),
        thickness=positive("m"),
        density=nonnegative("kg/m^3"),
        joint_stiffness=nonnegative("N m/rad"),
        joint_damping=nonnegative("N m s/rad"),
        energy_consistent=nonnegative("-", 1.0),
    )

    segment_length: np.ndarray = struct.field(metadata={"rank": 1})  # l_i, m, shape (N,)
    segment_depth: np.ndarray = struct.field(metadata={"rank": 1})  # d_i (fin height), m, (N,)
    thickness: float  # h, m (material mass only)
    density: float  # fin material density, kg/m^3 (0 = massless fin)
    joint_stiffness: np.ndarray = struct.field(metadata={"rank": 1})  # K_k, N m/rad, (N-1,)
    joint_damping: np.ndarray = struct.field(metadata={"rank": 1})  # c_k, N m s/rad, (N-1,)
    energy_consistent: float = 1.0  # reactive-force reading: 1 passive (default), 0 eqs. 3.1-3.2 as written

    def __post_init__(self):
        if validate.rebuilt():
            return
        for name, rng in self._limits.items():  # values first: a string or ragged list is named
            validate.check(f"Fin.{name}", getattr(self, name), rng)
        shape = lambda name: np.shape(getattr(self, name))
        seg = shape("segment_length")
        if len(seg) < 1 or not 1 <= seg[-1] <= MAX_SEGMENTS:
            raise validate.ParameterError(
                f"Fin.segment_length (m) needs a trailing axis of N = 1..{MAX_SEGMENTS} segments, got shape {seg}")
        n = seg[-1]
        if shape("segment_depth")[-1:] != (n,):
            raise validate.ParameterError(
                f"Fin.segment_depth (m) needs a trailing axis of {n} entries (one per segment), "
                f"got shape {shape('segment_depth')}")
        for name in ("joint_stiffness", "joint_damping"):
            if shape(name)[-1:] != (n - 1,) and not (n == 1 and int(np.prod(shape(name))) == 0):
                raise validate.ParameterError(
                    f"Fin.{name} needs a trailing axis of {n - 1} entries (one per joint), got shape {shape(name)}")


@struct.dataclass
class Servo:
    """Position servo at the fin base (chapter 3.1.2), strong enough for any fin.

    A velocity loop of time constant ``velocity_time_constant`` tracks the rate demand
    ``clip((clip(command, +-angle_limit) - phi_0) / position_time_constant, +-rate_limit)``
    by prescribing the hinge acceleration (``model.servo_acceleration``); the two loops
    form a second-order system with zeta = sqrt(tau_p / tau_v) / 2 = 0.71 by default.

    Valid ranges (checked on construction): angle limit in (0, pi/2] rad (the fin hinge
    cannot swing past the body's side); rate limit > 0 rad/s; both time constants > 0 s.
    All finite.
    """

    _limits = dict(
        angle_limit=positive("rad", np.pi / 2),
        rate_limit=positive("rad/s"),
        velocity_time_constant=positive("s"),
        position_time_constant=positive("s"),
    )

    angle_limit: float = float(np.deg2rad(55.0))  # rad (±55 degrees, chapter 3.1.2)
    rate_limit: float = SERVO_RATE_LIMIT  # rad/s (chapter 3's; ``NO_RATE_LIMIT`` for chapters 4, 6, 7)
    velocity_time_constant: float = 0.005  # s (ours: a fast hobby servo)
    position_time_constant: float = 0.010  # s (ours: 2x the velocity loop, zeta = 0.71)

    #: the actuator interface ``articulated.dynamics`` reads: a servo prescribes the hinge
    #: acceleration (``hinge_acceleration``); a torque-driven actuator gives ``hinge_torque``
    torque_driven = False

    def __post_init__(self):
        validate.check_fields(self, self._limits)

    def hinge_acceleration(self, command, phi0, dphi0, xp):
        """The prescribed hinge acceleration, rad/s^2 (``servo_acceleration``)."""
        return servo_acceleration(self, command, phi0, dphi0, xp)


def check_concrete(owner: str, checks):
    """Reject concrete bad parameters (Python numbers, NumPy or concrete JAX arrays) with
    the parameter's name and valid range ``[low, high]``: ``checks`` holds
    ``(name, value, low, high)``. Tracers are left alone (``validate.within`` flags them);
    prefer ``validate.check_fields`` with a ``_limits`` table."""
    if validate.rebuilt():
        return
    for name, value, low, high in checks:
        validate.check(f"{owner}.{name}", value, validate.Range("", low, high))


#: kg m^2, calibrated: the rotor's effective inertia (eq. 5.1's I_effective less the fin).
#: Section 5.2: at 5 Hz a 40 ms activation (PWR 0.4) "is not enough time to rotate the caudal
#: fin", and "there appears to be a lower limit of approximately 50 ms"; with the text's
#: 500 uN m coil this inertia makes 50 ms (to 1 ms) the shortest activation that completes a
#: stroke (95 % of the 38 deg stop) of the converged fin (3.4 x 1 cm, 5e-5 N m/rad) driven
#: steadily at 5 Hz (the fit gives 51 ms on its 1 ms grid; a 40 ms one swings it to ~23 deg). Model revision 2 fitted a single swing from
#: rest instead (8.4e-7): driven steadily, that rotor completed strokes with 24 ms pulses. A
#: 35 mm^3 magnet alone would be ~1e-9: the fit lumps whatever slows the real coil (current
#: rise, clamp, friction) into one number. Every other chapter-5 number is held out
#: (docs/chapter5.md).
ROTOR_INERTIA = readings.CALIBRATED["rotor_inertia"]  # 2.27e-6 (scripts/calibrate.py)


@struct.dataclass
class ElectromagneticActuator:
    """Coil, rotor magnet and centering magnet at the fin base (chapter 5.1.4-5.1.5).

    The drive is a coil voltage (the controller's command, V). Coil torque
    ``stall_torque * V / supply_voltage - coil_damping * phi_0'`` (torque proportional to
    drive, minus back-EMF braking of the coil, which the driver keeps closed at 0 V); the
    centering magnet adds ``-centering_stiffness * phi_0``; a hard stop holds
    ``|phi_0| <= amplitude_limit``. Mean electrical power is ``max_power * PWR`` (eq. 5.3).
    Sources and the choices made where the dissertation is silent: docs/chapter5.md.

    Valid ranges (checked on construction): stall torque (N m), supply voltage (V), max
    power (W) and stop frequency (rad/s) > 0 (the last three are divided by or set the
    stop's time scale); centering stiffness (N m/rad) and rotor inertia (kg m^2) >= 0;
    amplitude limit in (0, pi/2] rad. All finite.
    """

    _limits = dict(
        stall_torque=positive("N m"),
        supply_voltage=positive("V"),
        max_power=positive("W"),
        centering_stiffness=nonnegative("N m/rad"),
        rotor_inertia=nonnegative("kg m^2"),
        amplitude_limit=positive("rad", np.pi / 2),
        stop_frequency=positive("rad/s"),
    )

    stall_torque: float = 500e-6  # N m at supply_voltage ("roughly 500 uN m", 5.1.4)
    supply_voltage: float = 3.3  # V (+-3.3 V drive, 5.1.5)
    max_power: float = 0.24  # W: P_MAX of eq. 5.3 (120 mW at PWR 0.5, section 5.2)
    centering_stiffness: float = 3.0e-4  # N m/rad (ours: 40 % of the stall torque at the stop)
    rotor_inertia: float = ROTOR_INERTIA  # kg m^2 (calibrated: see ROTOR_INERTIA)
    amplitude_limit: float = float(np.deg2rad(38.0))  # rad ("fixed maximum amplitude of 38", 5.1.4)
    stop_frequency: float = 1500.0  # rad/s (ours: contact time scale of the hard stop; needs dt <= 1 ms)

    #: torque-driven: ``articulated.dynamics`` asks ``hinge_torque`` for the hinge torque and
    #: adds ``rotor_inertia`` to segment 0
    torque_driven = True

    def __post_init__(self):
        validate.check_fields(self, self._limits)

    def hinge_torque(self, command, phi0, dphi0, free_acc, per_torque, xp):
        """The hinge torque, N m (``electromagnetic_torque``): ``free_acc`` (rad/s^2) and
        ``per_torque`` (1/(kg m^2)) are the hinge's response without and per unit torque."""
        return electromagnetic_torque(self, command, phi0, dphi0, free_acc, per_torque, xp)

    @property
    def coil_damping(self) -> Any:
        """Back-EMF braking k_t^2 / R = stall_torque^2 / max_power, N m s/rad (with
        R = V^2 / P_max the coil resistance and k_t = stall_torque R / V)."""
        return self.stall_torque**2 / self.max_power

    def mean_power(self, pwr: jax.typing.ArrayLike) -> Any:
        """Eq. 5.3: mean electrical power P_avg = P_MAX x PWR, W."""
        return self.max_power * pwr


def _is_actuator(value) -> bool:
    """A pytree object with the actuator interface ``articulated.dynamics`` reads."""
    method = "hinge_torque" if getattr(type(value), "torque_driven", None) else "hinge_acceleration"
    return isinstance(getattr(type(value), "torque_driven", None), bool) and callable(getattr(value, method, None))


@struct.dataclass
class Fish:
    """A complete robot: body, fin and the actuator at the fin base (a ``Servo`` or an
    ``ElectromagneticActuator``, or any actuator with their interface: ``torque_driven`` and
    ``hinge_acceleration`` / ``hinge_torque``; each kind compiles its own right-hand side). ``servo=`` is accepted as the older keyword."""

    body: Body
    fin: Fin
    actuator: Servo | ElectromagneticActuator

    def __init__(self, body: Body, fin: Fin, actuator: Servo | ElectromagneticActuator | None = None, *,
                 servo: Servo | ElectromagneticActuator | None = None) -> None:
        if servo is not None:  # older keyword (also what dataclasses.replace(servo=...) passes)
            actuator = servo
        if actuator is None:
            raise TypeError("Fish needs an actuator: a Servo or an ElectromagneticActuator")
        if not validate.rebuilt():
            for name, value, kinds in (("body", body, (Body,)), ("fin", fin, (Fin,)),
                                       ("actuator", actuator, (Servo, ElectromagneticActuator))):
                if name == "actuator" and _is_actuator(value):
                    continue
                if not isinstance(value, kinds):
                    raise validate.ParameterTypeError(
                        f"Fish.{name} must be a {' or '.join(k.__name__ for k in kinds)}, got {type(value).__name__}")
        object.__setattr__(self, "body", body)
        object.__setattr__(self, "fin", fin)
        object.__setattr__(self, "actuator", actuator)

    @property
    def servo(self) -> Servo | ElectromagneticActuator:
        """The actuator (older name; it may be an ``ElectromagneticActuator``)."""
        return self.actuator

    @property
    def n_segments(self) -> int:
        return self.fin.segment_length.shape[0]


# ------------------------------------------------------------------------------- the ODE
#
# Layout: components first, batch last. A state q has shape (3 + N, *batch) and a segment
# parameter (N, *batch) or (N,). Inside, every quantity is a Python list of (*batch) arrays
# (one per segment, joint or matrix entry) combined by elementwise operations only: XLA
# then fuses the whole right-hand side into a few long vector loops over the batch, ~20x
# faster on CPU than the same algebra written with small (N, n, n, batch) tensors, and
# NumPy runs the same source as the benchmark's batched twin.


def _barrier(xp, tree):
    """Materialise the arrays of ``tree`` (JAX only): a cut in the long elementwise DAG for
    XLA's fusion, so each is computed once.

    XLA:CPU counts sin, cos and every other elementwise operation except division and
    square root as cheap and recomputes them inside every fusion that reads them (the
    right-hand side's 12 cosines and sines at N = 5 became ~280 in the compiled step, 80 %
    of its run time), and it drops ``lax.optimization_barrier`` before fusing. A division
    it never duplicates, so each array is divided by a runtime 1.0 (``1 + 0 v``, which IEEE
    rules do not let it fold): finite values pass exactly (infinity becomes NaN). Measured
    at batch 1024, float32: 5x faster right-hand side, alone and inside the simulation scan.
    """
    if xp is np:
        return tree
    return _materialise(tree)


@jax.jit
def fishjax_barrier(tree):
    """``_barrier``'s division, as a jit named ``fishjax_barrier``: the C lowering
    (``fishjax.engine.lower``) knows the name and treats it as the identity it is meant to be."""
    return jax.tree.map(lambda v: v / (1.0 + 0.0 * v), tree)


_materialise = fishjax_barrier


def servo_acceleration(servo: Servo, command, phi0, dphi0, xp):
    """Hinge acceleration demanded by the servo, rad/s^2 (command, phi0 in rad; dphi0 rad/s).

    The servo is strong enough for any fin (as the dissertation assumes): its velocity loop
    prescribes the hinge acceleration (rate - dphi0) / velocity_time_constant with the rate
    demand rate = clip((clip(command, +-angle_limit) - phi0) / position_time_constant,
    +-rate_limit); the torque that realises it follows from the dynamics.
    """
    target = xp.clip(command, -servo.angle_limit, servo.angle_limit)
    rate = xp.clip((target - phi0) / servo.position_time_constant, -servo.rate_limit, servo.rate_limit)
    return (rate - dphi0) / servo.velocity_time_constant


def electromagnetic_torque(act: ElectromagneticActuator, voltage, phi0, dphi0, free_acc, per_torque, xp):
    """Hinge torque of the electromagnetic actuator, N m (voltage in V, phi0 rad, dphi0 rad/s).

    Coil (proportional to the drive, with back-EMF braking) plus centering magnet, plus the
    hard stop at ``+-amplitude_limit``. The stop is a one-sided, critically damped contact
    that prescribes the hinge deceleration ``-w^2 (|phi0| - limit) - 2 w |phi0'|``
    (``w = stop_frequency``) whenever the rest of the torque would push the hinge further
    out; its torque follows from the hinge's apparent inertia ``1 / per_torque``, so light
    and heavy fins meet the same stiff stop (a fixed spring would let light fins through).
    ``free_acc``: hinge acceleration without actuator torque (rad/s^2); ``per_torque``:
    hinge acceleration per unit hinge torque (1/(kg m^2)).
    """
    drive = (act.stall_torque / act.supply_voltage) * voltage - act.coil_damping * dphi0
    drive = drive - act.centering_stiffness * phi0
    acc = free_acc + drive * per_torque  # hinge acceleration without the stop
    w, lim = act.stop_frequency, act.amplitude_limit
    target_up = -w * w * (phi0 - lim) - 2.0 * w * dphi0  # active for phi0 > lim
    target_lo = -w * w * (phi0 + lim) - 2.0 * w * dphi0  # active for phi0 < -lim
    stop = xp.where(phi0 > lim, xp.minimum(target_up - acc, 0.0), 0.0)
    stop = stop + xp.where(phi0 < -lim, xp.maximum(target_lo - acc, 0.0), 0.0)
    return drive + stop / per_torque


def velocity_terms(fish: Fish, q, qd, xp):
    """Kinematics and every velocity-dependent force of the model, shared by the O(N)
    ``dynamics`` and the dense test oracle (tests/dense_oracle.py), so the physics is
    written once.

    Returns a namespace of Python lists (one (*batch) array per segment) and scalars:
    ``L, m_w, mu, l2, l3`` (segment length, Lighthill added mass m = pi/4 rho d^2 and
    material mass per length, L^2/2, L^3/3); joint angles ``phi``, rates ``dphi``; ``cos,
    sin`` of the absolute segment angles (each computed once), ``cp, sp`` of the heading;
    tangents ``t`` (base -> tip) and normals ``n = rot90(t)``, angular velocities
    ``omega``, base points ``p``, their offsets ``r = p - (x, y)``, velocities ``V`` and
    convective (velocity-only) accelerations ``A``; per segment the velocity-dependent
    wrench ``F`` (force at p_i, moment about p_i) of the water plus the material's
    convective inertia, and ``W`` the water's part alone; ``body_force`` (x, y, psi
    generalised force of the body alone: drag, lift, yaw drag, Kirchhoff's velocity
    terms); ``joint_torque`` (passive springs and dampers, entry 0 is the hinge: 0);
    ``body_mass`` (world-frame xx, xy, yy entries of the body's Kirchhoff mass).

    Every acceleration-dependent term is left out: the segment inertias that go with ``F``
    are, about the segment base and in (tangent, normal, angle) components,
    ``[[mu L, 0, 0], [0, (m_w + mu) L, (m_w + mu) L^2/2], [0, (m_w + mu) L^2/2, (m_w + mu) L^3/3]]``
    (normal motion carries added plus material mass, tangential motion material mass only).
    """
    body, fin = fish.body, fish.fin
    N = fin.segment_length.shape[0]
    rho = body.water_density
    L = [fin.segment_length[i] for i in range(N)]
    m_w = [0.25 * np.pi * rho * fin.segment_depth[i] ** 2 for i in range(N)]  # Lighthill, kg/m
    mu = [fin.density * fin.thickness * fin.segment_depth[i] for i in range(N)]  # material, kg/m
    x, y, psi, xd, yd, r = q[0], q[1], q[2], qd[0], qd[1], qd[2]
    phi, dphi = [q[3 + i] for i in range(N)], [qd[3 + i] for i in range(N)]

    # --- kinematics: segment angles, tangents t (base -> tip), normals n = rot90(t),
    # base points p_i, their velocities V_i and convective accelerations A_i
    th, om = [], []
    for i in range(N):
        th.append((th[-1] if th else psi) + phi[i])
        om.append((om[-1] if om else r) + dphi[i])
    cos, sin, cp, sp = _barrier(xp, ([xp.cos(t) for t in th], [xp.sin(t) for t in th], xp.cos(psi), xp.sin(psi)))
    tx, ty, nx, ny, omega = [-c for c in cos], [-s for s in sin], sin, [-c for c in cos], om
    a = body.hinge_offset
    px, py = [x - a * cp], [y - a * sp]
    Vx, Vy = [xd + r * a * sp], [yd - r * a * cp]
    Ax, Ay = [a * r * r * cp], [a * r * r * sp]
    for i in range(N - 1):
        c, s, w = cos[i], sin[i], omega[i]
        px.append(px[i] - L[i] * c), py.append(py[i] - L[i] * s)
        Vx.append(Vx[i] + L[i] * w * s), Vy.append(Vy[i] - L[i] * w * c)
        Ax.append(Ax[i] + L[i] * w * w * c), Ay.append(Ay[i] + L[i] * w * w * s)
    rx, ry = [px[i] - x for i in range(N)], [py[i] - y for i in range(N)]

    # --- velocity-dependent wrenches on each segment (force at p_i, moment about p_i):
    # Lighthill's -m d/dt(v_perp n) (eq. 3.1) minus its acceleration part, the material's
    # convective inertia, and the tip force of eq. 3.2 (m_hat = t) on the last segment
    l2 = [0.5 * L[i] ** 2 for i in range(N)]
    l3 = [L[i] ** 3 / 3.0 for i in range(N)]
    Wx, Wy, Wm, Fx, Fy, Fm = [], [], [], [], [], []
    for i in range(N):
        vt, vn = Vx[i] * tx[i] + Vy[i] * ty[i], Vx[i] * nx[i] + Vy[i] * ny[i]
        An = Ax[i] * nx[i] + Ay[i] * ny[i]
        a0 = An - omega[i] * vt
        lateral = omega[i] * (vn * L[i] + omega[i] * l2[i])
        wx = -m_w[i] * (a0 * L[i] * nx[i] - lateral * tx[i])
        wy = -m_w[i] * (a0 * L[i] * ny[i] - lateral * ty[i])
        wm = -m_w[i] * (a0 * l2[i] + fin.energy_consistent * vt * (vn * L[i] + omega[i] * l2[i]))  # 3.1 (+ Munk)
        if i == N - 1:
            v_perp = vn + L[i] * omega[i]
            outflow = vt - fin.energy_consistent * xp.maximum(vt, 0.0)  # energy-consistent: min(vt, 0)
            tip_t, tip_n = -0.5 * m_w[i] * v_perp**2, m_w[i] * v_perp * outflow
            wx, wy = wx + tip_t * tx[i] + tip_n * nx[i], wy + tip_t * ty[i] + tip_n * ny[i]
            wm = wm + L[i] * tip_n
        Wx.append(wx), Wy.append(wy), Wm.append(wm)
        Fx.append(wx - mu[i] * (L[i] * Ax[i] - omega[i] ** 2 * l2[i] * tx[i]))
        Fy.append(wy - mu[i] * (L[i] * Ay[i] - omega[i] ** 2 * l2[i] * ty[i]))
        Fm.append(wm - mu[i] * l2[i] * An)

    # body: drag opposes V; lift is perpendicular to V and resists sideslip, with
    # sin(beta)cos(beta) = uv/|V|^2 in place of beta so it is smooth and mirror-symmetric
    m1, m2 = body.surge_mass, body.sway_mass
    u, v = cp * xd + sp * yd, -sp * xd + cp * yd
    speed = xp.sqrt(u * u + v * v + 1e-30)
    half_rho_S = 0.5 * rho * body.wetted_area
    lift = half_rho_S * body.lift_coefficient * u * v / speed
    Fu = -half_rho_S * body.drag_coefficient * speed * u + lift * v - (m1 - m2) * r * v
    Fv = -half_rho_S * body.drag_coefficient * speed * v - lift * u - (m1 - m2) * r * u
    body_force = [cp * Fu - sp * Fv, sp * Fu + cp * Fv, -body.yaw_drag * r * xp.abs(r) + (m1 - m2) * u * v]
    joint_torque = [0.0] + [-fin.joint_stiffness[k - 1] * phi[k] - fin.joint_damping[k - 1] * dphi[k]
                            for k in range(1, N)]
    body_mass = (m1 * cp * cp + m2 * sp * sp, (m1 - m2) * cp * sp, m1 * sp * sp + m2 * cp * cp)
    return SimpleNamespace(
        N=N, L=L, m_w=m_w, mu=mu, l2=l2, l3=l3, phi=phi, dphi=dphi, psi=psi,
        cos=cos, sin=sin, cp=cp, sp=sp, tx=tx, ty=ty, nx=nx, ny=ny, omega=omega,
        px=px, py=py, rx=rx, ry=ry, Vx=Vx, Vy=Vy, Ax=Ax, Ay=Ay,
        Fx=Fx, Fy=Fy, Fm=Fm, Wx=Wx, Wy=Wy, Wm=Wm,
        body_force=body_force, joint_torque=joint_torque, body_mass=body_mass,
    )


def diagnostics(terms, normal_acc, alpha, torque, xp):
    """The ``aux`` dict of ``dynamics``: the water's wrench on the fin including the
    acceleration part of eq. 3.1, summed (``fin_force``), the power the fin delivers to
    the water, the hinge torque and the actuator power.

    ``normal_acc[i]``: n_i . (acceleration of the base point p_i) without its convective
    part ``A_i`` (the part linear in q''); ``alpha[i]``: angular acceleration of segment i.
    """
    T = terms
    fx = fy = power = 0.0
    for i in range(T.N):
        push = -T.m_w[i] * (T.L[i] * normal_acc[i] + T.l2[i] * alpha[i])
        wx, wy = T.Wx[i] + push * T.nx[i], T.Wy[i] + push * T.ny[i]
        wm = T.Wm[i] - T.m_w[i] * (T.l2[i] * normal_acc[i] + T.l3[i] * alpha[i])
        fx, fy = fx + wx, fy + wy
        power = power - (wx * T.Vx[i] + wy * T.Vy[i] + wm * T.omega[i])
    return dict(
        fin_force=xp.stack([fx, fy]),
        water_power=power,
        torque=torque,
        actuator_power=torque * T.dphi[0],
    )
