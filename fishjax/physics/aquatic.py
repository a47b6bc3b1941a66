"""The pectoral-flipper aquatic robot of dissertation section 7.4.1 (Fig. 7.10), pure JAX.

Capsule body 13 cm long, 8 cm in diameter; two pectoral flippers (8 x 2 cm in the
prototype) on continuous-rotation servos that take a signed speed command and report no
position; one caudal fin on a position servo; an IMU that reports position, orientation
and velocity. Morphology parameters are the dimensions of the three fins
(:class:`Morphology`); an :class:`Action` is the commands of the three actuators over one
short episode; the flipper angles are state, their initial values an input.

Geometry and why the model is planar
------------------------------------
The dissertation does not say about which axis the servos turn the flippers. A flat
flipper turned continuously about the body's *lateral* axis with its plane through that
axis is a fully submerged paddle wheel: in the quasi-steady model below its force in still
water points against the blade's velocity at every instant and averages to zero over a
turn, so such a robot could not swim. Each flipper is therefore modelled as a one-bladed
propeller: its servo shaft lies along the body's long axis at the side of the hull
(``FLIPPER_X`` ahead of the centre, ``BODY_RADIUS`` out), the flipper spans radially from
the shaft and its plane is pitched by ``FLIPPER_PITCH`` from the plane of rotation, so a
turning flipper makes lift with a component along the body axis. Per turn it produces

- a mean thrust along the body axis (its sign follows the command's sign): surge;
- that thrust at the flipper's lateral arm, which swings with the flipper angle
  ``theta``: a mean and an oscillating yaw moment;
- a side force from the blade's in-plane force (drag and lift), oscillating with theta;
- a vertical force and a roll torque (the shaft reaction), oscillating with theta.

What the EEA records (the IMU's planar pose and velocity after actions of a few seconds)
is decided by the first three: surge, sway and yaw. The vertical force averages to zero
over a turn and the roll torque is reacted by the ballast (the hull is bottom-heavy and
neutrally buoyant), so heave, pitch and roll are taken as restrained: the model is planar
(surge u, sway v, yaw rate r, body frame), with the *instantaneous* (not turn-averaged)
in-plane flipper forces, so the response depends on the initial flipper angles -- the
coupling that section 7.4.3 is about. The hull's blockage of the inward half of each
flipper's sweep and the interaction between flippers, hull and caudal fin are ignored.

Forces
------
- Fins: quasi-steady blade elements (``N_ELEMENTS`` per fin, independence principle: the
  spanwise flow component is dropped). Each element is a flat plate of area ``width x
  dr`` in the relative flow ``u`` of its section plane, at angle of attack ``alpha``
  between chord and flow: drag ``1/2 rho A |u|^2 C_D`` along ``u``, lift ``1/2 rho A
  |u|^2 C_L`` normal to it, with the flat-plate fits of Wang, Birch & Dickinson (2004,
  J. Exp. Biol. 207:449, from Dickinson, Lehmann & Sane 1999, Science 284:1954)
  ``C_L = 1.2 sin 2 alpha``, ``C_D = 1.4 - cos 2 alpha``. ``C_D >= 0.4 > 0`` and lift is
  normal to the flow, so a fin held still only removes energy.
- Caudal fin: a rigid plate ``caudal_length`` long (along the flow) and
  ``caudal_depth`` deep, hinged at the tail; its angle is prescribed,
  ``phi(t) = A sin(2 pi f t)``; elements along its length, section plane horizontal.
- Body: quadratic drag in surge (``C_D = 0.3`` on the frontal area) and sway (``1.0`` on
  the side area, a cylinder in cross flow; Hoerner 1965, Fluid-Dynamic Drag, ch. 3) and
  the matching strip-theory yaw drag; added mass of the prolate spheroid with the
  capsule's semi-axes (Lamb 1932, Hydrodynamics, sec. 373; Newman 1977, Marine
  Hydrodynamics, sec. 4.13), in Kirchhoff's planar equations (Fossen 2011, sec. 6.3)

      m11 u' - m22 v r = X,   m22 v' + m11 u r = Y,   m33 r' + (m22 - m11) u v = N

  whose inertial terms conserve kinetic energy, so with no command the energy only falls.
- Mass: neutrally buoyant (``rho x`` capsule volume); yaw inertia of a uniform spheroid of
  that mass. Fin masses and fin added mass are neglected.

Integration (``fishjax.loops.aquatic``): classical RK4 (``physics.integrator.rk4_step``)
with a fixed step, an ``engine.Loop`` (the C kernel or ``lax.scan``); a run whose state
turns non-finite or exceeds ``loops.guard.AQUATIC`` (3 m/s, 100 rad/s) is flagged ``diverged``
and its observations are NaN, never data.
"""
from __future__ import annotations

