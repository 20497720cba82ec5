"""Small dense linear algebra as compiled kernels, for the vectors and matrices of one arm
(a leaf module). They write into arrays the caller owns and allocate nothing."""

from __future__ import annotations

import math

from ._jit import njit


@njit(inline="always")
def mv(M, x, out):
    """``out = M x``."""
    for i in range(M.shape[0]):
        acc = 0.0
        for j in range(M.shape[1]):
            acc += M[i, j] * x[j]
        out[i] = acc


@njit(inline="always")
def mtv(M, x, out):
    """``out = Mᵀ x``."""
    for j in range(M.shape[1]):
        acc = 0.0
        for i in range(M.shape[0]):
            acc += M[i, j] * x[i]
        out[j] = acc


@njit(inline="always")
def all_finite(x):
    """Whether every entry of the vector ``x`` is finite."""
    for i in range(x.size):
        if not math.isfinite(x[i]):
            return False
    return True


@njit(inline="always")
def symmetrise(P):
    """``P ← (P + Pᵀ) / 2`` in place."""
    n = P.shape[0]
    for i in range(n):
        for k in range(i + 1, n):
            m = 0.5 * (P[i, k] + P[k, i])
            P[i, k] = m
            P[k, i] = m


@njit(inline="always")
def cholesky(L):
    """Factor ``S = L Lᵀ`` in place: ``L`` holds ``S`` and receives the factor in its lower
    triangle (the upper one is left as it was); False if ``S`` is not positive definite."""
    k = L.shape[0]
    for j in range(k):
        d = L[j, j]
        for c in range(j):
            d -= L[j, c] * L[j, c]
        if not d > 0.0:
            return False
        L[j, j] = math.sqrt(d)
        for i in range(j + 1, k):
            e = L[i, j]
            for c in range(j):
                e -= L[i, c] * L[j, c]
            L[i, j] = e / L[j, j]
    return True


@njit(inline="always")
def forward_solve(L, b):
    """``b ← L⁻¹ b`` in place (``L`` lower triangular)."""
    for i in range(L.shape[0]):
        e = b[i]
        for c in range(i):
            e -= L[i, c] * b[c]
        b[i] = e / L[i, i]


@njit(inline="always")
def cholesky_solve(L, b):
    """``b ← (L Lᵀ)⁻¹ b`` in place (``b`` a vector)."""
    k = L.shape[0]
    forward_solve(L, b)
    for i in range(k - 1, -1, -1):
        e = b[i]
        for c in range(i + 1, k):
            e -= L[c, i] * b[c]
        b[i] = e / L[i, i]


__all__ = ["all_finite", "cholesky", "cholesky_solve", "forward_solve", "mtv", "mv", "symmetrise"]
