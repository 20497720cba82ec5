"""Controllers: they see estimates and delivered packets only, never a true force.

Protocol (`Controller`): ``state = c.init()``, then once per sample
``state, tau = c.step(state, t, estimate, packet)``: the torque to hold over ``[t, t + dt)``
from this side's `ForceEstimate` and the last packet the channel delivered from the other side.
"""

from typing import Any, Protocol

from .._types import Vector
from ..observers import ForceEstimate
from .master_force import MasterForceController, MasterGains, MasterState
from .master_task import MasterTaskController, TaskGains, TaskState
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
CONTROLLERS = {"master-force": MasterForceController, "master-task": MasterTaskController,
               "slave-position": SlavePositionController}
#: ``controller.master.law`` -> the master's law in `CONTROLLERS`
MASTER_LAWS = {"joint": "master-force", "task": "master-task"}

__all__ = ["CONTROLLERS", "MASTER_LAWS", "Controller", "MasterForceController", "MasterGains",
           "MasterState", "MasterTaskController", "SlaveGains", "SlavePositionController",
           "TaskGains", "TaskState"]
