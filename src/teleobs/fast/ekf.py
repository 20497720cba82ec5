"""Compiled twins of `teleobs.observers.ekf` (``propagate``, ``correct``, ``nis``) for any
state size, used by ``engine="fast"`` for robots the compiled loop does not cover (URDF arms).

Same signatures and the same mathematics as the readable functions, which stay the
reference: the drift and its Jacobian still come from Python (Pinocchio), only the matrix
arithmetic around them is compiled. The measurement matrix must be ``H = [I 0]`` (the EAOB's:
the first ``k`` states are measured). ``tests/simulation/test_robots.py`` holds a Panda run
with these kernels to the readable one.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit

from .._types import Matrix, Vector
from .loop import _symmetrise


@njit(cache=True)
def _stage(x, P, Ps, f, F, Q, c, kx, kp, xs_next, Ps_next):
    """One RK4 stage at the point ``(·, Ps)`` whose drift is ``f`` and Jacobian ``F``:
    ``kx = f``, ``kp = F Ps + (F Ps)ᵀ + Q``, then the next stage's point
    ``xs_next = x + c kx``, ``Ps_next = P + c kp`` (``Ps_next`` may be ``Ps``)."""
    n = x.size
    # F Ps, skipping F's zero entries (the EAOB's F is mostly zero rows)
    FP = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            a = F[i, k]
            if a != 0.0:
                for j in range(n):
                    FP[i, j] += a * Ps[k, j]
    for i in range(n):
        kx[i] = f[i]
        for k in range(n):
            kp[i, k] = (FP[i, k] + FP[k, i]) + Q[i, k]
    for i in range(n):
        xs_next[i] = x[i] + c * kx[i]
        for k in range(n):
            Ps_next[i, k] = P[i, k] + c * kp[i, k]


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
        _stage(x, P, P, f, F, Q, 0.5 * h, kx[0], kp[0], xs, Ps)
        for stage, c in ((1, 0.5 * h), (2, h), (3, 0.0)):
            f, F = drift_jac(xs)
            _stage(x, P, Ps, f, F, Q, c, kx[stage], kp[stage], xs, Ps)
        x, P = _finish(x, P, kx, kp, h)
    _symmetrise(P)
    return x, P


@njit(cache=True)
def _spd_solve(S, B):
    """``S⁻¹ B`` for a symmetric ``S`` (k, k) and ``B`` (k, r): Cholesky ``S = L Lᵀ`` and two
    triangular solves, written out (LAPACK through numba costs 5 µs at k = 7, this 0.5 µs);
    LU (``np.linalg.solve``) if ``S`` is not positive definite."""
    k = S.shape[0]
    L = np.zeros((k, k))
    for j in range(k):
        d = S[j, j]
        for c in range(j):
            d -= L[j, c] * L[j, c]
        if not d > 0.0:
            return np.linalg.solve(S, B)
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, k):
            e = S[i, j]
            for c in range(j):
                e -= L[i, c] * L[j, c]
            L[i, j] = e / L[j, j]
    X = B.copy()
    for col in range(X.shape[1]):
        # L z = b, then Lᵀ x = z
        for i in range(k):
            e = X[i, col]
            for c in range(i):
                e -= L[i, c] * X[c, col]
            X[i, col] = e / L[i, i]
        for i in range(k - 1, -1, -1):
            e = X[i, col]
            for c in range(i + 1, k):
                e -= L[c, i] * X[c, col]
            X[i, col] = e / L[i, i]
    return X


@njit(cache=True)
def _correct(x, P, y, R):
    k = y.size
    n = x.size
    # S = H P Hᵀ + R, with H = [I 0]
    S = P[:k, :k] + R
    # K = P Hᵀ S⁻¹ (S symmetric: solve instead of inverting)
    K = _spd_solve(S, P[:k, :].copy()).T.copy()
    r = y - x[:k]
    xn = x.copy()
    for i in range(n):
        for c in range(k):
            xn[i] += K[i, c] * r[c]
    # Joseph, P = (I − K H) P (I − K H)ᵀ + K R Kᵀ, as A = P − K P[:k] = (I − K H) P, then
    # A (I − K H)ᵀ = A − A[:, :k] Kᵀ, plus (K R) Kᵀ
    A = P.copy()
    for i in range(n):
        for c in range(k):
            kc = K[i, c]
            for j in range(n):
                A[i, j] -= kc * P[c, j]
    KR = np.zeros((n, k))
    for i in range(n):
        for c in range(k):
            for d in range(k):
                KR[i, d] += K[i, c] * R[c, d]
    Pn = A.copy()
    for i in range(n):
        for j in range(n):
            s = 0.0
            for c in range(k):
                s += (KR[i, c] - A[i, c]) * K[j, c]
            Pn[i, j] += s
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
    z = _spd_solve(P[:k, :k] + R, r.reshape(k, 1))
    s = 0.0
    for i in range(k):
        s += r[i] * z[i, 0]
    return s


def nis(mean: Vector, cov: Matrix, y: Vector, H: Matrix, R: Matrix) -> float:
    """`observers.ekf.nis` with compiled arithmetic (``H = [I 0]``)."""
    return float(_nis(mean, cov, np.ascontiguousarray(y, dtype=float), R))


__all__ = ["correct", "nis", "propagate"]
