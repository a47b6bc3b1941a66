"""Physics: the fish and aquatic-robot equations, fin construction and the integrator (the
loops that run them: ``fishjax.loops``)."""
from . import aquatic
from .articulated import dynamics
from .fin import aspect_margin, irregular_fin, joint_rates, rectangular_fin, segment_fin, spring_coefficient
from .integrator import DEFAULT_DT, rk4_step, stable_dt
from .model import Body, ElectromagneticActuator, Fin, Fish, Servo

__all__ = ["aquatic", "aspect_margin", "irregular_fin", "joint_rates", "rectangular_fin", "segment_fin",
           "spring_coefficient", "Body", "ElectromagneticActuator", "Fin", "Fish", "Servo", "dynamics", "DEFAULT_DT",
           "rk4_step", "stable_dt"]