import math

import jax.numpy as jnp

from .. import struct, validate
from ..validate import positive, real

# ------------------------------------------------------------------------- constants

WATER_DENSITY = 1000.0  # kg/m^3
BODY_LENGTH = 0.13  # m, capsule tip to tip (section 7.4.1)
BODY_DIAMETER = 0.08  # m (section 7.4.1)
BODY_RADIUS = 0.5 * BODY_DIAMETER
FLIPPER_X = 0.02  # m ahead of the centre: the flipper shafts (not stated; pectoral = forward)
FLIPPER_PITCH = math.pi / 4  # rad, flipper plane vs plane of rotation (not stated; max sin 2 beta)
CAUDAL_X = -0.5 * BODY_LENGTH  # m, caudal hinge at the tail
SURGE_DRAG = 0.3  # - on the frontal area (streamlined body of fineness 1.6, Hoerner ch. 3)
SWAY_DRAG = 1.0  # - on the side area (circular cylinder in cross flow, Hoerner ch. 3)
LIFT_SLOPE = 1.2  # C_L = LIFT_SLOPE sin 2 alpha (Wang, Birch & Dickinson 2004)
DRAG_MEAN, DRAG_SWING = 1.4, 1.0  # C_D = DRAG_MEAN - DRAG_SWING cos 2 alpha (same source)
N_ELEMENTS = 5  # blade elements per fin
MAX_FLIPPER_SPEED = 2 * math.pi  # rad/s, 60 rpm: a hobby continuous-rotation servo
MAX_CAUDAL_AMPLITUDE = math.pi / 4  # rad
MAX_CAUDAL_FREQUENCY = 2.0  # Hz
#: RK4 step (s). Over 200 random models x actions x angles (4 s, 8 samples) the observation
#: error (``eea.observation_error``) against dt = 5 ms is at most 8e-7 at 20 ms, 6e-6 at 25 ms.
DEFAULT_DT = 0.02
#: IMU channels of an observation and the scale that makes each dimensionless in errors
OBSERVATION = ("x", "y", "psi", "u", "v", "r")  # m, m, rad, m/s, m/s, rad/s
OBSERVATION_SCALE = (0.01, 0.01, 0.1, 0.01, 0.01, 0.1)  # 1 cm, 0.1 rad, 1 cm/s, 0.1 rad/s


def spheroid_added_mass(a: float, b: float):
    """Lamb's added-mass coefficients (k1 axial, k2 transverse, k' rotational) of a prolate
    spheroid with semi-axes ``a > b`` (m): fractions of the displaced mass (k1, k2) and of
    its moment of inertia about a transverse axis (k')."""
    e = math.sqrt(1.0 - (b / a) ** 2)
    log = math.log((1 + e) / (1 - e))
    alpha0 = 2 * (1 - e * e) / e ** 3 * (0.5 * log - e)
    beta0 = 1 / (e * e) - (1 - e * e) / (2 * e ** 3) * log
    k1 = alpha0 / (2 - alpha0)
    k2 = beta0 / (2 - beta0)
    kr = e ** 4 * (beta0 - alpha0) / ((2 - e * e) * (2 * e * e - (2 - e * e) * (beta0 - alpha0)))
    return k1, k2, kr


