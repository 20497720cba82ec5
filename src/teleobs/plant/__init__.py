"""The true arms and their sensors: what the observers cannot see directly."""

from .integrators import integrate
from .robot import JointState, RobotPlant
from .sensors import PositionSensor

__all__ = ["JointState", "PositionSensor", "RobotPlant", "integrate"]
