"""Numba twins of `teleobs.model.planar2r` (same formulas, same operation order, scalars in,
small arrays out). The readable `Planar2R` stays the reference; `tests/fast/` holds them equal.

Parameters ``l1, l2, gx, gy`` are passed to every call (numba has no frozen dataclasses).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def mass(c2, t1, t2, rho):
    """``(M11, M12, M22)``."""
    return t1 + t2 * (1.0 + rho * rho + 2.0 * rho * c2), t2 * (1.0 + rho * c2), t2


@njit(cache=True)
def gravity_basis(q1, q2, l1, l2, gx, gy):
    """Gravity torques per unit θ: ``g = θ1 [b1, 0] + θ2 [b2, b3]``."""
    if gx == 0.0 and gy == 0.0:
        return 0.0, 0.0, 0.0
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    b1 = (s1 * gx - c1 * gy) / l1
    b2 = -((-l1 * s1 - l2 * s12) * gx + (l1 * c1 + l2 * c12) * gy) / (l2 * l2)
    b3 = -(-l2 * s12 * gx + l2 * c12 * gy) / (l2 * l2)
    return b1, b2, b3


@njit(cache=True)
def gravity_dq(q1, q2, t1, t2, l1, l2, gx, gy):
    """Entries of ``∂g/∂q``."""
    if gx == 0.0 and gy == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    e1 = -(t1 / (l1 * l1)) * (-l1 * c1 * gx - l1 * s1 * gy)
    h11 = -(gx * (l1 * c1 + l2 * c12) + gy * (l1 * s1 + l2 * s12))
    h22 = -(gx * l2 * c12 + gy * l2 * s12)
    k = -t2 / (l2 * l2)
    return e1 + k * h11, k * h22, k * h22, k * h22


@njit(cache=True)
def nle(q1, q2, v1, v2, t1, t2, l1, l2, gx, gy):
    """``C v + g``."""
    h = l1 / l2 * t2 * math.sin(q2)
    b1, b2, b3 = gravity_basis(q1, q2, l1, l2, gx, gy)
    return (-h * (2.0 * v1 * v2 + v2 * v2) + t1 * b1 + t2 * b2, h * v1 * v1 + t2 * b3)


@njit(cache=True)
def accel(q1, q2, v1, v2, tau1, tau2, t1, t2, l1, l2, gx, gy):
    """``(a1, a2, i11, i12, i22)``: forward dynamics and ``M⁻¹``."""
    m11, m12, m22 = mass(math.cos(q2), t1, t2, l1 / l2)
    n1, n2 = nle(q1, q2, v1, v2, t1, t2, l1, l2, gx, gy)
    det = m11 * m22 - m12 * m12
    i11, i12, i22 = m22 / det, -m12 / det, m11 / det
    b1, b2 = tau1 - n1, tau2 - n2
    return i11 * b1 + i12 * b2, i12 * b1 + i22 * b2, i11, i12, i22


@njit(cache=True)
def inverse_dynamics(q1, q2, v1, v2, a1, a2, t1, t2, l1, l2, gx, gy):
    """``τ = M a + C v + g``."""
    m11, m12, m22 = mass(math.cos(q2), t1, t2, l1 / l2)
    n1, n2 = nle(q1, q2, v1, v2, t1, t2, l1, l2, gx, gy)
    return m11 * a1 + m12 * a2 + n1, m12 * a1 + m22 * a2 + n2


@njit(cache=True)
def regressor(q1, q2, v1, v2, a1, a2, l1, l2, gx, gy):
    """Non-zero entries ``(y11, y12, y22)`` of ``Y``."""
    rho = l1 / l2
    s2, c2 = math.sin(q2), math.cos(q2)
    b1, b2, b3 = gravity_basis(q1, q2, l1, l2, gx, gy)
    y12 = ((1.0 + rho * rho + 2.0 * rho * c2) * a1 + (1.0 + rho * c2) * a2
           - rho * s2 * (2.0 * v1 * v2 + v2 * v2) + b2)
    y22 = (1.0 + rho * c2) * a1 + a2 + rho * s2 * v1 * v1 + b3
    return a1 + b1, y12, y22


@njit(cache=True)
def fk(q1, q2, l1, l2):
    """End-effector position."""
    return l1 * math.cos(q1) + l2 * math.cos(q1 + q2), l1 * math.sin(q1) + l2 * math.sin(q1 + q2)


@njit(cache=True)
def jacobian(q1, q2, l1, l2):
    """``(J11, J12, J21, J22)``."""
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    return -l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12


@njit(cache=True)
def jtd(q1, q2, f1, f2, l1, l2):
    """``∂(Jᵀ f)/∂q`` entries ``(d11, d22)`` (the matrix is [[d11, d22], [d22, d22]])."""
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    d11 = -(f1 * (l1 * c1 + l2 * c12) + f2 * (l1 * s1 + l2 * s12))
    d22 = -(f1 * l2 * c12 + f2 * l2 * s12)
    return d11, d22


@njit(cache=True)
def mat2(a, b, c, d):
    """A 2×2 array [[a, b], [c, d]]."""
    out = np.empty((2, 2))
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = a, b, c, d
    return out
