"""Physics: the fish model, fin construction and the integrator."""
from .fin import aspect_margin, irregular_fin, joint_rates, rectangular_fin, segment_fin, spring_coefficient
from .model import Body, ElectromagneticActuator, Fin, Fish, Servo, dynamics
from .simulate import DEFAULT_DT, simulate, stable_dt
from . import aquatic
