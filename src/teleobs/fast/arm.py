r"""A compiled twin of the EAOB's filter operations for URDF arms (`PinocchioArm`), used by
``engine="fast"`` for the robots the compiled loop does not cover.

`ArmEaob` is the `ExtendedActiveObserver` with its four filter operations (`_predict`,
`_absorb`, `_nis`, `_correct`) overridden; `step`, the gate, missing samples and the estimate
are the readable observer's. Each RK4 stage makes the same Pinocchio calls as
`PinocchioArm.force_dynamics_derivatives` (frame Jacobian, ABA derivatives at ``τ + s Jᵀ f``,
``∂τ/∂θ``), then one compiled call does the rest of the stage: the acceleration rows of (19)
(`model.arm_kernels.acceleration_rows`, the readable model's own kernel), the covariance
derivative with ``F``'s structure used instead of stored::

    F P = [ P_v ; A P ; 0 ; 0 ]     (P_v: the velocity rows of P, A: the acceleration rows)

and the next stage's point. The readable observer builds ``F`` and calls `observers.ekf`;
``tests/simulation/test_robots.py`` holds whole Panda runs of the two within 1e-9 in every
discretisation. Why: the Panda's step takes 102–170 µs this way and about twice that through
numpy (``teleobs bench``: ``eaob_step_us_panda`` and its peer, eight runs).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numba import njit

from .._types import Matrix, Vector
from ..model.arm_kernels import acceleration_rows, applied_torque
from ..model.pinocchio_arm import PinocchioArm
from ..observers import EaobSettings, ExtendedActiveObserver
from .loop import _symmetrise


@njit(cache=True)
def _stage(x, P, xsb, Psb, kx, kp, stage, c, ddq, minv_upper, ddq_dq, ddq_dv, J6, YB, sign,
           axes, Q, kb, R_inv, y):
    """RK4 stage ``stage`` (0-3) at the point ``(x, P)`` (stage 0) or ``(xsb, Psb)``: its drift
    into ``kx[stage]``, its covariance derivative ``F P + (F P)ᵀ + Q`` into ``kp[stage]``
    (Kalman–Bucy, ``kb``: plus ``P Hᵀ R⁻¹ (y − H x)`` and ``− P Hᵀ R⁻¹ H P``), then the next
    stage's point ``x + c kx[stage]``, ``P + c kp[stage]`` into ``(xsb, Psb)``."""
    n = ddq.size
    m = axes.size
    nx = x.size
    xs = x if stage == 0 else xsb
    Ps = P if stage == 0 else Psb
    A = np.empty((n, nx))
    acceleration_rows(minv_upper, ddq_dq, ddq_dv, J6, YB, xs[2 * n:2 * n + m], sign, axes, A)
    k = kx[stage]
    for i in range(n):
        k[i] = xs[n + i]
        k[n + i] = ddq[i]
    for i in range(2 * n, nx):
        k[i] = 0.0
    FP = np.zeros((nx, nx))
    for i in range(n):
        for j in range(nx):
            FP[i, j] = Ps[n + i, j]
    for i in range(n):
        for c2 in range(nx):
            a = A[i, c2]
            if a != 0.0:
                for j in range(nx):
                    FP[n + i, j] += a * Ps[c2, j]
    kpp = kp[stage]
    for i in range(nx):
        for j in range(nx):
            kpp[i, j] = (FP[i, j] + FP[j, i]) + Q[i, j]
    if kb:
        # G = P Hᵀ R⁻¹ (nx, n)
        G = np.zeros((nx, n))
        for i in range(nx):
            for c2 in range(n):
                pc = Ps[i, c2]
                for d in range(n):
                    G[i, d] += pc * R_inv[c2, d]
        for i in range(nx):
            s = 0.0
            for d in range(n):
                s += G[i, d] * (y[d] - xs[d])
            k[i] += s
            for j in range(nx):
                s = 0.0
                for d in range(n):
                    s += G[i, d] * Ps[d, j]
                kpp[i, j] -= s
    if stage < 3:
        for i in range(nx):
            xsb[i] = x[i] + c * k[i]
            for j in range(nx):
                Psb[i, j] = P[i, j] + c * kpp[i, j]


@njit(cache=True)
def _finish(x, P, kx, kp, h, xn, Pn, symmetrise):
    """The RK4 combination of the four stages (``kx`` (4, n), ``kp`` (4, n, n)) into
    ``(xn, Pn)``, then ``Pn ← (Pn + Pnᵀ) / 2`` if ``symmetrise`` (after the last substep)."""
    n = x.size
    w = h / 6.0
    for i in range(n):
        xn[i] = x[i] + w * (kx[0, i] + 2.0 * kx[1, i] + 2.0 * kx[2, i] + kx[3, i])
        for k in range(n):
            Pn[i, k] = P[i, k] + w * (kp[0, i, k] + 2.0 * kp[1, i, k] + 2.0 * kp[2, i, k]
                                      + kp[3, i, k])
    if symmetrise:
        _symmetrise(Pn)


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
    """`observers.ekf.correct` for ``H = [I 0]``: Joseph form, symmetrised."""
    k = y.size
    n = x.size
    # S = H P Hᵀ + R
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
    return xn, Pn


