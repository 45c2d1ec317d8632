"""The plant of SPEC section 2: time signals, payload schedules, faulty saturating actuators and
the fractional-order translational dynamics, vectorised over vehicles (NEU, SI units)."""

from __future__ import annotations

from .actuator import Actuator, ActuatorOutput
from .payload import PayloadSchedule
from .plant import FractionalPlant, PlantOutput, PlantParams, hover_force
from .signals import SinusoidSignal

__all__ = [
    "SinusoidSignal",
    "PayloadSchedule",
    "Actuator",
    "ActuatorOutput",
    "PlantParams",
    "PlantOutput",
    "FractionalPlant",
    "hover_force",
]
