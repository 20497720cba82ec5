"""The filter math as small pure functions: state in, state out, nothing hidden.

``drift_jac(x) -> (f(x), F(x))`` is the drift of ``ẋ = f(x)`` (input held) and its exact
Jacobian ``F = ∂f/∂x``. Covariances are kept symmetric after every operation.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._types import Matrix, Vector

DriftJac = Callable[[Vector], tuple[Vector, Matrix]]


def _sym(P: Matrix) -> Matrix:
    return 0.5 * (P + P.T)


def propagate(
    mean: Vector, cov: Matrix, drift_jac: DriftJac, Q: Matrix, dt: float, substeps: int
) -> tuple[Vector, Matrix]:
    """Continuous–discrete EKF prediction over ``dt`` (RK4, ``substeps`` steps).

    ``ẋ = f(x)``, ``Ṗ = F P + P Fᵀ + Q`` with ``Q`` a noise intensity (units²/s); pass a zero
    ``Q`` to propagate ``P`` by the transition matrix alone (``P ← Φ P Φᵀ``).
    """

    def deriv(x: Vector, P: Matrix) -> tuple[Vector, Matrix]:
        f, F = drift_jac(x)
        FP = F @ P
        return f, FP + FP.T + Q

    mean, cov = _rk4_pair(deriv, mean, cov, dt, substeps)
    return mean, _sym(cov)


def kalman_bucy(
    mean: Vector,
    cov: Matrix,
    drift_jac: DriftJac,
    Q: Matrix,
    H: Matrix,
    R_inv: Matrix,
    y: Vector,
    dt: float,
    substeps: int,
) -> tuple[Vector, Matrix]:
    """Integrate the continuous EKF (Kalman–Bucy form) over ``dt`` with ``y`` held.

    ``x̂̇ = f(x̂) + P Hᵀ R⁻¹ (y − H x̂)``                      (8a)/(18a)
    ``Ṗ = F P + P Fᵀ + Q − P Hᵀ R⁻¹ H P``                    (8b)/(18b)
    ``Q``, ``R`` are continuous-time intensities.
    """
    HtRinv = H.T @ R_inv

    def deriv(x: Vector, P: Matrix) -> tuple[Vector, Matrix]:
        f, F = drift_jac(x)
        PHtRinv = P @ HtRinv
        FP = F @ P
        return f + PHtRinv @ (y - H @ x), FP + FP.T + Q - PHtRinv @ (H @ P)

    mean, cov = _rk4_pair(deriv, mean, cov, dt, substeps)
    return mean, _sym(cov)


def correct(
    mean: Vector, cov: Matrix, y: Vector, H: Matrix, R: Matrix
) -> tuple[Vector, Matrix, Vector]:
    """Discrete measurement update in Joseph form; returns ``(mean, cov, innovation)``.

    Joseph form keeps ``P`` symmetric positive semi-definite under round-off, where the short
    form ``(I − K H) P`` does not.
    """
    innovation = y - H @ mean
    PHt = cov @ H.T
    # S = H P Hᵀ + R
    S = H @ PHt + R
    # K = P Hᵀ S⁻¹  (S symmetric: solve instead of inverting)
    K = np.linalg.solve(S, PHt.T).T
    # P = (I − K H) P (I − K H)ᵀ + K R Kᵀ
    IKH = np.eye(mean.size) - K @ H
    cov = IKH @ cov @ IKH.T + K @ R @ K.T
    return mean + K @ innovation, _sym(cov), innovation


def nis(mean: Vector, cov: Matrix, y: Vector, H: Matrix, R: Matrix) -> float:
    """Normalised innovation squared ``rᵀ S⁻¹ r``, ``r = y − H x``, ``S = H P Hᵀ + R``.

    For a consistent filter it is chi-square distributed with ``len(y)`` degrees of freedom,
    which makes it the standard outlier gate (Bar-Shalom, Li & Kirubarajan 2001, §5.4).
    """
    r = y - H @ mean
    S = H @ cov @ H.T + R
    return float(r @ np.linalg.solve(S, r))


def _rk4_pair(deriv, x: Vector, P: Matrix, dt: float, substeps: int) -> tuple[Vector, Matrix]:
    h = dt / substeps
    for _ in range(substeps):
        kx1, kp1 = deriv(x, P)
        kx2, kp2 = deriv(x + 0.5 * h * kx1, P + 0.5 * h * kp1)
        kx3, kp3 = deriv(x + 0.5 * h * kx2, P + 0.5 * h * kp2)
        kx4, kp4 = deriv(x + h * kx3, P + h * kp3)
        x = x + (h / 6.0) * (kx1 + 2.0 * kx2 + 2.0 * kx3 + kx4)
        P = P + (h / 6.0) * (kp1 + 2.0 * kp2 + 2.0 * kp3 + kp4)
    return x, P


__all__ = ["correct", "kalman_bucy", "nis", "propagate"]
