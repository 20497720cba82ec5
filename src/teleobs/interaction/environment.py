"""The remote environment: a spring anchored at ``rest`` (4.3.1).

``f_e = k (Z_s − rest)`` per axis. The paper uses ``k = 5 N/m`` and ``rest = (1, 1) m``; it acts
everywhere (there is no free-space region), so at ``q = 0`` the slave already feels ``(5, −5) N``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import Vector


@dataclass(frozen=True, slots=True)
class Spring:
    """Stiffness ``stiffness`` (N/m), anchor ``rest`` (m, (m,))."""

    stiffness: float
    rest: Vector

    def force(self, t: float, z: Vector, zdot: Vector) -> Vector:
        """``k (z − rest)``: the force the slave exerts on the environment, N."""
        return self.stiffness * (z - self.rest)


@dataclass(frozen=True, slots=True)
class Wall:
    """A wall through ``point`` with unit ``normal`` pointing into it (m, (m,)), stiffness
    ``stiffness`` (N/m): ``f_e = k max(0, (z − point)·n) n``, zero in free space."""

    stiffness: float
    point: Vector
    normal: Vector

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal", self.normal / np.linalg.norm(self.normal))

    def force(self, t: float, z: Vector, zdot: Vector) -> Vector:
        """The force the slave exerts on the wall, N (along the normal, pushing only)."""
        depth = float((z - self.point) @ self.normal)
        return self.stiffness * max(depth, 0.0) * self.normal


__all__ = ["Spring", "Wall"]