@njit(cache=True)
def _nis(x, P, y, R):
    """`observers.ekf.nis` for ``H = [I 0]``."""
    k = y.size
    r = y - x[:k]
    z = _spd_solve(P[:k, :k] + R, r.reshape(k, 1))
    s = 0.0
    for i in range(k):
        s += r[i] * z[i, 0]
    return s


_STAGE_C = (0.5, 0.5, 1.0, 0.0)  # the next stage's point: x + (c h) k


class ArmEaob(ExtendedActiveObserver):
    """`ExtendedActiveObserver` on a `PinocchioArm`, its filter operations compiled (module
    docstring). Same constructor; the model must be a `PinocchioArm`. Like the arm's
    Pinocchio data, which it shares, one observer is not for concurrent use."""

    def __init__(self, model: PinocchioArm, settings: EaobSettings, force_sign: float):
        if not isinstance(model, PinocchioArm):
            raise TypeError(f"ArmEaob needs a PinocchioArm, got {type(model).__name__}")
        super().__init__(model, settings, force_sign)
        data = model.data
        # Pinocchio's outputs: views of its data, which its algorithms overwrite in place
        self._aba_out = (data.ddq, data.Minv, data.ddq_dq, data.ddq_dv)
        # scratch of `_rk4`, written before it is read and never returned
        n, nx = self.n, self.nx
        self._kx, self._kp = np.empty((4, nx)), np.empty((4, nx, nx))
        self._xsb, self._Psb, self._tau_f = np.empty(nx), np.empty((nx, nx)), np.empty(n)

    def _rk4(self, x: Vector, P: Matrix, tau: Vector, Q: Matrix, dt: float,
             y: Vector | None) -> tuple[Vector, Matrix]:
        # the continuous-discrete prediction (y None) or the Kalman–Bucy filter with y held
        arm, n, m, nx = self.model, self.n, self.m, self.nx
        substeps = self.settings.substeps
        h = dt / substeps
        x = np.ascontiguousarray(x, dtype=float)
        P = np.ascontiguousarray(P, dtype=float)
        tau = np.ascontiguousarray(tau, dtype=float)
        kb = y is not None
        yy = np.ascontiguousarray(y, dtype=float) if kb else tau
        fid, axes, sign, R_inv = arm.frame_id, arm.axes_index, self.force_sign, self.R_inv
        ddq, minv, ddq_dq, ddq_dv = self._aba_out
        kx, kp, xsb, Psb, tau_f = self._kx, self._kp, self._xsb, self._Psb, self._tau_f
        # θ's drift is zero, so a prediction sets the inertias once; the Kalman–Bucy gain
        # moves θ, so that form sets them at every stage
        model, data = arm.pinocchio_model(x[2 * n + m:])
        for sub in range(substeps):
            xs = x
            for stage in range(4):
                q, v = xs[:n], xs[n:2 * n]
                if kb:
                    model, data = arm.pinocchio_model(xs[2 * n + m:])
                J6 = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
                applied_torque(tau, J6, xs[2 * n:2 * n + m], axes, sign, tau_f)
                pin.computeABADerivatives(model, data, q, v, tau_f)
                _stage(x, P, xsb, Psb, kx, kp, stage, _STAGE_C[stage] * h, ddq, minv, ddq_dq,
                       ddq_dv, J6, arm.regressor(q, v, ddq), sign, axes, Q, kb, R_inv, yy)
                xs = xsb
            xn, Pn = np.empty(nx), np.empty((nx, nx))
            _finish(x, P, kx, kp, h, xn, Pn, sub == substeps - 1)
            x, P = xn, Pn
        return x, P

    def _predict(self, x: Vector, P: Matrix, tau: Vector, Q: Matrix, dt: float
                 ) -> tuple[Vector, Matrix]:
        return self._rk4(x, P, tau, Q, dt, None)

    def _absorb(self, x: Vector, P: Matrix, tau: Vector, y: Vector, dt: float
                ) -> tuple[Vector, Matrix]:
        return self._rk4(x, P, tau, self.settings.Q, dt, y)

    def _nis(self, x: Vector, P: Matrix, y: Vector, R: Matrix) -> float:
        return float(_nis(x, P, np.ascontiguousarray(y, dtype=float), R))

    def _correct(self, x: Vector, P: Matrix, y: Vector) -> tuple[Vector, Matrix]:
        return _correct(x, P, np.ascontiguousarray(y, dtype=float), self.R_d)


__all__ = ["ArmEaob"]