def _body_constants():
    L, R, rho = BODY_LENGTH, BODY_RADIUS, WATER_DENSITY
    volume = math.pi * R * R * (L - 2 * R) + 4 / 3 * math.pi * R ** 3
    mass = rho * volume
    a, b = 0.5 * L, R
    inertia = mass * (a * a + b * b) / 5  # uniform spheroid of the same mass
    k1, k2, kr = spheroid_added_mass(a, b)
    front, side = math.pi * R * R, (L - 2 * R) * 2 * R + math.pi * R * R
    return dict(
        mass=mass, inertia=inertia,
        m11=mass * (1 + k1), m22=mass * (1 + k2), m33=inertia * (1 + kr),
        surge_drag=0.5 * rho * SURGE_DRAG * front,  # N s^2/m^2
        sway_drag=0.5 * rho * SWAY_DRAG * side,  # N s^2/m^2
        # strip theory: sum over the length of 1/2 rho C_D D |r x| r x * x dx
        yaw_drag=0.5 * rho * SWAY_DRAG * 2 * R * 2 * a ** 4 / 4,  # N m s^2
    )


BODY = _body_constants()

# ------------------------------------------------------------------------- parameters


@struct.dataclass
class Morphology:
    """Dimensions of the three fins (m), one value per robot (leading batch axes allowed).

    Defaults: the prototype's 8 x 2 cm flippers; the caudal fin is not dimensioned in the
    text (5 cm long, 4 cm deep chosen)."""

    _limits = dict(
        left_flipper_length=positive("m", 0.2), left_flipper_width=positive("m", 0.1),
        right_flipper_length=positive("m", 0.2), right_flipper_width=positive("m", 0.1),
        caudal_length=positive("m", 0.2), caudal_depth=positive("m", 0.2),
    )

    left_flipper_length: float = 0.08
    left_flipper_width: float = 0.02
    right_flipper_length: float = 0.08
    right_flipper_width: float = 0.02
    caudal_length: float = 0.05
    caudal_depth: float = 0.04

    def __post_init__(self):
        validate.check_fields(self, self._limits)


@struct.dataclass
class Action:
    """Commands of the three actuators, constant over one episode: the flipper servos'
    signed speeds (rad/s; positive pushes the robot forward) and the caudal fin's
    sinusoid ``phi(t) = caudal_amplitude sin(2 pi caudal_frequency t)`` (rad, Hz)."""

    _limits = dict(
        left_speed=real("rad/s", -MAX_FLIPPER_SPEED, MAX_FLIPPER_SPEED),
        right_speed=real("rad/s", -MAX_FLIPPER_SPEED, MAX_FLIPPER_SPEED),
        caudal_amplitude=real("rad", 0.0, MAX_CAUDAL_AMPLITUDE),
        caudal_frequency=real("Hz", 0.0, MAX_CAUDAL_FREQUENCY),
    )

    left_speed: float = 0.0
    right_speed: float = 0.0
    caudal_amplitude: float = 0.0
    caudal_frequency: float = 0.0

    def __post_init__(self):
        validate.check_fields(self, self._limits)


# ------------------------------------------------------------------------- forces


def plate_force(u1, u2, c1, c2, area):
    """Quasi-steady force (N) on a flat plate element of ``area`` (m^2) whose chord points
    along unit ``(c1, c2)`` in a relative water flow ``(u1, u2)`` (m/s), same 2-D basis."""
    speed = jnp.sqrt(u1 * u1 + u2 * u2 + 1e-12)
    cos_a = (c1 * u1 + c2 * u2) / speed
    sin_a = (c1 * u2 - c2 * u1) / speed  # alpha: signed angle from chord to flow
    cl = LIFT_SLOPE * 2 * sin_a * cos_a
    cd = DRAG_MEAN - DRAG_SWING * (cos_a * cos_a - sin_a * sin_a)
    q = 0.5 * WATER_DENSITY * area * speed  # drag along u, lift along u turned +90 deg
    return q * (cd * u1 - cl * u2), q * (cd * u2 + cl * u1)


def _stations(length):
    """Element mid-radii (m) and widths (m) of ``N_ELEMENTS`` equal spans of ``length``."""
    dr = length / N_ELEMENTS
    return (jnp.arange(N_ELEMENTS) + 0.5) * dr, dr


