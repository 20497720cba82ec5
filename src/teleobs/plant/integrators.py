"""The classical Runge–Kutta scheme (RK4), written once as kernels that every integrator of
teleobs uses: the plants, the Nicosia observer and the EAOB's mean and covariance.

The plant is integrated between samples with the torque held (zero-order hold); a fixed step
keeps every run bit-for-bit reproducible and the cost per sample constant. RK4 has a local error
``O(h⁵)``; `tests/plant/test_plant.py` measures the error against scipy's DOP853 at tight
tolerance. A stage ``s`` (0-3) is evaluated at ``t + NODES[s] h``, ``x + NODES[s] h K[s−1]``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._jit import njit
from .._types import Vector

#: the stages' nodes: c_s of the Butcher tableau
NODES = (0.0, 0.5, 0.5, 1.0)


@njit(inline="always")
def rk4_point(x, k, c, out, size):
    """``out = x + c k``: the point of the next stage (vectors of ``size``)."""
    for i in range(size):
        out[i] = x[i] + c * k[i]


@njit(inline="always")
def rk4_combine(x, K, h, size):
    """``x ← x + (h/6) (K₀ + 2 K₁ + 2 K₂ + K₃)`` in place (``K`` (4, size))."""
    w = h / 6.0
    for i in range(size):
        x[i] = x[i] + w * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])


Rhs = Callable[[float, Vector], Vector]


def integrate(f: Rhs, t: float, x: Vector, dt: float, substeps: int) -> Vector:
    """Integrate ``ẋ = f(t, x)`` over ``[t, t + dt]`` with ``substeps`` RK4 steps (a new
    array; ``f`` any Python function)."""
    x = np.array(x, dtype=float)
    h = dt / substeps
    K = np.empty((4, x.size))
    point = np.empty(x.size)
    for i in range(substeps):
        ti = t + i * h
        for s in range(4):
            if s:
                rk4_point(x, K[s - 1], NODES[s] * h, point, x.size)
            K[s] = f(ti + NODES[s] * h, x if s == 0 else point)
        rk4_combine(x, K, h, x.size)
    return x


__all__ = ["NODES", "integrate", "rk4_combine", "rk4_point"]
