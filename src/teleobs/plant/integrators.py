"""Fixed-step integrators for ``ẋ = f(t, x)``.

The plant is integrated between samples with the torque held (zero-order hold); a fixed step
keeps every run bit-for-bit reproducible and the cost per sample constant. RK4 has a local error
``O(h⁵)``; `tests/plant/test_plant.py` measures the error against scipy's DOP853 at tight
tolerance.
"""

from __future__ import annotations

from collections.abc import Callable

from .._types import Vector

Rhs = Callable[[float, Vector], Vector]


def rk4_step(f: Rhs, t: float, x: Vector, h: float) -> Vector:
    """One classical Runge–Kutta step of length ``h``."""
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, x + (0.5 * h) * k1)
    k3 = f(t + 0.5 * h, x + (0.5 * h) * k2)
    k4 = f(t + h, x + h * k3)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate(f: Rhs, t: float, x: Vector, dt: float, substeps: int) -> Vector:
    """Integrate over ``[t, t + dt]`` with ``substeps`` RK4 steps."""
    h = dt / substeps
    for i in range(substeps):
        x = rk4_step(f, t + i * h, x, h)
    return x


__all__ = ["integrate", "rk4_step"]
