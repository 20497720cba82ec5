"""The remote environment: a spring anchored at ``rest`` (4.3.1), or a one-sided wall.

``f_e = k (Z_s − rest)`` per axis. The paper uses ``k = 5 N/m`` and ``rest = (1, 1) m``; it acts
everywhere (there is no free-space region), so at ``q = 0`` the slave already feels ``(5, −5) N``.
The equations are `forces.agent_force`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import Vector
from .forces import SPRING, WALL, agent_force


@dataclass(frozen=True, slots=True)
class Spring:
    """Stiffness ``stiffness`` (N/m), anchor ``rest`` (m, (m,))."""

    stiffness: float
    rest: Vector

    kind = SPRING

    @property
    def params(self) -> Vector:
        """``[k, rest…]`` (`forces.agent_force`)."""
        return np.array([self.stiffness, *np.asarray(self.rest, dtype=float)])

    def force(self, t: float, z: Vector, zdot: Vector) -> Vector:
        """``k (z − rest)``: the force the slave exerts on the environment, N."""
        out = np.empty(np.size(self.rest))
        z = np.asarray(z, dtype=float)
        agent_force(self.kind, self.params, float(t), z, z, out, out.size)  # no zdot needed
        return out


@dataclass(frozen=True, slots=True)
class Wall:
    """A wall through ``point`` with unit ``normal`` pointing into it (m, (m,)), stiffness
    ``stiffness`` (N/m): ``f_e = k max(0, (z − point)·n) n``, zero in free space."""

    stiffness: float
    point: Vector
    normal: Vector

    kind = WALL

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal", self.normal / np.linalg.norm(self.normal))

    @property
    def params(self) -> Vector:
        """``[k, point…, normal…]`` (`forces.agent_force`)."""
        return np.array([self.stiffness, *np.asarray(self.point, dtype=float),
                         *np.asarray(self.normal, dtype=float)])

    def force(self, t: float, z: Vector, zdot: Vector) -> Vector:
        """The force the slave exerts on the wall, N (along the normal, pushing only)."""
        out = np.empty(np.size(self.point))
        z = np.asarray(z, dtype=float)
        agent_force(self.kind, self.params, float(t), z, z, out, out.size)  # no zdot needed
        return out


__all__ = ["Spring", "Wall"]
