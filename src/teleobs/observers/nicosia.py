r"""The Nicosia observer, Section 4.2.2, eqs. (20)-(21), with a nominal (non-adapted) model.

State ``(q̂, v̂)``; ``e = y − q̂`` with ``y`` the measured position::

    q̂̇ = v̂ + K1 e                                                   (20a)
    v̂̇ = M(q̂,θ)⁻¹ (T − C(q̂,v̂,θ) v̂ − g(q̂,θ) + K2 e)                (20b)
    f̂ = s J(q̂)⁻ᵀ K2 e,   s = +1 (master, f̂_h), −1 (slave, f̂_e)      (21)

(20) is integrated between samples by RK4 with the newest sample held, like the EAOB's
Kalman–Bucy form. ``g`` is added to (20b) so the observer also holds in a vertical plane.

``J⁻ᵀ`` at singular configurations
    The paper starts both arms at ``q = 0``, where ``det J = l1 l2 sin q2 = 0``. (21) is solved
    as the damped least-squares problem ``min ‖Jᵀ f − K2 e‖² + λ² ‖f‖²``, i.e.
    ``f = (J Jᵀ + λ² I)⁻¹ J K2 e``, with the variable damping of Nakamura & Hanafusa (1986):
    ``λ² = λ_max² (1 − (σ_min / ε)²)`` when the smallest singular value ``σ_min`` of ``J`` is
    below ``ε`` (``singular_threshold``, m), and ``λ = 0`` (the exact inverse) elsewhere.
    ``damping = 0`` switches the regularisation off: at an exactly singular ``J`` the estimate
    is then non-finite and the run stops as diverged.

Only the estimate of the force uses ``J⁻ᵀ``; the EAOB needs ``Jᵀ`` alone.

Bias at rest
    With the arm at rest, (20) settles where ``v̂ = −K1 e`` (a phantom velocity) and
    ``K2 e = −T + C(q̂, v̂) v̂``: the Coriolis term of the phantom velocity biases ``f̂`` by an
    amount quadratic in the force (``tests/observers/test_nicosia.py`` checks this fixed point).
    That is (20) as printed, kept as the paper's baseline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._types import Matrix, Vector
from ..model import ManipulatorModel
from ..plant.integrators import integrate
from .base import MISSING, USED, ForceEstimate, Measurement


@dataclass(frozen=True, slots=True)
class NicosiaSettings:
    """Gains ``K1`` (1/s) and ``K2`` (N·m/rad), (n, n); the nominal ``theta`` (p,); ``dt`` (s);
    ``substeps`` RK4 steps per sample; ``singular_threshold`` ``ε`` and ``damping`` ``λ_max``
    of the damped ``J⁻ᵀ`` (m)."""

    K1: Matrix
    K2: Matrix
    theta: Vector
    dt: float = 1e-3
    substeps: int = 4
    singular_threshold: float = 0.05
    damping: float = 0.05


@dataclass(frozen=True, slots=True)
class NicosiaState:
    """Time ``t`` (s), estimated positions ``q`` (rad) and velocities ``v`` (rad/s), and the
    last usable sample ``y`` (rad), held over missing ones."""

    t: float
    q: Vector
    v: Vector
    y: Vector


def damped_inverse_transpose(jac: Matrix, b: Vector, threshold: float, damping: float) -> Vector:
    """Solve ``Jᵀ f = b`` for ``f`` (``J`` (m, n); for m < n in the least-squares sense),
    damped near singularities (module docstring)."""
    sigma_min = np.linalg.svd(jac, compute_uv=False)[-1]
    lam2 = 0.0
    if damping > 0.0 and sigma_min < threshold:
        lam2 = damping**2 * (1.0 - (sigma_min / threshold) ** 2)
    if lam2 == 0.0:
        if sigma_min > 0.0 and jac.shape[0] == jac.shape[1]:
            return np.linalg.solve(jac.T, b)
        if sigma_min > 0.0:
            # m < n: the least-squares f of Jᵀ f = b (the pseudo-inverse of Jᵀ)
            return np.linalg.solve(jac @ jac.T, jac @ b)
        return np.full(jac.shape[0], np.nan)
    return np.linalg.solve(jac @ jac.T + lam2 * np.eye(jac.shape[0]), jac @ b)


class NicosiaObserver:
    """Nicosia observer on one arm (module docstring). Inputs: `Measurement`; outputs:
    `ForceEstimate` (``theta`` is the fixed nominal one); state: `NicosiaState`."""

    def __init__(self, model: ManipulatorModel, settings: NicosiaSettings, force_sign: float):
        self.model = model
        self.settings = settings
        self.force_sign = float(force_sign)

    def init(self, q0: Vector, v0: Vector, t0: float = 0.0) -> NicosiaState:
        """Start at the given positions and velocities."""
        return NicosiaState(t0, np.array(q0, dtype=float), np.array(v0, dtype=float),
                            np.array(q0, dtype=float))

    def _accel(self, q: Vector, v: Vector, tau: Vector, e: Vector) -> Vector:
        # (20b): M⁻¹ (T − C v − g + K2 e)
        return self.model.forward_dynamics(q, v, tau + self.settings.K2 @ e, self.settings.theta)

    def step(self, state: NicosiaState, meas: Measurement) -> tuple[NicosiaState, ForceEstimate]:
        """Integrate (20) from ``state.t`` to ``meas.t`` with ``meas.q`` held, then (21).

        A missing sample (any non-finite entry) is replaced by the last usable one: (20) has no
        separate prediction, so holding the sample is its predict-only step. No gate: Nicosia
        has no innovation covariance to test against.
        """
        st = self.settings
        n = state.q.size
        sample = USED if np.all(np.isfinite(meas.q)) else MISSING
        y = meas.q if sample == USED else state.y
        tau = meas.tau
        q, v = state.q, state.v
        dt = meas.t - state.t
        if dt > 0.0:
            def rhs(t: float, x: Vector) -> Vector:
                e = y - x[:n]
                return np.concatenate((x[n:] + st.K1 @ e, self._accel(x[:n], x[n:], tau, e)))

            x = integrate(rhs, state.t, np.concatenate((q, v)), dt, st.substeps)
            q, v = x[:n], x[n:]
        e = y - q
        f = self.force_sign * damped_inverse_transpose(
            self.model.jacobian(q), st.K2 @ e, st.singular_threshold, st.damping)
        est = ForceEstimate(q=q.copy(), v=v.copy(), a=self._accel(q, v, tau, e), f=f,
                            theta=np.array(st.theta, dtype=float), sample=sample)
        return NicosiaState(meas.t, q, v, np.array(y, dtype=float)), est


__all__ = ["NicosiaObserver", "NicosiaSettings", "NicosiaState", "damped_inverse_transpose"]
