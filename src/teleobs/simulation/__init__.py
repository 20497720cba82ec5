"""The closed loop: build a teleoperator from a scenario, run it on an engine, keep the
trajectory."""

from ..record import SIGNALS, Layout
from .build import build
from .engines import CHOICES as ENGINE_CHOICES
from .engines import ENGINES, EngineError
from .runner import simulate
from .system import TeleopState, TeleopSystem, init, step
from .trajectory import Trajectory

__all__ = ["ENGINES", "ENGINE_CHOICES", "SIGNALS", "EngineError", "Layout", "TeleopState",
           "TeleopSystem", "Trajectory", "build", "init", "simulate", "step"]
