"""Named robot presets. Every constant with its unit and source.

The dissertation gives fin dimensions, materials and actuator limits but no body constants
(model-notes §1). Body constants below are ours: sized from the robots' dimensions as
neutrally buoyant ellipsoids (mass = 1000 kg/m^3 x volume), added masses from slender-body
estimates (surge ~10 %, sway ~100 % of the body mass, yaw ~100 % of the body inertia), in the
ranges of the tail-actuated fish of Wang & Tan (Mechatronics 2013, IEEE T-RO 2015), with
C_D calibrated so the dissertation's headline speeds come out in range (docs/model.md).
"""
from __future__ import annotations

from .physics.fin import rectangular_fin
from .physics.model import Body, Fish, Servo
from .units import CM, GPA


def servo_prototype_body() -> Body:
    """The chapter-3/4 servo prototype: 14 cm body (Fig. 3.2), ~0.23 kg."""
    # ellipsoid 14 x 5.5 x 5.5 cm: volume 222 cm^3 -> 0.22 kg; J_b = m (a^2 + b^2) / 5
    return Body(
        surge_mass=0.25,  # kg: 0.222 body + 10 % added (slender-body estimate)
        sway_mass=0.45,  # kg: 0.222 body + ~100 % added
        yaw_inertia=8.0e-4,  # kg m^2: 4.0e-4 body + ~100 % added
        wetted_area=0.025,  # m^2: ellipsoid surface ~ 2.5e-2 m^2
        drag_coefficient=0.90,  # -: calibrated (docs/model.md)
        lift_coefficient=4.0,  # 1/rad: Wang & Tan report C_L of order 4
        yaw_drag=5.0e-4,  # kg m^2: order of Wang & Tan's K_D for a 15-20 cm fish
        hinge_offset=0.07,  # m: centre of mass to the tail hinge, half the body length
    )


def servo_prototype(n_segments: int = 3, modulus: float = 1.9 * GPA, **fin_kwargs) -> Fish:
    """Chapter-3 servo prototype with its 8.0 x 2.5 x 0.1 cm fin (section 3.1.1).

    Default modulus 1.9 GPa (the simulator optimum reported in section 3.2.1); 3 segments
    as in the chapter-3 simulator. Pass ``stiffness=`` (N m/rad) instead of ``modulus``.
    """
    if "stiffness" in fin_kwargs:
        modulus = None
    fin = rectangular_fin(8.0 * CM, 2.5 * CM, n_segments, modulus=modulus, **fin_kwargs)
    return Fish(body=servo_prototype_body(), fin=fin, servo=Servo())


def mfac_fish_body() -> Body:
    """The chapter-6/7 fish: 20 cm overall with a 7.6 cm fin, so a 12.4 cm body."""
    # ellipsoid 12.4 x 4.5 x 5 cm: volume 146 cm^3 -> 0.15 kg
    return Body(
        surge_mass=0.16,  # kg: 0.146 body + 10 % added
        sway_mass=0.29,  # kg: body + ~100 % added
        yaw_inertia=4.0e-4,  # kg m^2: 2.0e-4 body + ~100 % added
        wetted_area=0.018,  # m^2: ellipsoid surface
        drag_coefficient=0.10,  # -: calibrated to ~22 cm/s for the chapter-7 fin (docs/model.md)
        lift_coefficient=4.0,  # 1/rad
        yaw_drag=3.0e-4,  # kg m^2
        hinge_offset=0.062,  # m: half the body length
    )


def mfac_fish(n_segments: int = 5, length: float = 7.6 * CM, depth: float = 2.5 * CM,
              modulus: float = 3.0 * GPA, **fin_kwargs) -> Fish:
    """Chapter-6 MFAC fish: 7.6 cm ABS fin, 3.0 GPa (sections 6.2.1-6.2.2); tail up to 3.5 Hz.

    The fin depth is not given for chapter 6: 2.5 cm (the chapter-3 fin's), the deepest that
    keeps 7.6 cm >= 3 x depth (the chapter-7 base fin is 8.0 x 2.6 cm)."""
    fin = rectangular_fin(length, depth, n_segments, modulus=modulus, **fin_kwargs)
    return Fish(body=mfac_fish_body(), fin=fin, servo=Servo())


PRESETS = {
    "servo_prototype": servo_prototype,
    "mfac_fish": mfac_fish,
}
