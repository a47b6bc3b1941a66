"""Named robot presets. Every constant with its unit and source.

The dissertation gives fin dimensions, materials and actuator limits but no body constants
(model-notes §1). Body constants below are ours: sized from the robots' dimensions as
neutrally buoyant ellipsoids (mass = 1000 kg/m^3 x volume), added masses from slender-body
estimates (surge ~10 %, sway ~100 % of the body mass, yaw ~100 % of the body inertia), in the
ranges of the tail-actuated fish of Wang & Tan (Mechatronics 2013, IEEE T-RO 2015), with
C_D calibrated so the dissertation's headline speeds come out in range (docs/model.md).
"""
from __future__ import annotations

import jax.numpy as jnp
from jax.typing import ArrayLike

from . import readings, validate
from .physics.fin import FIN_DENSITY, WATER_DENSITY, joint_share, rectangular_fin
from .physics.model import MAX_SEGMENTS, NO_RATE_LIMIT, Body, ElectromagneticActuator, Fish, Servo
from .units import CM, GPA


def servo_prototype_body() -> Body:
    """The chapter-3/4 servo prototype: 14 cm body (Fig. 3.2), ~0.23 kg."""
    # ellipsoid 14 x 5.5 x 5.5 cm: volume 222 cm^3 -> 0.22 kg; J_b = m (a^2 + b^2) / 5
    return Body(
        surge_mass=0.25,  # kg: 0.222 body + 10 % added (slender-body estimate)
        sway_mass=0.45,  # kg: 0.222 body + ~100 % added
        yaw_inertia=8.0e-4,  # kg m^2: 4.0e-4 body + ~100 % added
        wetted_area=0.025,  # m^2: ellipsoid surface ~ 2.5e-2 m^2
        drag_coefficient=readings.get("prototype_drag"),  # -: calibrated on Table 3.1's 0.9 Hz speed (docs/model.md)
        lift_coefficient=4.0,  # 1/rad: Wang & Tan report C_L of order 4
        yaw_drag=5.0e-4,  # kg m^2: order of Wang & Tan's K_D for a 15-20 cm fish
        hinge_offset=0.07,  # m: centre of mass to the tail hinge, half the body length
    )


def servo_prototype(n_segments: int = 3, modulus: ArrayLike | None = 1.9 * GPA, **fin_kwargs) -> Fish:
    """Chapter-3 servo prototype with its 8.0 x 2.5 x 0.1 cm fin (section 3.1.1).

    Default modulus 1.9 GPa (the simulator optimum reported in section 3.2.1); 3 segments
    as in the chapter-3 simulator. Pass ``stiffness=`` (N m/rad) instead of ``modulus``.
    ``n_segments``: 1..MAX_SEGMENTS (15).
    """
    if "stiffness" in fin_kwargs:
        modulus = None
    fin = rectangular_fin(8.0 * CM, 2.5 * CM, n_segments, modulus=modulus, **fin_kwargs)
    return Fish(body=servo_prototype_body(), fin=fin, servo=chapter3_servo())


def chapter3_servo() -> Servo:
    """The chapter-3 servo (section 3.1.2): +-55 deg and the reading ``servo_rate_limit``
    (``fishjax.readings``; primary ``SERVO_RATE_LIMIT``, 1.79 rad/s)."""
    return Servo(rate_limit=readings.get("servo_rate_limit"))


def simulink_servo() -> Servo:
    """The servo of the text's Simulink model (sections 3.4, 4, 5-7): +-55 deg and no rate
    limit, since "the dynamic model itself does not limit power supplied at the base of the
    caudal fin" (section 4.2; ``NO_RATE_LIMIT``)."""
    return Servo(rate_limit=NO_RATE_LIMIT)


def mfac_fish_body() -> Body:
    """The chapter-6/7 fish: 20 cm overall with a 7.6 cm fin, so a 12.4 cm body."""
    # ellipsoid 12.4 x 4.5 x 5 cm: volume 146 cm^3 -> 0.15 kg
    return Body(
        surge_mass=0.16,  # kg: 0.146 body + 10 % added
        sway_mass=0.29,  # kg: body + ~100 % added
        yaw_inertia=4.0e-4,  # kg m^2: 2.0e-4 body + ~100 % added
        wetted_area=0.018,  # m^2: ellipsoid surface
        drag_coefficient=readings.get("mfac_drag"),  # -: calibrated on the chapter-6 top speed, 15 cm/s
        lift_coefficient=4.0,  # 1/rad
        yaw_drag=3.0e-4,  # kg m^2
        hinge_offset=0.062,  # m: half the body length
    )


def mfac_fish(n_segments: int = 5, length: float = 7.6 * CM, depth: float = 2.5 * CM,
              modulus: ArrayLike | None = 3.0 * GPA, **fin_kwargs) -> Fish:
    """Chapter-6 MFAC fish: 7.6 cm ABS fin, 3.0 GPa (sections 6.2.1-6.2.2); tail up to 3.5 Hz.

    The fin depth is not given for chapter 6: 2.5 cm (the chapter-3 fin's), the deepest that
    keeps 7.6 cm >= 3 x depth (the chapter-7 base fin is 8.0 x 2.6 cm)."""
    fin = rectangular_fin(length, depth, n_segments, modulus=modulus, **fin_kwargs)
    return Fish(body=mfac_fish_body(), fin=fin, servo=simulink_servo())


# The chapter-7 drag coefficient (readings.CALIBRATED["chapter7_drag"]) is calibrated by
# scripts/calibrate.py so the best gait of the 8.0 x 2.6 cm, 3.0 GPa base fin (3 segments,
# amplitude <= 55 deg, 1-3 Hz grid, 15 s swims) reaches the ~22 cm/s of section 7.1
# (docs/chapter7.md). The chapter-6 value is calibrated to that chapter's 15 cm/s top speed at
# its NCO's 20 deg; the two chapters' speeds disagree, so each chapter gets its own fitted
# constant and 7.1's speed counts as "calibrated".


