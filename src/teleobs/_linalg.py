"""Small dense linear algebra as compiled kernels, for the vectors and matrices of one arm
(a leaf module). They write into arrays the caller owns and allocate nothing.

Every kernel takes its sizes as arguments instead of reading them from the arrays: the compiled
loop passes the closed-form arm's sizes as constants, and with known trip counts LLVM unrolls
and vectorises the loops (2.5 times faster on the EAOB's 8-state covariance, measured).
"""

from __future__ import annotations

import math

from ._jit import njit


@njit(inline="always")
def mv(M, x, out, rows, cols):
    """``out = M x`` (``M`` rows × cols)."""
    for i in range(rows):
        acc = 0.0
        for j in range(cols):
            acc += M[i, j] * x[j]
        out[i] = acc


@njit(inline="always")
def mtv(M, x, out, rows, cols):
    """``out = Mᵀ x`` (``M`` rows × cols)."""
    for j in range(cols):
        acc = 0.0
        for i in range(rows):
            acc += M[i, j] * x[i]
        out[j] = acc


@njit(inline="always")
def all_finite(x, size):
    """Whether every entry of the vector ``x`` is finite."""
    for i in range(size):
        if not math.isfinite(x[i]):
            return False
    return True


@njit(inline="always")
def symmetrise(P, n):
    """``P ← (P + Pᵀ) / 2`` in place (``P`` n × n)."""
    for i in range(n):
        for k in range(i + 1, n):
            m = 0.5 * (P[i, k] + P[k, i])
            P[i, k] = m
            P[k, i] = m


@njit(inline="always")
def cholesky(L, k, eps=-1.0):
    """Factor ``S = L Lᵀ`` in place (``L`` k × k): ``L`` holds ``S`` and receives the factor in
    its lower triangle (the upper one is left as it was); False if ``S`` is not positive
    definite. With ``eps ≥ 0``, a pivot within ``eps`` of zero is accepted when its column
    below is within ``eps`` of zero too (a state decoupled from the others): ``S`` positive
    semi-definite in that sense."""
    for j in range(k):
        d = L[j, j]
        for c in range(j):
            d -= L[j, c] * L[j, c]
        pivot = d > eps if eps >= 0.0 else d > 0.0
        if not pivot and not (eps >= 0.0 and d >= -eps):
            return False
        L[j, j] = math.sqrt(d) if pivot else 0.0
        for i in range(j + 1, k):
            e = L[i, j]
            for c in range(j):
                e -= L[i, c] * L[j, c]
            if pivot:
                L[i, j] = e / L[j, j]
            elif abs(e) <= eps:
                L[i, j] = 0.0
            else:
                return False
    return True


@njit(inline="always")
def forward_solve(L, b, k):
    """``b ← L⁻¹ b`` in place (``L`` k × k lower triangular)."""
    for i in range(k):
        e = b[i]
        for c in range(i):
            e -= L[i, c] * b[c]
        b[i] = e / L[i, i]


@njit(inline="always")
def cholesky_solve(L, b, k):
    """``b ← (L Lᵀ)⁻¹ b`` in place (``b`` a vector of k)."""
    forward_solve(L, b, k)
    for i in range(k - 1, -1, -1):
        e = b[i]
        for c in range(i + 1, k):
            e -= L[c, i] * b[c]
        b[i] = e / L[i, i]


@njit(inline="always")
def lower_triangularise(A, rows, cols, pivots, v):
    """Right-multiply ``A`` (rows × cols) by an orthogonal matrix so that its first ``pivots``
    rows are lower triangular with a non-negative diagonal (``A[i, j] = 0`` for ``i < j``,
    ``i < pivots``): one Householder reflection a row, on columns ``i … cols−1``, applied to
    rows ``i …`` (the rows above are zero there). ``v`` (cols,) work. The square-root filter's
    array algorithm: ``A Aᵀ`` is unchanged (Golub & Van Loan 2013, §5.1)."""
    for i in range(pivots):
        norm = 0.0
        for j in range(i, cols):
            norm += A[i, j] * A[i, j]
        norm = math.sqrt(norm)
        if norm == 0.0:
            continue
        # v = a + sign(aᵢ)‖a‖ eᵢ takes row i's segment to −sign(aᵢ)‖a‖ eᵢ without cancellation
        alpha = -norm if A[i, i] >= 0.0 else norm
        vv = 0.0
        for j in range(i, cols):
            v[j] = A[i, j]
        v[i] -= alpha
        for j in range(i, cols):
            vv += v[j] * v[j]
        beta = 2.0 / vv
        for r in range(i, rows):
            acc = 0.0
            for j in range(i, cols):
                acc += A[r, j] * v[j]
            acc *= beta
            for j in range(i, cols):
                A[r, j] -= acc * v[j]
        # a column's sign is free (orthogonal): make the diagonal positive
        if alpha < 0.0:
            for r in range(i, rows):
                A[r, i] = -A[r, i]
        for j in range(i + 1, cols):
            A[i, j] = 0.0


__all__ = ["all_finite", "cholesky", "cholesky_solve", "forward_solve", "lower_triangularise",
           "mtv", "mv", "symmetrise"]
