"""Physics: the fish model, fin construction and the integrator."""
from . import aquatic
from .articulated import dynamics
from .fin import aspect_margin, irregular_fin, joint_rates, rectangular_fin, segment_fin, spring_coefficient
from .model import Body, ElectromagneticActuator, Fin, Fish, Servo
from .simulate import DEFAULT_DT, simulate, stable_dt

__all__ = ["aquatic", "aspect_margin", "irregular_fin", "joint_rates", "rectangular_fin", "segment_fin",
           "spring_coefficient", "Body", "ElectromagneticActuator", "Fin", "Fish", "Servo", "dynamics", "DEFAULT_DT",
           "simulate", "stable_dt"]
