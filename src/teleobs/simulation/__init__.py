"""The closed loop: build a teleoperator from a scenario, run it, keep the trajectory."""

from .build import build
from .runner import check_health, simulate
from .system import StepRecord, TeleopState, TeleopSystem, init, step
from .trajectory import SIGNALS, Trajectory

__all__ = ["SIGNALS", "StepRecord", "TeleopState", "TeleopSystem", "Trajectory", "build",
           "check_health", "init", "simulate", "step"]
