"""Compiled twins of `teleobs.observers.ekf` (``propagate``, ``correct``, ``nis``) for any
state size, used by ``engine="fast"`` for robots the compiled loop does not cover (URDF arms).

Same signatures and the same mathematics as the readable functions, which stay the
reference: the drift and its Jacobian still come from Python (Pinocchio), only the matrix
arithmetic around them is compiled. The measurement matrix must be ``H = [I 0]`` (the EAOB's:
the first ``k`` states are measured). ``tests/simulation/test_robots.py`` holds a Panda run
with these kernels to the readable one.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from .._types import Matrix, Vector
from .loop import _symmetrise


@njit(cache=True)
def _cov_deriv(F, P, Q, out):
    """``out = F P + (F P)ᵀ + Q``."""
    n = P.shape[0]
    FP = F @ P
    for i in range(n):
        for k in range(n):
            out[i, k] = (FP[i, k] + FP[k, i]) + Q[i, k]


@njit(cache=True)
def _stage(x, P, kx, kp, c, xs, Ps):
    """``xs = x + c kx``, ``Ps = P + c kp``."""
    n = x.size
    for i in range(n):
        xs[i] = x[i] + c * kx[i]
        for k in range(n):
            Ps[i, k] = P[i, k] + c * kp[i, k]


@njit(cache=True)
def _finish(x, P, kx, kp, h):
    """The RK4 combination of the four stages (``kx`` (4, n), ``kp`` (4, n, n))."""
    n = x.size
    w = h / 6.0
    xn = np.empty(n)
    Pn = np.empty((n, n))
    for i in range(n):
        xn[i] = x[i] + w * (kx[0, i] + 2.0 * kx[1, i] + 2.0 * kx[2, i] + kx[3, i])
        for k in range(n):
            Pn[i, k] = P[i, k] + w * (kp[0, i, k] + 2.0 * kp[1, i, k] + 2.0 * kp[2, i, k]
                                      + kp[3, i, k])
    return xn, Pn


def propagate(mean: Vector, cov: Matrix, drift_jac: Callable, Q: Matrix, dt: float,
              substeps: int) -> tuple[Vector, Matrix]:
    """`observers.ekf.propagate` with compiled arithmetic."""
    n = mean.size
    h = dt / substeps
    x, P = mean, cov
    kx = np.empty((4, n))
    kp = np.empty((4, n, n))
    xs = np.empty(n)
    Ps = np.empty((n, n))
    for _ in range(substeps):
        f, F = drift_jac(x)
        kx[0] = f
        _cov_deriv(F, P, Q, kp[0])
        for stage, c in ((1, 0.5 * h), (2, 0.5 * h), (3, h)):
            _stage(x, P, kx[stage - 1], kp[stage - 1], c, xs, Ps)
            f, F = drift_jac(xs)
            kx[stage] = f
            _cov_deriv(F, Ps, Q, kp[stage])
        x, P = _finish(x, P, kx, kp, h)
    _symmetrise(P)
    return x, P


@njit(cache=True)
def _correct(x, P, y, R):
    k = y.size
    n = x.size
    S = P[:k, :k] + R
    # K = P Hᵀ S⁻¹ (S symmetric: solve instead of inverting)
    K = np.linalg.solve(S, P[:k, :].copy()).T.copy()
    r = y - x[:k]
    xn = x + K @ r
    # Joseph: P = (I − K H) P (I − K H)ᵀ + K R Kᵀ, with H = [I 0]
    A = -K @ np.eye(k, n)
    for i in range(n):
        A[i, i] += 1.0
    Pn = A @ P @ A.T + K @ R @ K.T
    _symmetrise(Pn)
    return xn, Pn, r


def correct(mean: Vector, cov: Matrix, y: Vector, H: Matrix, R: Matrix
            ) -> tuple[Vector, Matrix, Vector]:
    """`observers.ekf.correct` with compiled arithmetic (``H = [I 0]``)."""
    return _correct(mean, cov, np.ascontiguousarray(y, dtype=float), R)


@njit(cache=True)
def _nis(x, P, y, R):
    k = y.size
    r = y - x[:k]
    return r @ np.linalg.solve(P[:k, :k] + R, r)


def nis(mean: Vector, cov: Matrix, y: Vector, H: Matrix, R: Matrix) -> float:
    """`observers.ekf.nis` with compiled arithmetic (``H = [I 0]``)."""
    return float(_nis(mean, cov, np.ascontiguousarray(y, dtype=float), R))


__all__ = ["correct", "nis", "propagate"]
