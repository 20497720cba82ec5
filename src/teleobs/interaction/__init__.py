"""Exogenous physical agents: the operator's hand and the remote environment.

Every agent has one signature, ``force(t, z, zdot) -> f``: the end-effector force (N, (m,)) it
exerts at time ``t`` (s) on an end effector at ``z`` (m) moving at ``zdot`` (m/s). Agents are
pure; the plant evaluates them inside its integrator. True forces reach the plants and the
record, never a controller.
"""

from typing import Protocol

from .._types import Vector
from .environment import Spring, Wall
from .operator import FilteredStep


class Agent(Protocol):
    """Anything that pushes on an end effector."""

    def force(self, t: float, z: Vector, zdot: Vector) -> Vector:
        """End-effector force in N."""
        ...


__all__ = ["Agent", "FilteredStep", "Spring", "Wall"]