def flipper_wrench(side, length, width, theta, speed, u, v, r):
    """Planar force (N, body frame) and yaw moment (N m) of one pectoral flipper.

    ``side`` +1 left (+y), -1 right; ``theta`` (rad) the blade's angle from the outward
    lateral direction about the shaft (0: horizontal, outward; pi/2: up); ``speed``
    (rad/s) its rotation rate; ``u, v, r`` the body's surge, sway (m/s) and yaw rate."""
    rad, dr = _stations(length)
    s, c = jnp.sin(theta), jnp.cos(theta)
    py = side * (BODY_RADIUS + rad * c)
    px = FLIPPER_X
    vx, vy = u - r * py, v + r * px  # hull velocity at the element (its z part is 0)
    # section basis: t along the blade's motion for positive speed, a along the body axis
    v_t = vy * (-side * s) + speed * rad
    ft, fa = plate_force(-v_t, -vx, math.cos(FLIPPER_PITCH), math.sin(FLIPPER_PITCH), width * dr)
    fx, fy = fa, ft * (-side * s)  # the z part (ft c) is dropped: planar model
    return jnp.sum(fx), jnp.sum(fy), jnp.sum(px * fy - py * fx)


def caudal_wrench(length, depth, phi, phi_rate, u, v, r):
    """Planar force (N) and yaw moment (N m) of the caudal fin at angle ``phi`` (rad,
    positive towards +y) turning at ``phi_rate`` (rad/s)."""
    rad, dr = _stations(length)
    s, c = jnp.sin(phi), jnp.cos(phi)
    px, py = CAUDAL_X - rad * c, rad * s
    vx = u - r * py + phi_rate * rad * s
    vy = v + r * px + phi_rate * rad * c
    fx, fy = plate_force(-vx, -vy, -c, s, depth * dr)
    return jnp.sum(fx), jnp.sum(fy), jnp.sum(px * fy - py * fx)


def wrench(morph: Morphology, action: Action, t, y):
    """Hydrodynamic force (X, Y in N, body frame) and yaw moment (N m) on one robot in
    state ``y = (x, y, psi, u, v, r, theta_l, theta_r)`` at time ``t`` (s)."""
    u, v, r, th_l, th_r = y[3], y[4], y[5], y[6], y[7]
    w = 2 * jnp.pi * action.caudal_frequency
    phi = action.caudal_amplitude * jnp.sin(w * t)
    phi_rate = action.caudal_amplitude * w * jnp.cos(w * t)
    X = -BODY["surge_drag"] * jnp.abs(u) * u
    Y = -BODY["sway_drag"] * jnp.abs(v) * v
    N = -BODY["yaw_drag"] * jnp.abs(r) * r
    for part in (
        flipper_wrench(1.0, morph.left_flipper_length, morph.left_flipper_width, th_l, action.left_speed, u, v, r),
        flipper_wrench(-1.0, morph.right_flipper_length, morph.right_flipper_width, th_r, action.right_speed, u, v, r),
        caudal_wrench(morph.caudal_length, morph.caudal_depth, phi, phi_rate, u, v, r),
    ):
        X, Y, N = X + part[0], Y + part[1], N + part[2]
    return X, Y, N


def rhs(morph: Morphology, action: Action, t, y):
    """Time derivative of ``y = (x, y, psi, u, v, r, theta_l, theta_r)`` (one robot)."""
    psi, u, v, r = y[2], y[3], y[4], y[5]
    X, Y, N = wrench(morph, action, t, y)
    m11, m22, m33 = BODY["m11"], BODY["m22"], BODY["m33"]
    cp, sp = jnp.cos(psi), jnp.sin(psi)
    return jnp.stack([
        u * cp - v * sp, u * sp + v * cp, r,
        (X + m22 * v * r) / m11, (Y - m11 * u * r) / m22, (N - (m22 - m11) * u * v) / m33,
        action.left_speed, action.right_speed,
    ]), None


def kinetic_energy(u, v, r):
    """Kinetic energy (J) of the hull with its added mass at body velocities (m/s, rad/s)."""
    return 0.5 * (BODY["m11"] * u * u + BODY["m22"] * v * v + BODY["m33"] * r * r)
