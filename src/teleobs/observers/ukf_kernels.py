r"""The unscented Kalman filter's operations as compiled kernels (Julier and Uhlmann 1997; the
scaled set of Van der Merwe 2004), and the unscented EAOB's step built on them.

Sigma points of ``(x, P = L Lᵀ)``, ``2 nx + 1`` of them::

    χ₀ = x,   χ₁₊ᵢ = x + γ L[:, i],   χ₁₊ₙₓ₊ᵢ = x − γ L[:, i],   γ = √(nx + λ),
    λ = α² (nx + κ) − nx,   Wm₀ = λ/(nx + λ),   Wc₀ = Wm₀ + 1 − α² + β,
    Wmᵢ = Wcᵢ = 1/(2 (nx + λ))

They carry the mean and covariance exactly through a linear map, so with the linear
measurement ``y = H x + η`` (``H = [I 0]``) the update is the Kalman update (tested to 1e-9).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from .._linalg import all_finite, cholesky, cholesky_solve, forward_solve, symmetrise
from ..model.planar2r_kernels import force_accel
from ..plant.integrators import NODES, rk4_combine, rk4_point
from .base import MISSING, REJECTED, USED


def unscented_weights(nx: int, alpha: float, beta: float, kappa: float
                      ) -> tuple[np.ndarray, np.ndarray, float]:
    """``(Wm, Wc, γ)`` of the scaled sigma-point set (module docstring)."""
    lam = alpha * alpha * (nx + kappa) - nx
    if not nx + lam > 0.0:
        raise ValueError(f"unscented weights: α²(nx + κ) = {nx + lam:g} must be > 0 "
                         f"(nx = {nx}, α = {alpha:g}, κ = {kappa:g})")
    Wm = np.full(2 * nx + 1, 0.5 / (nx + lam))
    Wc = Wm.copy()
    Wm[0] = lam / (nx + lam)
    Wc[0] = Wm[0] + 1.0 - alpha * alpha + beta
    return Wm, Wc, math.sqrt(nx + lam)


@njit(inline="always")
def sigma_points(x, P, gamma, L, chi, nx):
    """The sigma points of ``(x, P)`` into ``chi`` (2 nx + 1, nx), ``L`` (nx, nx) work; a
    numerical error if ``P`` is not positive definite."""
    for i in range(nx):
        for j in range(nx):
            L[i, j] = P[i, j]
    if not cholesky(L, nx):
        raise ValueError("unscented covariance P is not positive definite")
    for k in range(nx):
        chi[0, k] = x[k]
    for i in range(nx):
        for k in range(nx):
            d = gamma * L[k, i] if k >= i else 0.0
            chi[1 + i, k] = x[k] + d
            chi[1 + nx + i, k] = x[k] - d


@njit(inline="always")
def sigma_moments(chi, Wm, Wc, x, P, npts, nx):
    """The weighted mean ``x`` and covariance ``P`` of the points ``chi`` (npts, nx)."""
    for k in range(nx):
        acc = 0.0
        for j in range(npts):
            acc += Wm[j] * chi[j, k]
        x[k] = acc
    for i in range(nx):
        for k in range(i, nx):
            acc = 0.0
            for j in range(npts):
                acc += Wc[j] * (chi[j, i] - x[i]) * (chi[j, k] - x[k])
            P[i, k] = acc
            P[k, i] = acc


@njit(inline="always")
def unscented_correct(x, P, y, R, chi, Wm, Wc, gamma, gate, work, n, nx):
    """The unscented update with the sample ``y`` of the first ``n`` states, in place; returns
    the normalised innovation squared, and updates nothing when it exceeds ``gate``::

        ŷ = Σ Wmⱼ Yⱼ,  Pyy = Σ Wcⱼ (Yⱼ − ŷ)(Yⱼ − ŷ)ᵀ + R,  Pxy = Σ Wcⱼ (χⱼ − x)(Yⱼ − ŷ)ᵀ,
        K = Pxy Pyy⁻¹,  x += K (y − ŷ),  P −= K Pxyᵀ,        Yⱼ = χⱼ[:n]

    ``chi`` (2 nx + 1, nx); ``work`` = (L (nx, nx), Pxy (nx, n), Ly (n, n), r (n,), b (n,))."""
    L, Pxy, Ly, r, b = work
    npts = 2 * nx + 1
    sigma_points(x, P, gamma, L, chi, nx)
    for d in range(n):
        acc = 0.0
        for j in range(npts):
            acc += Wm[j] * chi[j, d]
        r[d] = acc  # ŷ
    for c in range(n):
        for d in range(n):
            acc = R[c, d]
            for j in range(npts):
                acc += Wc[j] * (chi[j, c] - r[c]) * (chi[j, d] - r[d])
            Ly[c, d] = acc
    for i in range(nx):
        for d in range(n):
            acc = 0.0
            for j in range(npts):
                acc += Wc[j] * (chi[j, i] - x[i]) * (chi[j, d] - r[d])
            Pxy[i, d] = acc
    if not cholesky(Ly, n):
        raise ValueError("innovation covariance Pyy is not positive definite")
    for d in range(n):
        r[d] = y[d] - r[d]  # the innovation y − ŷ
        b[d] = r[d]
    forward_solve(Ly, b, n)
    nis = 0.0
    for d in range(n):
        nis += b[d] * b[d]
    if nis > gate:
        return nis
    cholesky_solve(Ly, r, n)  # Pyy⁻¹ (y − ŷ)
    for i in range(nx):
        acc = 0.0
        for d in range(n):
            acc += Pxy[i, d] * r[d]
        x[i] += acc
    # P −= K Pxyᵀ, K = Pxy Pyy⁻¹: row i of K solves Pyy kᵢ = Pxy[i, :]
    for i in range(nx):
        for d in range(n):
            b[d] = Pxy[i, d]
        cholesky_solve(Ly, b, n)
        for k in range(nx):
            acc = 0.0
            for d in range(n):
                acc += b[d] * Pxy[k, d]
            P[i, k] -= acc
    symmetrise(P, nx)
    return nis


@njit
def ukf_work(n, p, nx):
    """The scratch arrays of `ukf_step` (``p`` parameters)."""
    return (np.empty((2 * nx + 1, nx)), np.empty((4, nx)), np.empty(nx), np.empty(p),
            (np.empty((nx, nx)), np.empty((nx, n)), np.empty((n, n)), np.empty(n), np.empty(n)))


@njit(inline="always")
def ukf_drift(model, x, tau, sign, logmask, th, n, m, p, out):
    """The EAOB's drift (17a) with ``θ = exp(φ)`` for the parameters ``logmask`` marks:
    ``[v; FD(q, v, τ + s Jᵀ f, θ); 0; 0]`` into ``out``; ``th`` (p,) work."""
    for i in range(p):
        phi = x[2 * n + m + i]
        th[i] = math.exp(phi) if logmask[i] > 0.0 else phi
    for i in range(n):
        out[i] = x[n + i]
    force_accel(model, x[:n], x[n:2 * n], tau, x[2 * n:2 * n + m], th, sign, out[n:2 * n])
    for i in range(2 * n, 2 * n + m + p):
        out[i] = 0.0


@njit(inline="always")
def _noise_scale(x, P, logmask, i, n, m):
    """``∂φᵢ/∂θᵢ = 1/θ̂ᵢ`` for a log-parametrised θ (θ̂ its mean ``exp(φ̂ + P_φφ/2)``), else 1."""
    j = i - 2 * n - m
    if j >= 0 and logmask[j] > 0.0:
        return math.exp(-x[i] - 0.5 * P[i, i])
    return 1.0


@njit(inline="always")
def _add_noise(x, P, Qd, w, logmask, n, m, nx, scale):
    """``P += w Q_d``, the θ rows carried to φ's units at ``(x, P)``: ``dφ = dθ / θ̂``
    (``scale`` (nx,) work)."""
    if w == 0.0:
        return
    for i in range(nx):
        scale[i] = _noise_scale(x, P, logmask, i, n, m)
    for i in range(nx):
        for k in range(nx):
            P[i, k] += w * scale[i] * Qd[i, k] * scale[k]


@njit(inline="always")
def ukf_step(model, x, P, dt, tau, y, sign, n, m, p, logmask, Qd, before, R_d, Wm, Wc, gamma,
             substeps, gate, work):
    """One unscented EAOB step in place on ``x`` (nx,), ``P`` (nx, nx): each sigma point
    integrated over ``dt`` under the torque held (RK4, ``substeps``), their moments plus
    ``Qd`` (the per-sample process noise in the EAOB's units, carried to φ at the estimate;
    the share ``before`` of it added before the points, the rest after), then the unscented
    update with ``y`` (n,) and ``R_d``; returns `USED`, `MISSING` or `REJECTED` (as
    `eaob_kernels.eaob_step`)."""
    chi, K, pt, th, corr = work
    nx = 2 * n + m + p
    npts = 2 * nx + 1
    sample = USED if all_finite(y, n) else MISSING
    if dt > 0.0:
        # cd-ekf: Q_d half before the sigma points, half after (trapezoidal: the noise of the
        # period also passes through its dynamics, as the EKF's Ṗ = F P + P Fᵀ + Q has it);
        # discrete: after (P⁻ = Φ P Φᵀ + Q)
        _add_noise(x, P, Qd, before, logmask, n, m, nx, pt)
        sigma_points(x, P, gamma, corr[0], chi, nx)
        h = dt / substeps
        for j in range(npts):
            xj = chi[j]
            for _ in range(substeps):
                for s in range(4):
                    if s == 0:
                        ukf_drift(model, xj, tau, sign, logmask, th, n, m, p, K[0])
                    else:
                        rk4_point(xj, K[s - 1], NODES[s] * h, pt, nx)
                        ukf_drift(model, pt, tau, sign, logmask, th, n, m, p, K[s])
                rk4_combine(xj, K, h, nx)
        sigma_moments(chi, Wm, Wc, x, P, npts, nx)
        _add_noise(x, P, Qd, 1.0 - before, logmask, n, m, nx, pt)
    if sample == USED:
        if unscented_correct(x, P, y, R_d, chi, Wm, Wc, gamma, gate, corr, n, nx) > gate:
            sample = REJECTED
    return sample


__all__ = ["sigma_moments", "sigma_points", "ukf_drift", "ukf_step", "ukf_work",
           "unscented_correct", "unscented_weights"]
