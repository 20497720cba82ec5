"""Exogenous physical agents: the operator's hand and the remote environment.

Every agent has one signature, ``force(t, z, zdot) -> f``: the end-effector force (N, (m,)) it
exerts at time ``t`` (s) on an end effector at ``z`` (m) moving at ``zdot`` (m/s), and names its
kernel (``kind``, ``params`` of `forces.agent_force`). Agents are pure; the plant evaluates them
inside its integrator. True forces reach the plants and the record, never a controller.
"""

from typing import Protocol

from .._types import Vector
from .environment import Spring, Wall
from .forces import agent_force
from .operator import FilteredStep, Impedance


class Agent(Protocol):
    """Anything that pushes on an end effector."""

    kind: int

    @property
    def params(self) -> Vector:
        """The parameters of its kernel."""
        ...

    def force(self, t: float, z: Vector, zdot: Vector) -> Vector:
        """End-effector force in N."""
        ...


#: the registries of `operator.kind` and `environment.kind`
OPERATORS = {"force": FilteredStep, "impedance": Impedance}
ENVIRONMENTS = {"spring": Spring, "wall": Wall}

__all__ = ["ENVIRONMENTS", "OPERATORS", "Agent", "FilteredStep", "Impedance", "Spring", "Wall",
           "agent_force"]
