"""Controllers: they see estimates and delivered packets only, never a true force.

Protocol (`Controller`): ``state = c.init()``, then once per sample
``state, tau = c.step(state, t, estimate, packet)``: the torque to hold over ``[t, t + dt)``
from this side's `ForceEstimate` and the last packet the channel delivered from the other side.
"""

from typing import Any, Protocol

from .._types import Vector
from ..observers import ForceEstimate
from .master_force import MasterForceController, MasterGains, MasterState
from .slave_position import SlaveGains, SlavePositionController


class Controller(Protocol):
    """One side's control law."""

    def init(self) -> Any:
        """The state at the start."""
        ...

    def step(self, state: Any, t: float, est: ForceEstimate, packet: Any) -> tuple[Any, Vector]:
        """The torque to hold over the next sample period."""
        ...


#: the control laws of each side (the paper's: master force law, slave position law)
CONTROLLERS = {"master-force": MasterForceController, "slave-position": SlavePositionController}

__all__ = ["CONTROLLERS", "Controller", "MasterForceController", "MasterGains", "MasterState",
           "SlaveGains", "SlavePositionController"]
