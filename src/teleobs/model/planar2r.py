"""The paper's planar two-link arm, Section 4.1, eqs. (15)-(16), in closed form.

Point masses ``m1``, ``m2`` at the ends of links of lengths ``l1``, ``l2``; inertial parameters
``θ = [m1 l1², m2 l2²]`` (kg·m²). With ``ρ = l1 / l2``:

    M(q, θ) = [[θ1 + θ2 (1 + ρ² + 2ρ c2),  θ2 (1 + ρ c2)],
               [θ2 (1 + ρ c2),             θ2          ]]
    C(q, v, θ) = h [[−v2, −(v1 + v2)], [v1, 0]],   h = ρ θ2 s2
    g(q, θ) = −(θ1 / l1²) J1(q)ᵀ g_w − (θ2 / l2²) J(q)ᵀ g_w
    Z(q) = [l1 c1 + l2 c12, l1 s1 + l2 s12]                                        (16)

``g_w`` is the world-frame gravity acceleration in the arm's plane (``(0, 0)`` for the paper's
horizontal plane, ``(0, −9.81)`` for a vertical plane), ``J1`` the Jacobian of the elbow.
For ``l1 = l2`` this ``M`` is the paper's (15). The paper prints a different factorisation ``V``
of the Coriolis term with the same product ``V v = C v = [−h (2 v1 v2 + v2²), h v1²]``; ``C``
here is the Christoffel one, so ``Ṁ − 2C`` is skew-symmetric. Every term is linear in ``θ``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._types import Matrix, Vector
from .base import (
    DynamicsDerivatives,
    ForceDynamicsDerivatives,
    force_dynamics_derivatives,
    force_forward_dynamics,
)


@dataclass(frozen=True, slots=True)
class Planar2R:
    """Closed-form model of the paper's 2-DOF planar arm (see the module docstring).

    Parameters
    ----------
    link_lengths : (l1, l2) in metres, both > 0.
    gravity_vector : world-frame gravity acceleration ``(gx, gy)`` in the plane of motion, m/s².
    """

    link_lengths: tuple[float, float] = (1.0, 1.0)
    gravity_vector: tuple[float, float] = (0.0, 0.0)

    @property
    def nq(self) -> int:
        """Two joints."""
        return 2

    @property
    def n_task(self) -> int:
        """Planar end-effector position and force."""
        return 2

    @property
    def n_theta(self) -> int:
        """``θ = [m1 l1², m2 l2²]``."""
        return 2

    # -- kinematics ------------------------------------------------------------------------
    # Inputs are unpacked to Python floats once: scalar arithmetic on numpy scalars is ~10x
    # slower, and these functions run tens of times per sample.

    def forward_kinematics(self, q: Vector) -> Vector:
        """End-effector position (16), m."""
        l1, l2 = self.link_lengths
        q1, q2 = q.tolist()
        return np.array([l1 * math.cos(q1) + l2 * math.cos(q1 + q2),
                         l1 * math.sin(q1) + l2 * math.sin(q1 + q2)])

    def jacobian(self, q: Vector) -> Matrix:
        """``J = ∂Z/∂q`` of (16); ``det J = l1 l2 sin q2``."""
        l1, l2 = self.link_lengths
        q1, q2 = q.tolist()
        s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
        return np.array([[-l1 * s1 - l2 * s12, -l2 * s12],
                         [l1 * c1 + l2 * c12, l2 * c12]])

    def jacobian_transpose_derivative(self, q: Vector, f: Vector) -> Matrix:
        """``∂(Jᵀ f)/∂q``: the Hessian of ``f·Z(q)``, hence symmetric."""
        l1, l2 = self.link_lengths
        q1, q2 = q.tolist()
        f1, f2 = f.tolist()
        s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
        d11 = -(f1 * (l1 * c1 + l2 * c12) + f2 * (l1 * s1 + l2 * s12))
        d22 = -(f1 * l2 * c12 + f2 * l2 * s12)
        return np.array([[d11, d22], [d22, d22]])

    # -- dynamics terms ----------------------------------------------------------------------

    def _mass(self, c2: float, t1: float, t2: float) -> tuple[float, float, float]:
        rho = self.link_lengths[0] / self.link_lengths[1]
        return t1 + t2 * (1.0 + rho * rho + 2.0 * rho * c2), t2 * (1.0 + rho * c2), t2

    def mass_matrix(self, q: Vector, theta: Vector) -> Matrix:
        """``M(q, θ)`` of (15)."""
        t1, t2 = theta.tolist()
        m11, m12, m22 = self._mass(math.cos(float(q[1])), t1, t2)
        return np.array([[m11, m12], [m12, m22]])

    def coriolis_matrix(self, q: Vector, v: Vector, theta: Vector) -> Matrix:
        """Christoffel ``C(q, v, θ)``; ``C v`` equals the paper's ``V v``."""
        v1, v2 = v.tolist()
        h = self.link_lengths[0] / self.link_lengths[1] * float(theta[1]) * math.sin(float(q[1]))
        return np.array([[-h * v2, -h * (v1 + v2)], [h * v1, 0.0]])

    def _gravity_basis(self, q1: float, q2: float) -> tuple[float, float, float]:
        """Gravity torques per unit θ: ``g = θ1 [b1, 0] + θ2 [b2, b3]``."""
        l1, l2 = self.link_lengths
        gx, gy = self.gravity_vector
        if gx == 0.0 and gy == 0.0:
            return 0.0, 0.0, 0.0
        s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
        # −(1/l1²) J1ᵀ g_w, J1 = [[−l1 s1, 0], [l1 c1, 0]]
        b1 = (s1 * gx - c1 * gy) / l1
        # −(1/l2²) Jᵀ g_w
        b2 = -((-l1 * s1 - l2 * s12) * gx + (l1 * c1 + l2 * c12) * gy) / (l2 * l2)
        b3 = -(-l2 * s12 * gx + l2 * c12 * gy) / (l2 * l2)
        return b1, b2, b3

    def gravity(self, q: Vector, theta: Vector) -> Vector:
        """``g(q, θ)``; zero in the paper's horizontal plane."""
        t1, t2 = theta.tolist()
        b1, b2, b3 = self._gravity_basis(*q.tolist())
        return np.array([t1 * b1 + t2 * b2, t2 * b3])

    def _gravity_dq(self, q1: float, q2: float, t1: float,
                    t2: float) -> tuple[float, float, float, float]:
        l1, l2 = self.link_lengths
        gx, gy = self.gravity_vector
        if gx == 0.0 and gy == 0.0:
            return 0.0, 0.0, 0.0, 0.0
        s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
        # ∂g/∂q = −(θ1/l1²) ∂(J1ᵀ g_w)/∂q − (θ2/l2²) ∂(Jᵀ g_w)/∂q
        e1 = -(t1 / (l1 * l1)) * (-l1 * c1 * gx - l1 * s1 * gy)
        h11 = -(gx * (l1 * c1 + l2 * c12) + gy * (l1 * s1 + l2 * s12))
        h22 = -(gx * l2 * c12 + gy * l2 * s12)
        k = -t2 / (l2 * l2)
        return e1 + k * h11, k * h22, k * h22, k * h22

    def _nle(self, q1: float, q2: float, v1: float, v2: float, t1: float,
             t2: float) -> tuple[float, float]:
        h = self.link_lengths[0] / self.link_lengths[1] * t2 * math.sin(q2)
        b1, b2, b3 = self._gravity_basis(q1, q2)
        return (-h * (2.0 * v1 * v2 + v2 * v2) + t1 * b1 + t2 * b2, h * v1 * v1 + t2 * b3)

    def nonlinear_effects(self, q: Vector, v: Vector, theta: Vector) -> Vector:
        """``C(q, v, θ) v + g(q, θ)``."""
        return np.array(self._nle(*q.tolist(), *v.tolist(), *theta.tolist()))

    def inverse_dynamics(self, q: Vector, v: Vector, a: Vector, theta: Vector) -> Vector:
        """``τ = M a + C v + g``."""
        q1, q2 = q.tolist()
        t1, t2 = theta.tolist()
        a1, a2 = a.tolist()
        m11, m12, m22 = self._mass(math.cos(q2), t1, t2)
        n1, n2 = self._nle(q1, q2, *v.tolist(), t1, t2)
        return np.array([m11 * a1 + m12 * a2 + n1, m12 * a1 + m22 * a2 + n2])

    def _accel(self, q1: float, q2: float, v1: float, v2: float, tau1: float, tau2: float,
               t1: float, t2: float) -> tuple[float, float, float, float, float, float]:
        """``a`` by the 2×2 closed-form inverse; also returns ``M⁻¹`` as (i11, i12, i22)."""
        m11, m12, m22 = self._mass(math.cos(q2), t1, t2)
        n1, n2 = self._nle(q1, q2, v1, v2, t1, t2)
        det = m11 * m22 - m12 * m12
        i11, i12, i22 = m22 / det, -m12 / det, m11 / det
        b1, b2 = tau1 - n1, tau2 - n2
        return i11 * b1 + i12 * b2, i12 * b1 + i22 * b2, i11, i12, i22, det

    def forward_dynamics(self, q: Vector, v: Vector, tau: Vector, theta: Vector) -> Vector:
        """``a = M⁻¹ (τ − C v − g)`` by the 2×2 closed-form inverse."""
        a1, a2, *_ = self._accel(*q.tolist(), *v.tolist(), *tau.tolist(), *theta.tolist())
        return np.array([a1, a2])

    def _regressor(self, q1: float, q2: float, v1: float, v2: float, a1: float,
                   a2: float) -> tuple[float, float, float]:
        """Non-zero entries ``(y11, y12, y22)`` of ``Y`` (``y21 = 0``)."""
        rho = self.link_lengths[0] / self.link_lengths[1]
        s2, c2 = math.sin(q2), math.cos(q2)
        b1, b2, b3 = self._gravity_basis(q1, q2)
        y12 = ((1.0 + rho * rho + 2.0 * rho * c2) * a1 + (1.0 + rho * c2) * a2
               - rho * s2 * (2.0 * v1 * v2 + v2 * v2) + b2)
        y22 = (1.0 + rho * c2) * a1 + a2 + rho * s2 * v1 * v1 + b3
        return a1 + b1, y12, y22

    def regressor(self, q: Vector, v: Vector, a: Vector) -> Matrix:
        """``Y(q, v, a)`` with ``M a + C v + g = Y θ``; columns belong to θ1 and θ2."""
        y11, y12, y22 = self._regressor(*q.tolist(), *v.tolist(), *a.tolist())
        return np.array([[y11, y12], [0.0, y22]])

    def force_forward_dynamics(self, q: Vector, v: Vector, tau: Vector, f: Vector,
                               theta: Vector, sign: float) -> Vector:
        """`base.force_forward_dynamics` (composed from the methods here)."""
        return force_forward_dynamics(self, q, v, tau, f, theta, sign)

    def force_dynamics_derivatives(self, q: Vector, v: Vector, tau: Vector, f: Vector,
                                   theta: Vector, sign: float) -> ForceDynamicsDerivatives:
        """`base.force_dynamics_derivatives` (composed from the methods here)."""
        return force_dynamics_derivatives(self, q, v, tau, f, theta, sign)

    def forward_dynamics_derivatives(
        self, q: Vector, v: Vector, tau: Vector, theta: Vector
    ) -> DynamicsDerivatives:
        """Analytic ``∂a/∂q, ∂a/∂v, ∂a/∂τ = M⁻¹, ∂a/∂θ`` at fixed ``τ``.

        From ``M a = τ − C v − g``:
        ``∂a/∂q = −M⁻¹ (∂M/∂q a + ∂(C v)/∂q + ∂g/∂q)``, ``∂a/∂v = −M⁻¹ ∂(C v)/∂v``,
        ``∂a/∂θ = −M⁻¹ Y(q, v, a)`` (the dynamics are linear in θ).
        """
        rho = self.link_lengths[0] / self.link_lengths[1]
        q1, q2 = q.tolist()
        v1, v2 = v.tolist()
        t1, t2 = theta.tolist()
        a1, a2, i11, i12, i22, _ = self._accel(q1, q2, v1, v2, *tau.tolist(), t1, t2)
        h = rho * t2 * math.sin(q2)
        dh = rho * t2 * math.cos(q2)  # ∂h/∂q2
        g11, g12, g21, g22 = self._gravity_dq(q1, q2, t1, t2)
        # inner = ∂M/∂q a + ∂(Cv)/∂q + ∂g/∂q; only q2 enters M and C v:
        # ∂M/∂q2 = [[−2h, −h], [−h, 0]] (h = ρθ2 s2), ∂(Cv)/∂q2 = ∂h/∂q2 [−(2 v1 v2 + v2²), v1²]
        n12 = -h * (2.0 * a1 + a2) - dh * (2.0 * v1 * v2 + v2 * v2) + g12
        n22 = -h * a1 + dh * v1 * v1 + g22
        # ∂(Cv)/∂v = [[−2h v2, −2h (v1 + v2)], [2h v1, 0]]
        w11, w12, w21 = -2.0 * h * v2, -2.0 * h * (v1 + v2), 2.0 * h * v1
        y11, y12, y22 = self._regressor(q1, q2, v1, v2, a1, a2)
        minv = np.array([[i11, i12], [i12, i22]])
        return DynamicsDerivatives(
            a=np.array([a1, a2]),
            da_dq=-(minv @ np.array([[g11, n12], [g21, n22]])),
            da_dv=-(minv @ np.array([[w11, w12], [w21, 0.0]])),
            da_dtau=minv,
            da_dtheta=-(minv @ np.array([[y11, y12], [0.0, y22]])),
        )


__all__ = ["Planar2R"]