def chapter7_fish_body() -> Body:
    """The chapter-6 body with the chapter-7 drag coefficient: the Simulink fish of sections 3.4
    and 7 (the 3.10 baseline and the 7.1 base system both swim ~22 cm/s with a ~8 cm, 3 GPa fin)."""
    return mfac_fish_body().replace(drag_coefficient=readings.get("chapter7_drag"))


def chapter7_fish(length=8.0 * CM, depth=2.6 * CM, modulus=3.0 * GPA, n_segments: int = 3) -> Fish:
    """Chapter-7 fish: the chapter-6 body with the chapter-7 drag coefficient and a rectangular
    fin ``length`` x ``depth`` m at ``modulus`` Pa (base 8.0 x 2.6 cm, 3.0 GPa, Table 7.2).
    Leaves may be arrays (a batch of fins). The length >= 3 x depth limit of the fin model is
    not enforced here: the chapter-7 feasibility test (``fishjax.modes``) reports it."""
    fin = rectangular_fin(length, depth, n_segments, modulus=modulus, min_aspect=0.0)
    return Fish(body=chapter7_fish_body(), fin=fin, servo=simulink_servo())


def electromagnetic_fish_body() -> Body:
    """The chapter-5 small electromagnetic fish (Fig. 5.1): rubber-cast body around a PCB
    and a 150 mAh LiPo cell, ~7 cm long (ours: the dissertation gives no dimensions)."""
    # ellipsoid 7.0 x 2.2 x 2.8 cm: volume 22.6 cm^3 -> 23 g (Ecoflex ~1.07 g/cm^3, trimmed
    # to neutral buoyancy); J_b = m (a^2 + b^2) / 5 = 6.1e-6 kg m^2
    return Body(
        surge_mass=0.025,  # kg: 0.023 body + 10 % added (slender-body estimate)
        sway_mass=0.045,  # kg: body + ~100 % added
        yaw_inertia=1.2e-5,  # kg m^2: 6.1e-6 body + ~100 % added
        wetted_area=4.5e-3,  # m^2: ellipsoid surface (Thomsen's approximation)
        drag_coefficient=readings.get("electromagnetic_drag"),  # -: calibrated on the Table 5.2 Best Speed design
        lift_coefficient=4.0,  # 1/rad: as the other presets (Wang & Tan order)
        yaw_drag=1.6e-5,  # kg m^2: the 14 cm prototype's 5e-4 scaled by length^5
        hinge_offset=0.035,  # m: half the body length
    )


MAX_JOINT_HZ = 50.0  # Hz: passive joints stiffer than this act rigid at <= 5 Hz (docs/chapter5.md)


def electromagnetic_fish(length=3.4e-2, height=1.0e-2, spring=5e-5, n_segments: int = 3, *,
                         actuator: ElectromagneticActuator | None = None, max_joint_hz: float = MAX_JOINT_HZ,
                         **fin_kwargs) -> Fish:
    """Chapter-5 small fish: fin ``length`` x ``height`` (m; Table 5.1: 1-4 cm x 0.3-1.3 cm)
    with spring coefficient ``spring`` (N m/rad, Table 5.1: 5e-5 to 1e-1; the chapter-3
    meaning: each of the N-1 joints gets (N-1) x spring) on an ``ElectromagneticActuator``.

    Defaults: the converged chapter-5 fin (about 3.4 x 1 cm, the softest spring, section
    5.2). Each joint's stiffness is capped so its local natural frequency stays below
    ``max_joint_hz``: above that, a joint is rigid at drive frequencies <= 5 Hz and only
    makes the ODE stiff (the 1e-1 N m/rad end of Table 5.1 on a 1 cm fin rings at ~10 kHz).
    Any leaf may be an array (a batch). The surface area should stay below about 5 cm^2
    (section 5.1.5); the Table 5.1 ranges with length >= 3 height keep it below 5.2 cm^2.
    """
    n_segments = validate.count("n_segments", n_segments, 1, MAX_SEGMENTS)
    if validate.check("max_joint_hz", max_joint_hz, validate.positive("Hz"), scalar=True) is None:
        raise validate.ParameterTypeError(f"max_joint_hz must be a concrete number of Hz, got {max_joint_hz!r}")
    for name, value, unit in (("length", length, "m"), ("height", height, "m"), ("spring", spring, "N m/rad")):
        validate.check(name, value, validate.positive(unit))  # a traced value: left to validate.within
    length, height, spring = (jnp.asarray(v, float) for v in (length, height, spring))
    if n_segments > 1:  # cap: each joint's K <= I_seg (2 pi f_max)^2, I_seg of one segment about its joint
        thickness = fin_kwargs.get("thickness", 1e-3)
        line_mass = 0.25 * jnp.pi * WATER_DENSITY * height**2 + fin_kwargs.get("density", FIN_DENSITY) * height * thickness
        inertia = line_mass * (length / n_segments) ** 3 / 3.0
        spring = jnp.minimum(spring, inertia * (2 * jnp.pi * max_joint_hz) ** 2 / joint_share(n_segments))
    fin = rectangular_fin(length, height, n_segments, stiffness=spring, **fin_kwargs)
    if actuator is None:
        actuator = ElectromagneticActuator(rotor_inertia=readings.get("rotor_inertia"))
    return Fish(electromagnetic_fish_body(), fin, actuator)


PRESETS = {
    "servo_prototype": servo_prototype,
    "mfac_fish": mfac_fish,
    "electromagnetic_fish": electromagnetic_fish,
    "chapter7_fish": chapter7_fish,
}
