"""The whole closed loop of `teleobs.simulation.system.step` compiled with numba, for the
paper's 2-DOF arm. Same order of operations as the readable reference, which stays the truth:
`tests/fast/test_equivalence.py` holds the two together on every preset.

Parameter vectors (float64 arrays; numba has no dataclasses):

- ``geo = [l1, l2, gx, gy]``;
- ``theta`` (2, 2) the true θ of the master and of the slave; ``q0``, ``v0``;
- ``agents = [A1, A2, ω, k, rest1, rest2]`` (operator step, environment spring);
- observers: ``kind`` 0 EAOB, 1 Nicosia; EAOB ``disc`` 0 kalman-bucy, 1 cd-ekf, 2 discrete;
- gains as 2×2 matrices, covariances as 8×8 / 2×2 matrices.

The EAOB's helpers are ``inline="always"``: numba increfs and decrefs every array argument of a
call, which cost more than the arithmetic (10.3 → 6.6 µs a sample once inlined and with the
controllers in scalars).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .planar2r import accel, fk, gravity_dq, inverse_dynamics, jacobian, jtd, mat2, regressor

# signal order of the record columns (as `teleobs.simulation.trajectory.SIGNALS`, without t)
N_SIG = 21
# divergence codes of `run` after the non-finite ones (0 … N_SIG − 1); STOPPED: asked to stop
DIV_SPEED, DIV_THETA, DIV_FORCE, DIV_INNOVATION, DIV_COVARIANCE = 100, 101, 102, 103, 104
STOPPED = 105
# samples between two looks at the stop request (a sample is a few µs: ~5 ms)
STOP_EVERY = 1024
EIG_EVERY = 100  # as `simulation.runner.EIG_EVERY`


@njit(cache=True)
def mv2(M, v):
    """``M @ v`` for a 2×2 ``M`` without a BLAS call."""
    out = np.empty(2)
    out[0] = M[0, 0] * v[0] + M[0, 1] * v[1]
    out[1] = M[1, 0] * v[0] + M[1, 1] * v[1]
    return out


@njit(cache=True)
def _mv(M, a, b):
    """``M @ [a, b]`` for a 2×2 ``M``, as two scalars."""
    return M[0, 0] * a + M[0, 1] * b, M[1, 0] * a + M[1, 1] * b


@njit(cache=True)
def eaob_accel(x, tau, sign, geo):
    """Model acceleration at ``x`` under ``tau`` (`ExtendedActiveObserver.drift`)."""
    l1, l2, gx, gy = geo[0], geo[1], geo[2], geo[3]
    j11, j12, j21, j22 = jacobian(x[0], x[1], l1, l2)
    tau1 = tau[0] + sign * (j11 * x[4] + j21 * x[5])
    tau2 = tau[1] + sign * (j12 * x[4] + j22 * x[5])
    a1, a2, _, _, _ = accel(x[0], x[1], x[2], x[3], tau1, tau2, x[6], x[7], l1, l2, gx, gy)
    return a1, a2


@njit(cache=True)
def _minv_times(i11, i12, i22, a, b, c, d):
    """``M⁻¹ @ [[a, b], [c, d]]`` with ``M⁻¹ = [[i11, i12], [i12, i22]]``, as 4 scalars."""
    return i11 * a + i12 * c, i11 * b + i12 * d, i12 * a + i22 * c, i12 * b + i22 * d


@njit(cache=True, inline='always')
def _accel_rows(x, tau, sign, geo, G):
    """Drift (17a) as ``(a1, a2)`` and the two non-trivial rows ``G = F[2:4, :]`` of (19).

    `eaob_drift_jac` written in scalars (no temporary arrays): the other rows of ``F`` are
    constant (``∂q̇/∂v = I``, zeros), so ``F P`` needs only ``G @ P``. ``G`` (2, 8) is filled.
    """
    l1, l2, gx, gy = geo[0], geo[1], geo[2], geo[3]
    q1, q2, v1, v2, f1, f2, t1, t2 = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    j11, j12, j21, j22 = jacobian(q1, q2, l1, l2)
    tau1 = tau[0] + sign * (j11 * f1 + j21 * f2)
    tau2 = tau[1] + sign * (j12 * f1 + j22 * f2)
    a1, a2, i11, i12, i22 = accel(q1, q2, v1, v2, tau1, tau2, t1, t2, l1, l2, gx, gy)
    rho = l1 / l2
    h = rho * t2 * math.sin(q2)
    dh = rho * t2 * math.cos(q2)
    g11, g12, g21, g22 = gravity_dq(q1, q2, t1, t2, l1, l2, gx, gy)
    n12 = -h * (2.0 * a1 + a2) - dh * (2.0 * v1 * v2 + v2 * v2) + g12
    n22 = -h * a1 + dh * v1 * v1 + g22
    w11, w12, w21 = -2.0 * h * v2, -2.0 * h * (v1 + v2), 2.0 * h * v1
    y11, y12, y22 = regressor(q1, q2, v1, v2, a1, a2, l1, l2, gx, gy)
    d11, d22 = jtd(q1, q2, f1, f2, l1, l2)
    # ∂a/∂q = −M⁻¹ inner + s M⁻¹ ∂(Jᵀ f)/∂q
    p00, p01, p10, p11 = _minv_times(i11, i12, i22, g11, n12, g21, n22)
    r00, r01, r10, r11 = _minv_times(i11, i12, i22, d11, d22, d22, d22)
    G[0, 0], G[0, 1] = -p00 + sign * r00, -p01 + sign * r01
    G[1, 0], G[1, 1] = -p10 + sign * r10, -p11 + sign * r11
    # ∂a/∂v = −M⁻¹ ∂(Cv)/∂v
    p00, p01, p10, p11 = _minv_times(i11, i12, i22, w11, w12, w21, 0.0)
    G[0, 2], G[0, 3], G[1, 2], G[1, 3] = -p00, -p01, -p10, -p11
    # ∂a/∂f = s M⁻¹ Jᵀ
    p00, p01, p10, p11 = _minv_times(i11, i12, i22, j11, j21, j12, j22)
    G[0, 4], G[0, 5], G[1, 4], G[1, 5] = sign * p00, sign * p01, sign * p10, sign * p11
    # ∂a/∂θ = −M⁻¹ Y(q, v, a)
    p00, p01, p10, p11 = _minv_times(i11, i12, i22, y11, y12, 0.0, y22)
    G[0, 6], G[0, 7], G[1, 6], G[1, 7] = -p00, -p01, -p10, -p11
    return a1, a2


@njit(cache=True, inline='always')
def _pair_deriv(x, P, tau, sign, geo, Q, kb, y, Rinv, out_x, out_P, G, GP):
    """``(ẋ, Ṗ)`` of the CD-EKF / Kalman–Bucy ODEs into ``out_x``, ``out_P`` (``G``, ``GP``:
    work arrays)."""
    a1, a2 = _accel_rows(x, tau, sign, geo, G)
    out_x[0], out_x[1], out_x[2], out_x[3] = x[2], x[3], a1, a2
    out_x[4:] = 0.0
    # F P has rows 0, 1 = P's rows 2, 3, rows 2, 3 = G P, rows 4..7 = 0
    for i in range(2):
        for k in range(8):
            acc = 0.0
            for j in range(8):
                acc += G[i, j] * P[j, k]
            GP[i, k] = acc
    # Ṗ = F P + (F P)ᵀ + Q, symmetric: fill the upper triangle, mirror it
    for i in range(8):
        for k in range(i, 8):
            a = 0.0
            if i < 4:
                a = P[i + 2, k] if i < 2 else GP[i - 2, k]
            b = 0.0
            if k < 4:
                b = P[k + 2, i] if k < 2 else GP[k - 2, i]
            # the reference's order: (F P + (F P)ᵀ) + Q
            v = (a + b) + Q[i, k]
            out_P[i, k] = v
            out_P[k, i] = v
    if kb:
        # K = P Hᵀ R⁻¹ (8×2); ẋ += K (y − H x); Ṗ −= K H P
        r0, r1 = y[0] - x[0], y[1] - x[1]
        for i in range(8):
            k0 = P[i, 0] * Rinv[0, 0] + P[i, 1] * Rinv[1, 0]
            k1 = P[i, 0] * Rinv[0, 1] + P[i, 1] * Rinv[1, 1]
            out_x[i] += k0 * r0 + k1 * r1
            for k in range(8):
                out_P[i, k] -= k0 * P[0, k] + k1 * P[1, k]


@njit(cache=True)
def eaob_work():
    """Scratch arrays of `eaob_step_inplace` (allocate once, reuse every sample)."""
    return (np.empty((4, 8)), np.empty((4, 8, 8)), np.empty(8), np.empty((8, 8)),
            np.empty((2, 8)), np.empty((2, 8)), np.empty((8, 2)), np.empty((8, 8)),
            np.zeros((8, 8)))


@njit(cache=True)
def eaob_step(x, P, dt, tau, y, sign, geo, Q, R, R_d, HtRinv, H, disc, substeps,
              gate=math.inf):
    """One EAOB step (`ExtendedActiveObserver.step`); returns the new ``(x, P, sample)``."""
    x = x.copy()
    P = P.copy()
    sample = eaob_step_inplace(x, P, dt, tau, y, sign, geo, Q, R_d, HtRinv, disc, substeps,
                               gate, eaob_work())
    return x, P, sample


@njit(cache=True, inline='always')
def _nis(x, P, y, R):
    """``rᵀ S⁻¹ r`` with ``r = y − x[:2]``, ``S = P[:2, :2] + R`` (`observers.ekf.nis`)."""
    s00, s01 = P[0, 0] + R[0, 0], P[0, 1] + R[0, 1]
    s10, s11 = P[1, 0] + R[1, 0], P[1, 1] + R[1, 1]
    det = s00 * s11 - s01 * s10
    r0, r1 = y[0] - x[0], y[1] - x[1]
    return (r0 * (s11 * r0 - s01 * r1) + r1 * (-s10 * r0 + s00 * r1)) / det


@njit(cache=True, inline='always')
def eaob_step_inplace(x, P, dt, tau, y, sign, geo, Q, R_d, HtRinv, disc, substeps, gate, work):
    """`eaob_step` updating ``x`` (8,) and ``P`` (8, 8) in place with scratch ``work``;
    returns how the sample was used (0 used, 1 missing, 2 rejected by the gate).

    Same mathematics as the reference (RK4 on the mean and covariance ODEs, Joseph update),
    written as loops over the non-zero structure of ``F`` and ``H``. ``R_d`` is the sampled
    measurement covariance (``R / Ts`` for kalman-bucy too, where only the gate uses it).
    """
    kx, kp, xs, Ps, G, GP, K, AP, Z = work
    sample = 0 if (math.isfinite(y[0]) and math.isfinite(y[1])) else 1
    kb = disc == 0
    if kb and sample == 0 and dt > 0.0 and gate < math.inf and _nis(x, P, y, R_d) > gate:
        sample = 2
    kb_used = kb and sample == 0
    Rinv = HtRinv[:2, :]
    if dt > 0.0:
        Qi = Q if disc != 2 else Z
        h = dt / substeps
        for _ in range(substeps):
            _pair_deriv(x, P, tau, sign, geo, Qi, kb_used, y, Rinv, kx[0], kp[0], G, GP)
            for stage, c in ((1, 0.5 * h), (2, 0.5 * h), (3, h)):
                for i in range(8):
                    xs[i] = x[i] + c * kx[stage - 1, i]
                    for k in range(8):
                        Ps[i, k] = P[i, k] + c * kp[stage - 1, i, k]
                _pair_deriv(xs, Ps, tau, sign, geo, Qi, kb_used, y, Rinv, kx[stage], kp[stage],
                            G, GP)
            w = h / 6.0
            for i in range(8):
                x[i] = x[i] + w * (kx[0, i] + 2.0 * kx[1, i] + 2.0 * kx[2, i] + kx[3, i])
                for k in range(8):
                    P[i, k] = P[i, k] + w * (kp[0, i, k] + 2.0 * kp[1, i, k] + 2.0 * kp[2, i, k]
                                             + kp[3, i, k])
        _symmetrise(P)
        if disc == 2:
            for i in range(8):
                for k in range(8):
                    P[i, k] = P[i, k] + Q[i, k]
    if not kb:
        if sample == 0 and gate < math.inf and _nis(x, P, y, R_d) > gate:
            sample = 2
        if sample == 0:
            _joseph(x, P, y, R_d, K, AP)
    return sample


@njit(cache=True, inline='always')
def _is_healthy(P, L):
    """`simulation.runner.covariance_ok`: a Cholesky factorisation of ``P`` (into ``L``) in
    which a zero pivot is allowed only for a state decoupled from the others (a frozen one)."""
    n = P.shape[0]
    eps = 0.0
    for j in range(n):
        eps = max(eps, abs(P[j, j]))
    eps *= 1e-14
    for j in range(n):
        d = P[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if d > eps:
            L[j, j] = math.sqrt(d)
            for i in range(j + 1, n):
                a = P[i, j]
                for k in range(j):
                    a -= L[i, k] * L[j, k]
                L[i, j] = a / L[j, j]
        else:
            if not d >= -eps:
                return False
            L[j, j] = 0.0
            for i in range(j + 1, n):
                a = P[i, j]
                for k in range(j):
                    a -= L[i, k] * L[j, k]
                if not abs(a) <= eps:
                    return False
                L[i, j] = 0.0
    return True


@njit(cache=True, inline='always')
def _symmetrise(P):
    """``P ← (P + Pᵀ) / 2`` in place."""
    n = P.shape[0]
    for i in range(n):
        for k in range(i + 1, n):
            m = 0.5 * (P[i, k] + P[k, i])
            P[i, k] = m
            P[k, i] = m


@njit(cache=True, inline='always')
def _joseph(x, P, y, R, K, AP):
    """`observers.ekf.correct` for ``H = [I 0 0 0]``, updating ``x`` and ``P`` in place."""
    # S = H P Hᵀ + R; K = P Hᵀ S⁻¹ by the 2×2 inverse
    s00, s01 = P[0, 0] + R[0, 0], P[0, 1] + R[0, 1]
    s10, s11 = P[1, 0] + R[1, 0], P[1, 1] + R[1, 1]
    det = s00 * s11 - s01 * s10
    i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det
    for i in range(8):
        K[i, 0] = P[i, 0] * i00 + P[i, 1] * i10
        K[i, 1] = P[i, 0] * i01 + P[i, 1] * i11
    r0, r1 = y[0] - x[0], y[1] - x[1]
    for i in range(8):
        x[i] = x[i] + (K[i, 0] * r0 + K[i, 1] * r1)
    # P = A P Aᵀ + K R Kᵀ, using A = I − K H: only columns 0, 1 of A differ from I
    for i in range(8):
        for k in range(8):
            AP[i, k] = P[i, k] - K[i, 0] * P[0, k] - K[i, 1] * P[1, k]
    for i in range(8):
        for k in range(8):
            P[i, k] = (AP[i, k] - AP[i, 0] * K[k, 0] - AP[i, 1] * K[k, 1]
                       + (K[i, 0] * (R[0, 0] * K[k, 0] + R[0, 1] * K[k, 1])
                          + K[i, 1] * (R[1, 0] * K[k, 0] + R[1, 1] * K[k, 1])))
    _symmetrise(P)


@njit(cache=True)
def nicosia_accel(q, v, tau, e, K2, theta, geo):
    """(20b) right-hand side."""
    b = tau + mv2(K2, e)
    a1, a2, _, _, _ = accel(q[0], q[1], v[0], v[1], b[0], b[1], theta[0], theta[1], geo[0],
                            geo[1], geo[2], geo[3])
    return np.array([a1, a2])


@njit(cache=True)
def nicosia_rhs(xx, y, tau, K1, K2, theta, geo):
    """(20) for the state ``[q̂, v̂]`` with the sample ``y`` held."""
    e = y - xx[:2]
    out = np.empty(4)
    out[:2] = xx[2:] + mv2(K1, e)
    out[2:] = nicosia_accel(xx[:2], xx[2:], tau, e, K2, theta, geo)
    return out


@njit(cache=True)
def nicosia_step(q, v, dt, tau, y, K1, K2, theta, geo, substeps):
    """Integrate (20) over ``dt`` (`NicosiaObserver.step`)."""
    if dt > 0.0:
        xx = np.empty(4)
        xx[:2], xx[2:] = q, v
        h = dt / substeps
        for _ in range(substeps):
            k1 = nicosia_rhs(xx, y, tau, K1, K2, theta, geo)
            k2 = nicosia_rhs(xx + (0.5 * h) * k1, y, tau, K1, K2, theta, geo)
            k3 = nicosia_rhs(xx + (0.5 * h) * k2, y, tau, K1, K2, theta, geo)
            k4 = nicosia_rhs(xx + h * k3, y, tau, K1, K2, theta, geo)
            xx = xx + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return xx[:2].copy(), xx[2:].copy()
    return q, v


@njit(cache=True)
def damped_inverse_transpose(J, b, threshold, damping):
    """`observers.nicosia.damped_inverse_transpose` for a 2×2 ``J``, in closed form."""
    a, bb, c, d = J[0, 0], J[0, 1], J[1, 0], J[1, 1]
    # singular values of J: σ² are the eigenvalues of JᵀJ
    fro2 = a * a + bb * bb + c * c + d * d
    det = a * d - bb * c
    disc = math.sqrt(max(fro2 * fro2 - 4.0 * det * det, 0.0))
    sigma_min = math.sqrt(max(0.5 * (fro2 - disc), 0.0))
    lam2 = 0.0
    if damping > 0.0 and sigma_min < threshold:
        lam2 = damping ** 2 * (1.0 - (sigma_min / threshold) ** 2)
    out = np.empty(2)
    if lam2 == 0.0:
        if sigma_min > 0.0 and det != 0.0:
            # solve Jᵀ f = b
            out[0] = (d * b[0] - c * b[1]) / det
            out[1] = (a * b[1] - bb * b[0]) / det
        else:
            out[:] = np.nan
        return out
    # (J Jᵀ + λ² I) f = J b
    m00, m01, m11 = a * a + bb * bb + lam2, a * c + bb * d, c * c + d * d + lam2
    r0, r1 = a * b[0] + bb * b[1], c * b[0] + d * b[1]
    dm = m00 * m11 - m01 * m01
    out[0] = (m11 * r0 - m01 * r1) / dm
    out[1] = (m00 * r1 - m01 * r0) / dm
    return out


@njit(cache=True)
def agent_force(kind, t, z1, z2, agents):
    """Operator (kind 0) or environment spring (kind 1) force."""
    if kind == 0:
        wt = agents[2] * max(t, 0.0)
        s = 1.0 - math.exp(-wt) * (1.0 + wt)
        return agents[0] * s, agents[1] * s
    k = agents[3]
    return k * (z1 - agents[4]), k * (z2 - agents[5])


@njit(cache=True)
def plant_accel(t, q1, q2, v1, v2, tau, sign, kind, agents, theta, geo):
    """`RobotPlant.acceleration` as scalars ``(a1, a2)``."""
    l1, l2, gx, gy = geo[0], geo[1], geo[2], geo[3]
    j11, j12, j21, j22 = jacobian(q1, q2, l1, l2)
    z1, z2 = fk(q1, q2, l1, l2)
    f1, f2 = agent_force(kind, t, z1, z2, agents)
    tau1 = tau[0] + sign * (j11 * f1 + j21 * f2)
    tau2 = tau[1] + sign * (j12 * f1 + j22 * f2)
    a1, a2, _, _, _ = accel(q1, q2, v1, v2, tau1, tau2, theta[0], theta[1], l1, l2, gx, gy)
    return a1, a2


@njit(cache=True)
def plant_step(x, tau, t, dt, sign, kind, agents, theta, geo, substeps):
    """`RobotPlant.step`: RK4 over ``[t, t + dt]`` with ``tau`` held, on scalars; updates
    ``x = [q1, q2, v1, v2]`` in place."""
    h = dt / substeps
    q1, q2, v1, v2 = x[0], x[1], x[2], x[3]
    for i in range(substeps):
        ti = t + i * h
        c = 0.5 * h
        a1, a2 = plant_accel(ti, q1, q2, v1, v2, tau, sign, kind, agents, theta, geo)
        k1 = (v1, v2, a1, a2)
        b1, b2 = plant_accel(ti + c, q1 + c * k1[0], q2 + c * k1[1], v1 + c * k1[2],
                             v2 + c * k1[3], tau, sign, kind, agents, theta, geo)
        k2 = (v1 + c * k1[2], v2 + c * k1[3], b1, b2)
        d1, d2 = plant_accel(ti + c, q1 + c * k2[0], q2 + c * k2[1], v1 + c * k2[2],
                             v2 + c * k2[3], tau, sign, kind, agents, theta, geo)
        k3 = (v1 + c * k2[2], v2 + c * k2[3], d1, d2)
        e1, e2 = plant_accel(ti + h, q1 + h * k3[0], q2 + h * k3[1], v1 + h * k3[2],
                             v2 + h * k3[3], tau, sign, kind, agents, theta, geo)
        k4 = (v1 + h * k3[2], v2 + h * k3[3], e1, e2)
        w = h / 6.0
        q1 = q1 + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        q2 = q2 + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        v1 = v1 + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        v2 = v2 + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
    x[0], x[1], x[2], x[3] = q1, q2, v1, v2


@njit(cache=True, nogil=True)
def run(rec, ctrl, n_steps, dt, geo, theta, q0, v0, agents, plant_substeps, noise, faults, sensor,
        obs_kind, disc, obs_substeps, theta0, eaob_Q, eaob_R, eaob_P0, eaob_f0, gate,
        nic_K1, nic_K2, nic_thr, nic_damp,
        K_mc, K_mic, K_md, K_mp, K_sd, K_sp, limits, q_ref):
    """The loop of `simulation.system.step`, ``n_steps`` times, into ``rec``; returns
    ``(k, code, side, val, cov)``.

    ``rec`` (n_steps, N_SIG, 2), the caller's, receives the signals of `SIGNALS` after ``t`` in
    order. ``ctrl`` (2,) int64 is shared with the caller while the loop runs (without the GIL,
    in a thread): the loop stops with ``code`` `STOPPED` once ``ctrl[0]`` is non-zero (looked at
    every `STOP_EVERY` samples), and keeps the sample it is at in ``ctrl[1]`` (so the caller
    knows where an exception was raised). ``k`` is the number of good rows; ``code`` −1
    (completed), ``0 … N_SIG−1`` (that signal went non-finite), or one of the ``DIV_*`` codes
    for ``side`` (0 master, 1 slave) with ``val`` the offending value. ``cov`` (2, 2): per
    side the smallest eigenvalue of ``P`` and the largest condition number seen (checked
    every `EIG_EVERY` samples).

    ``noise`` (n_steps, 2, 2) standard normals and ``faults`` (n_steps, 2, 3) uniforms
    (master, slave), drawn as the reference draws them; ``sensor = [σ, dropout,
    outlier_probability, outlier_scale, resolution]``; ``limits = [max_speed, max_force,
    max_innovation, max_failed_samples]``; ``q_ref`` the master's (13a) reference offset.
    ``eaob_*``/``nic_*`` arrays carry the master in ``[0]`` and the slave in ``[1]``.
    """
    noise_std, dropout, p_out, out_scale, resolution = (sensor[0], sensor[1], sensor[2],
                                                        sensor[3], sensor[4])
    faulty = dropout > 0.0 or p_out > 0.0
    max_speed, max_force, max_innov, max_failed = limits[0], limits[1], limits[2], limits[3]
    signs = np.array([1.0, -1.0])
    H = np.zeros((2, 8))
    H[0, 0] = 1.0
    H[1, 1] = 1.0
    R_d = np.empty((2, 2, 2))
    HtRinv = np.empty((2, 8, 2))
    for s in range(2):
        R_d[s] = eaob_R[s] / dt if disc != 2 else eaob_R[s]
        HtRinv[s] = H.T @ np.linalg.inv(eaob_R[s])  # rows 0, 1 hold R⁻¹
    # states: true arms, observer means/covariances, Nicosia (q̂, v̂), controller integral
    xm = np.empty(4)
    xm[:2], xm[2:] = q0, v0
    xs = xm.copy()
    X = np.empty((2, 8))
    P = np.empty((2, 8, 8))
    nq = np.empty((2, 2))
    nv = np.empty((2, 2))
    for s in range(2):
        X[s, :2], X[s, 2:4], X[s, 4:6], X[s, 6:] = q0, v0, eaob_f0[s], theta0
        P[s] = eaob_P0[s]
        nq[s], nv[s] = q0, v0
    integral = np.zeros(2)
    tau_prev = np.zeros((2, 2))
    work = eaob_work()
    t_obs = 0.0
    l1, l2 = geo[0], geo[1]
    # per-sample values, reused: y samples (as they arrive, and the last that arrived);
    # estimates q̂, v̂, â, f̂, θ̂ per side; how each sample was used
    y = np.empty((2, 2))
    y_held = np.empty((2, 2))
    y_held[0], y_held[1] = q0, q0
    used = np.zeros(2)
    failed = np.zeros(2)
    cov = np.empty((2, 2))
    cov[:, 0], cov[:, 1] = np.inf, 0.0
    L = np.zeros((8, 8))
    eq = np.empty((2, 2))
    ev = np.empty((2, 2))
    ea = np.empty((2, 2))
    ef = np.empty((2, 2))
    eth = np.empty((2, 2))
    for k in range(n_steps):
        ctrl[1] = k
        if k % STOP_EVERY == 0 and ctrl[0] != 0:
            return k, STOPPED, 0, 0.0, cov
        t = k * dt
        # 1 sense (`plant.sensors.PositionSensor.measure`)
        for s in range(2):
            for i in range(2):
                qi = xm[i] if s == 0 else xs[i]
                yi = qi + noise_std * noise[k, s, i] if noise_std > 0.0 else qi
                if faulty and faults[k, s, 1 + i] < p_out:
                    off = out_scale * noise_std
                    yi = qi + (off if faults[k, s, 1 + i] < 0.5 * p_out else -off)
                if resolution > 0.0:
                    # np.floor stays a float: math.floor is an int64 here and overflows
                    yi = resolution * np.floor(yi / resolution + 0.5)
                y[s, i] = yi
            if faulty and faults[k, s, 0] < dropout:
                y[s, 0], y[s, 1] = np.nan, np.nan
            elif math.isfinite(y[s, 0]) and math.isfinite(y[s, 1]):
                y_held[s, 0], y_held[s, 1] = y[s, 0], y[s, 1]
        # 2 estimate
        h_obs = t - t_obs
        for s in range(2):
            if obs_kind == 0:
                used[s] = eaob_step_inplace(X[s], P[s], h_obs, tau_prev[s], y[s], signs[s], geo,
                                            eaob_Q[s], R_d[s], HtRinv[s], disc, obs_substeps,
                                            gate, work)
                for i in range(2):
                    eq[s, i], ev[s, i] = X[s, i], X[s, 2 + i]
                    ef[s, i], eth[s, i] = X[s, 4 + i], X[s, 6 + i]
                ea[s, 0], ea[s, 1] = eaob_accel(X[s], tau_prev[s], signs[s], geo)
            else:
                # a missing sample: the last one that arrived, held
                used[s] = 0.0 if (math.isfinite(y[s, 0]) and math.isfinite(y[s, 1])) else 1.0
                nq[s], nv[s] = nicosia_step(nq[s].copy(), nv[s].copy(), h_obs, tau_prev[s],
                                            y_held[s], nic_K1[s], nic_K2[s], theta0, geo,
                                            obs_substeps)
                e = y_held[s] - nq[s]
                j11, j12, j21, j22 = jacobian(nq[s, 0], nq[s, 1], l1, l2)
                ef[s] = signs[s] * damped_inverse_transpose(mat2(j11, j12, j21, j22),
                                                            mv2(nic_K2[s], e), nic_thr, nic_damp)
                ea[s] = nicosia_accel(nq[s], nv[s], tau_prev[s], e, nic_K2[s], theta0, geo)
                eq[s], ev[s], eth[s] = nq[s], nv[s], theta0
        t_obs = t
        # 3 communicate (ideal) and 4 control, (11)-(14) in scalars (no temporaries)
        j11, j12, j21, j22 = jacobian(eq[0, 0], eq[0, 1], l1, l2)
        d1, d2 = ef[0, 0] - ef[1, 0], ef[0, 1] - ef[1, 1]
        # err = Jᵀ (f̂_h − f̂_e)
        err1, err2 = j11 * d1 + j21 * d2, j12 * d1 + j22 * d2
        integral[0] = integral[0] + dt * err1
        integral[1] = integral[1] + dt * err2
        c1, c2 = _mv(K_mc, err1, err2)
        i1, i2 = _mv(K_mic, integral[0], integral[1])
        qf1, qf2 = c1 + i1, c2 + i2
        b1, b2 = _mv(K_md, ev[0, 0], ev[0, 1])
        p1, p2 = _mv(K_mp, (q_ref[0] + qf1) - eq[0, 0], (q_ref[1] + qf2) - eq[0, 1])
        am1, am2 = -b1 + p1, -b2 + p2
        t1, t2 = inverse_dynamics(eq[0, 0], eq[0, 1], ev[0, 0], ev[0, 1], am1, am2,
                                  eth[0, 0], eth[0, 1], geo[0], geo[1], geo[2], geo[3])
        tm1 = t1 - (j11 * ef[0, 0] + j21 * ef[0, 1])
        tm2 = t2 - (j12 * ef[0, 0] + j22 * ef[0, 1])
        b1, b2 = _mv(K_sd, ev[0, 0] - ev[1, 0], ev[0, 1] - ev[1, 1])
        p1, p2 = _mv(K_sp, eq[0, 0] - eq[1, 0], eq[0, 1] - eq[1, 1])
        as1, as2 = (ea[0, 0] + b1) + p1, (ea[0, 1] + b2) + p2
        t1, t2 = inverse_dynamics(eq[1, 0], eq[1, 1], ev[1, 0], ev[1, 1], as1, as2,
                                  eth[1, 0], eth[1, 1], geo[0], geo[1], geo[2], geo[3])
        j11, j12, j21, j22 = jacobian(eq[1, 0], eq[1, 1], l1, l2)
        ts1 = t1 + (j11 * ef[1, 0] + j21 * ef[1, 1])
        ts2 = t2 + (j12 * ef[1, 0] + j22 * ef[1, 1])
        # 6 record (before 5, which overwrites the state)
        zm1, zm2 = fk(xm[0], xm[1], l1, l2)
        zs1, zs2 = fk(xs[0], xs[1], l1, l2)
        fh1, fh2 = agent_force(0, t, zm1, zm2, agents)
        fe1, fe2 = agent_force(1, t, zs1, zs2, agents)
        r = rec[k]
        for i in range(2):
            r[0, i], r[1, i], r[2, i], r[3, i] = xm[i], xm[2 + i], xs[i], xs[2 + i]
            r[4, i], r[5, i] = y_held[0, i], y_held[1, i]
            r[6, i], r[7, i], r[8, i], r[9, i] = eq[0, i], ev[0, i], eq[1, i], ev[1, i]
            r[14, i], r[15, i], r[16, i], r[17, i] = ef[0, i], ef[1, i], eth[0, i], eth[1, i]
        r[10, 0], r[10, 1], r[11, 0], r[11, 1] = zm1, zm2, zs1, zs2
        r[12, 0], r[12, 1], r[13, 0], r[13, 1] = fh1, fh2, fe1, fe2
        r[18, 0], r[18, 1], r[19, 0], r[19, 1] = tm1, tm2, ts1, ts2
        r[20, 0], r[20, 1] = used[0], used[1]
        # health, as `simulation.runner.check_health`
        for i in range(N_SIG):
            if not (np.isfinite(r[i, 0]) and np.isfinite(r[i, 1])):
                return k, i, 0, 0.0, cov
        speed = 0.0
        for i in (1, 3, 7, 9):
            speed = max(speed, abs(r[i, 0]), abs(r[i, 1]))
        if speed > max_speed:
            return k, DIV_SPEED, 0, speed, cov
        for s in range(2):
            if r[16 + s, 0] <= 0.0 or r[16 + s, 1] <= 0.0:
                return k, DIV_THETA, s, 0.0, cov
        for s in range(2):
            force = max(abs(r[14 + s, 0]), abs(r[14 + s, 1]))
            if force > max_force:
                return k, DIV_FORCE, s, force, cov
        # `simulation.runner.Health`: sustained innovation failures, P positive definite
        for s in range(2):
            e_max = max(abs(y_held[s, 0] - eq[s, 0]), abs(y_held[s, 1] - eq[s, 1]))
            failed[s] = failed[s] + 1.0 if (used[s] == 2.0 or e_max > max_innov) else 0.0
            if failed[s] >= max_failed:
                return k, DIV_INNOVATION, s, failed[s], cov
        if obs_kind == 0:
            for s in range(2):
                if not _is_healthy(P[s], L):
                    return k, DIV_COVARIANCE, s, 0.0, cov
                if k % EIG_EVERY == 0:
                    eig = np.linalg.eigvalsh(P[s])
                    cov[s, 0] = min(cov[s, 0], eig[0])
                    cov[s, 1] = max(cov[s, 1], eig[-1] / eig[0] if eig[0] > 0.0 else np.inf)
        # 5 actuate
        tau_prev[0, 0], tau_prev[0, 1], tau_prev[1, 0], tau_prev[1, 1] = tm1, tm2, ts1, ts2
        plant_step(xm, tau_prev[0], t, dt, 1.0, 0, agents, theta[0], geo, plant_substeps)
        plant_step(xs, tau_prev[1], t, dt, -1.0, 1, agents, theta[1], geo, plant_substeps)
    return n_steps, -1, 0, 0.0, cov
