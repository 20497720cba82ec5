r"""The extended Kalman filter's operations as compiled kernels, for any state size, written for
the structure every observer here has: the first ``n`` states are positions, measured directly
(``H = [I 0]``), the next ``n`` velocities, the rest constant in the drift (force, parameters)::

    F = [[0, I, 0], [A], [0]]        A = ∂a/∂x (n, nx): the acceleration rows

so that ``F P`` needs only ``A P`` and ``F`` is never stored. Used by the EAOB's driver
(`eaob_kernels.eaob_step`) in both engines; `observers.ekf` is the dense numpy oracle the tests
hold these against.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from .._linalg import cholesky, cholesky_solve, forward_solve, lower_triangularise


@njit(inline="always")
def cov_derivative(x, P, a, A, Q, kb, y, Rinv, n, nx, out_x, out_P, AP):
    """``(ẋ, Ṗ)`` of the mean and covariance ODEs at ``(x, P)`` into ``out_x``, ``out_P``::

        ẋ = [v; a; 0],   Ṗ = F P + (F P)ᵀ + Q                        (CD-EKF prediction)
        Kalman–Bucy (``kb``), (8)/(18):  ẋ += K (y − H x),  Ṗ −= K H P,  K = P Hᵀ R⁻¹

    ``a`` (n,) and ``A`` (n, nx) the model's acceleration and its rows (19); ``AP`` (n, nx)
    work.
    """
    for i in range(n):
        out_x[i] = x[n + i]
        out_x[n + i] = a[i]
    for i in range(2 * n, nx):
        out_x[i] = 0.0
    for i in range(n):
        for k in range(nx):
            acc = 0.0
            for j in range(nx):
                acc += A[i, j] * P[j, k]
            AP[i, k] = acc
    # F P has rows 0..n−1 = P's velocity rows, rows n..2n−1 = A P, the rest 0; Ṗ is symmetric
    for i in range(nx):
        for k in range(i, nx):
            u = 0.0
            if i < 2 * n:
                u = P[i + n, k] if i < n else AP[i - n, k]
            w = 0.0
            if k < 2 * n:
                w = P[k + n, i] if k < n else AP[k - n, i]
            val = (u + w) + Q[i, k]
            out_P[i, k] = val
            out_P[k, i] = val
    if kb:
        for i in range(nx):
            # row i of K = P Hᵀ R⁻¹, kept in AP's first row (free now)
            for d in range(n):
                acc = 0.0
                for c in range(n):
                    acc += P[i, c] * Rinv[c, d]
                AP[0, d] = acc
            acc = 0.0
            for d in range(n):
                acc += AP[0, d] * (y[d] - x[d])
            out_x[i] += acc
            for k in range(nx):
                acc = 0.0
                for d in range(n):
                    acc += AP[0, d] * P[d, k]
                out_P[i, k] -= acc


@njit(inline="always")
def _innovation_factor(P, R, L, n):
    """``S = H P Hᵀ + R = L Lᵀ`` into ``L`` (n × n); a numerical error if ``S`` is not
    positive definite."""
    for i in range(n):
        for j in range(n):
            L[i, j] = P[i, j] + R[i, j]
    if not cholesky(L, n):
        raise ValueError("innovation covariance S = H P Hᵀ + R is not positive definite")


@njit(inline="always")
def nis(x, P, y, R, L, r, n):
    """Normalised innovation squared ``rᵀ S⁻¹ r = |L⁻¹ r|²``, ``r = y − H x``,
    ``S = H P Hᵀ + R = L Lᵀ`` (``L`` (n, n), ``r`` (n,) work). For a consistent filter it is
    chi-square with n degrees of freedom: the standard outlier gate (Bar-Shalom, Li &
    Kirubarajan 2001, §5.4)."""
    _innovation_factor(P, R, L, n)
    for i in range(n):
        r[i] = y[i] - x[i]
    forward_solve(L, r, n)
    acc = 0.0
    for i in range(n):
        acc += r[i] * r[i]
    return acc


@njit(inline="always")
def joseph_correct(x, P, y, R, K, L, AP, r, n, nx):
    """Measurement update in Joseph form, in place; ``K`` (nx, 2n) work (``K`` in its first
    ``n`` columns, ``K R`` in the next), ``L`` (n, n), ``AP`` (nx, nx), ``r`` (n,) work::

        S = H P Hᵀ + R,  K = P Hᵀ S⁻¹,  x += K (y − H x),
        P = (I − K H) P (I − K H)ᵀ + K R Kᵀ = A P + (K R − (A P) Hᵀ) Kᵀ,   A = I − K H

    Joseph form keeps ``P`` symmetric positive semi-definite under round-off, where
    ``(I − K H) P`` does not."""
    _innovation_factor(P, R, L, n)
    # K = P Hᵀ S⁻¹: row i solves S kᵢ = P[:n, i] (S symmetric); then K R
    for i in range(nx):
        for c in range(n):
            r[c] = P[c, i]
        cholesky_solve(L, r, n)
        for c in range(n):
            K[i, c] = r[c]
        for d in range(n):
            acc = 0.0
            for c in range(n):
                acc += r[c] * R[c, d]
            K[i, n + d] = acc
    for c in range(n):
        r[c] = y[c] - x[c]
    for i in range(nx):
        acc = 0.0
        for c in range(n):
            acc += K[i, c] * r[c]
        x[i] = x[i] + acc
    # A P = P − K P[:n, :]
    for i in range(nx):
        for k in range(nx):
            acc = P[i, k]
            for c in range(n):
                acc -= K[i, c] * P[c, k]
            AP[i, k] = acc
    # P = A P + (K R − (A P)[:, :n]) Kᵀ, symmetric: the upper triangle, mirrored
    for i in range(nx):
        for k in range(i, nx):
            acc = 0.0
            for c in range(n):
                acc += (K[i, n + c] - AP[i, c]) * K[k, c]
            u = AP[i, k] + acc
            acc = 0.0
            for c in range(n):
                acc += (K[k, n + c] - AP[k, c]) * K[i, c]
            w = AP[k, i] + acc
            P[i, k] = 0.5 * (u + w)
            P[k, i] = P[i, k]


@njit(inline="always")
def covariance_ok(P, L, n):
    """Whether ``P`` (n × n) is a healthy covariance: finite, and its Cholesky factorisation
    (into ``L``) exists with a zero pivot allowed only for a state decoupled from the others (a
    frozen state, zero in ``Q`` and ``P0``); tolerance 1e-14 of the largest variance."""
    eps = 0.0
    for j in range(n):
        if not math.isfinite(P[j, j]):
            return False
        eps = max(eps, abs(P[j, j]))
    for i in range(n):
        for j in range(n):
            L[i, j] = P[i, j]
    return cholesky(L, n, 1e-14 * eps)


@njit
def track_eigenvalues(P, stats):
    """``stats = [smallest eigenvalue, largest condition number]`` of the ``P`` seen so far,
    updated with this ``P``."""
    eig = np.linalg.eigvalsh(P)
    stats[0] = min(stats[0], eig[0])
    stats[1] = max(stats[1], eig[-1] / eig[0] if eig[0] > 0.0 else np.inf)


# -- the square-root form: P = S Sᵀ, S lower triangular, carried instead of P ----------------


@njit(inline="always")
def factor_product(S, P, nx):
    """``P = S Sᵀ`` (``S`` lower triangular, nx × nx)."""
    for i in range(nx):
        for k in range(i + 1):
            acc = 0.0
            for c in range(k + 1):
                acc += S[i, c] * S[k, c]
            P[i, k] = acc
            P[k, i] = acc


@njit(inline="always")
def factor_derivative(S, Pdot, W, X, out, nx):
    """The factor's derivative ``Ṡ = S Φ(S⁻¹ Ṗ S⁻ᵀ)`` into ``out`` for a covariance derivative
    ``Ṗ`` (`cov_derivative`'s): ``Φ`` keeps the strict lower triangle and half the diagonal,
    so that ``Ṡ`` is lower triangular and ``Ṡ Sᵀ + S Ṡᵀ = Ṗ`` (Morf, Lévy & Kailath 1978).
    ``W``, ``X`` (nx, nx) work; ``X`` may be ``Pdot`` itself (read only into ``W``)."""
    # W = S⁻¹ Ṗ by forward substitution, a row at a time (the inner loops contiguous)
    for i in range(nx):
        d = 1.0 / S[i, i]
        for c in range(nx):
            W[i, c] = Pdot[i, c]
        for k in range(i):
            e = S[i, k]
            for c in range(nx):
                W[i, c] -= e * W[k, c]
        for c in range(nx):
            W[i, c] *= d
    # X = S⁻¹ Wᵀ = S⁻¹ Ṗ S⁻ᵀ, symmetric: its lower triangle only, X[k, c] = X[c, k] above it
    for i in range(nx):
        d = 1.0 / S[i, i]
        for c in range(i + 1):
            e = W[c, i]
            for k in range(c):
                e -= S[i, k] * X[c, k]
            for k in range(c, i):
                e -= S[i, k] * X[k, c]
            X[i, c] = e * d
    # Ṡ = S Φ(X), lower triangular
    for i in range(nx):
        for j in range(i + 1):
            acc = 0.5 * S[i, j] * X[j, j]
            for k in range(j + 1, i + 1):
                acc += S[i, k] * X[k, j]
            out[i, j] = acc
        for j in range(i + 1, nx):
            out[i, j] = 0.0


@njit(inline="always")
def factor_add_noise(S, B, D, v, nx, nb):
    """``S ← chol(S Sᵀ + B Bᵀ)`` without forming either: lower-triangularise ``[S | B]``
    (``B`` nx × nb, any square root of the added covariance; ``D`` (nx, nx + nb), ``v``
    (nx + nb,) work)."""
    for i in range(nx):
        for j in range(nx):
            D[i, j] = S[i, j]
        for j in range(nb):
            D[i, nx + j] = B[i, j]
    lower_triangularise(D, nx, nx + nb, nx, v)
    for i in range(nx):
        for j in range(nx):
            S[i, j] = D[i, j]


@njit(inline="always")
def sqrt_innovation(x, S, y, Rh, pre, v, r, n, nx):
    """The array algorithm's first half for ``H = [I 0]`` (Kaminski, Bryson & Schmidt 1971):
    lower-triangularise the pre-array into the post-array::

        [[R½, S₁₁], [0, S[:, :n]]]  →  [[S_e½, 0], [K̄, S⁺[:, :n]]]      ((n + nx) × 2n)

    ``S_e = H P Hᵀ + R``, ``K = K̄ S_e^-½``; ``S``'s columns past ``n`` are not involved
    (``S⁺`` keeps them). ``R½`` (``Rh``) lower triangular. Leaves ``z = S_e^-½ (y − H x)`` in
    ``r`` and returns the normalised innovation squared ``|z|²``; ``pre`` ((n + nx), 2n),
    ``v`` (2n,) work."""
    for i in range(n):
        for j in range(n):
            pre[i, j] = Rh[i, j]
            pre[i, n + j] = S[i, j]
    for i in range(nx):
        for j in range(n):
            pre[n + i, j] = 0.0
            pre[n + i, n + j] = S[i, j]
    lower_triangularise(pre, n + nx, 2 * n, 2 * n, v)
    for i in range(n):
        r[i] = y[i] - x[i]
    forward_solve(pre, r, n)
    acc = 0.0
    for i in range(n):
        acc += r[i] * r[i]
    return acc


@njit(inline="always")
def sqrt_commit(x, S, pre, r, n, nx):
    """The array algorithm's second half, after `sqrt_innovation`: ``x += K̄ z``, ``S``'s first
    ``n`` columns from the post-array (algebraically the Joseph update of `joseph_correct`)."""
    for i in range(nx):
        acc = 0.0
        for c in range(n):
            acc += pre[n + i, c] * r[c]
        x[i] = x[i] + acc
        for j in range(n):
            S[i, j] = pre[n + i, n + j]


@njit(inline="always")
def outside_box(x, lo, hi, i0):
    """Whether a state ``x[i0 + j]`` is outside its bounds ``[lo[j], hi[j]]`` (``∓inf``:
    none)."""
    for j in range(lo.shape[0]):
        if x[i0 + j] < lo[j] or x[i0 + j] > hi[j]:
            return True
    return False


@njit
def project_box(x, P, lo, hi, i0, nx, x0, L, r, held):
    """Estimate projection onto the box ``lo[j] ≤ x[i0 + j] ≤ hi[j]`` (``j < p = len(lo)``), in
    place on ``x`` (Simon & Chia 2002; Simon 2010, IET CTA 4(8), §2.4): the nearest point of
    the box in the metric of ``P⁻¹``. With ``A`` the bounded states held on their bound
    ``b_A``::

        x = x0 + P[:, A] λ,   λ = P[A, A]⁻¹ (b_A − x0_A)

    so that the states correlated with a bounded one (the force with θ) move with it, as a
    measurement ``x_A = b_A`` would move them. ``A`` is found by an active-set loop: every
    state out of its box is added, then a bound whose multiplier pushes the wrong way (``λ_j
    < 0`` on a lower bound, ``> 0`` on an upper) is released, the worst first, until neither
    happens (the KKT conditions of the quadratic program). ``P`` is not changed. When ``P[A,
    A]`` is singular (a frozen state) the states of ``A`` are put on their bounds alone.
    Returns ``|A|``. Work: ``x0`` (nx,), ``L`` (p, p) or larger, ``r`` (p,), ``held`` (p,):
    0, or the bound (−1 lower, +1 upper) a state is held on. Not inlined (a copy in every
    driver would cost compile time): it runs only when a bound is crossed."""
    p = lo.shape[0]
    for i in range(nx):
        x0[i] = x[i]
    for j in range(p):
        held[j] = 0.0
    k = 0
    for _ in range(4 * p + 4):
        grew = False
        for j in range(p):
            if held[j] == 0.0:
                if x[i0 + j] < lo[j]:
                    held[j] = -1.0
                    grew = True
                elif x[i0 + j] > hi[j]:
                    held[j] = 1.0
                    grew = True
        if not grew and k > 0:
            # release the bound whose multiplier is the most wrong (r holds λ, A in order)
            worst = 0.0
            wj = -1
            c = 0
            for j in range(p):
                if held[j] != 0.0:
                    wrong = held[j] * r[c]  # λ < 0 on a lower bound, > 0 on an upper
                    if wrong > worst:
                        worst = wrong
                        wj = j
                    c += 1
            if wj < 0:
                break
            held[wj] = 0.0
        elif not grew:
            break
        k = _held_step(x, x0, P, lo, hi, i0, nx, L, r, held)
    # on the box whatever the loop did (its cap, round-off)
    for j in range(p):
        if held[j] != 0.0:
            x[i0 + j] = lo[j] if held[j] < 0.0 else hi[j]
        else:
            x[i0 + j] = min(max(x[i0 + j], lo[j]), hi[j])
    return k


@njit(inline="always")
def _held_step(x, x0, P, lo, hi, i0, nx, L, r, held):
    """``x = x0 + P[:, A] λ`` with ``A`` the held states; ``r[:|A|]`` ← λ; returns ``|A|``."""
    p = lo.shape[0]
    k = 0
    for j in range(p):
        if held[j] != 0.0:
            r[k] = (lo[j] if held[j] < 0.0 else hi[j]) - x0[i0 + j]
            c = 0
            for jj in range(p):
                if held[jj] != 0.0:
                    L[k, c] = P[i0 + j, i0 + jj]
                    c += 1
            k += 1
    if k > 0 and cholesky(L, k):
        cholesky_solve(L, r, k)
        for i in range(nx):
            acc = 0.0
            c = 0
            for j in range(p):
                if held[j] != 0.0:
                    acc += P[i, i0 + j] * r[c]
                    c += 1
            x[i] = x0[i] + acc
    else:
        for i in range(nx):
            x[i] = x0[i]
        for c in range(k):
            r[c] = 0.0
    for j in range(p):
        if held[j] != 0.0:
            x[i0 + j] = lo[j] if held[j] < 0.0 else hi[j]
    return k


__all__ = ["cov_derivative", "covariance_ok", "factor_add_noise", "factor_derivative",
           "factor_product", "joseph_correct", "nis", "outside_box", "project_box",
           "sqrt_commit", "sqrt_innovation", "track_eigenvalues"]
