r"""The linear extended-state observer (ESO), from position samples alone: the external joint
torque as extra states (a force chain of order S = 1 or 2), tuned by one bandwidth.

State ``z = [q̂, v̂, d̂]`` (S = 1) or ``[q̂, v̂, d̂, d̂₁]`` (S = 2), ``(2 + S) n``; ``d`` the
external joint torque ``s J(q)ᵀ f`` (``s = +1`` master, ``−1`` slave); ``e = y − q̂``::

    q̂̇ = v̂                      + L₁ e
    v̂̇ = FD(q̂, v̂, τ + d̂, θ)     + L₂ e
    d̂̇ = (d̂₁ if S = 2, else 0)  + L₃ e
    d̂₁̇ =                          L₄ e        (S = 2)
    f̂ = s J(q̂)⁻ᵀ d̂                            (`cartesian`: damped near singularities)

integrated between samples by RK4 with ``y`` interpolated linearly from the last sample to the
new one (holding the newest, as Nicosia's (20) does, leads the arm by half a sample: with
ω = 50 rad/s that alone is a 0.02 N phantom force on a moving arm, measured). ``L``
((2 + S) n, n) is any constant gain; `eso_gains` is the bandwidth parametrisation (Gao 2003):
for the arm linearised at ``q₀`` as a double integrator (gravity's stiffness ``∂g/∂q``
neglected: exact in the horizontal plane) every pole of the estimation error sits at ``−ω``,
``L = [c₁ω I, c₂ω² I, c₃ω³ M(q₀), (c₄ω⁴ M(q₀))]`` with ``cₖ`` the binomial coefficients of
``(s + ω)^(S+2)``. At rest ``d̂/d = ω³/(s + ω)³`` (S = 1: a step's t50 is 2.674/ω, no
overshoot) or ``(4ω³ s + ω⁴)/(s + ω)⁴`` (S = 2: the zero makes it faster, t50 = 1.392/ω, and
a step overshoots by 34.8% at t = 4/ω; in exchange a ramp is followed without lag). The
nominal θ is not adapted.

The equations are the drivers `eso_step` and `eso_estimate` (`cartesian.damped_inverse_transpose`
maps d̂ to f̂).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import njit
from .._types import Matrix, Vector, check_shapes
from ..model import ManipulatorModel, driver_for
from ..model.planar2r_kernels import forward_dynamics, jacobian
from ..plant.integrators import NODES, rk4_combine, rk4_point
from .base import ForceEstimate, Measurement, usable_sample
from .cartesian import damped_inverse_transpose, map_settings

#: the orders S of the force chain
ORDERS = (1, 2)
#: t50 of the step response at rest (module docstring), times ω, per order S
T50_TIMES_OMEGA = {1: 2.6740603, 2: 1.3923063}
#: the step response's peak (1: none above the step) per order S
PEAK = {1: 1.0, 2: 1.3479971}


def eso_gains(M0: Matrix, omega: float, order: int) -> Matrix:
    """The bandwidth parametrisation ``L`` ((2 + S) n, n) (module docstring), ``M0`` the nominal
    mass matrix at the linearisation point, ``omega`` (rad/s) the poles' place."""
    if order not in ORDERS:
        raise ValueError(f"eso order {order}: expected one of {ORDERS}")
    n, k = M0.shape[0], order + 2
    eye = np.eye(n)
    blocks = []
    for j in range(1, k + 1):
        c = math.comb(k, j) * omega ** j
        # the first two rows of blocks act on q̂, v̂; the force chain's are scaled by M
        blocks.append(c * (eye if j <= 2 else M0))
    return np.vstack(blocks)


@dataclass(frozen=True, slots=True)
class EsoSettings:
    """Gain ``L`` ((2 + S) n, n), force-chain ``order`` S, nominal ``theta`` (p,), ``dt`` (s),
    ``substeps`` RK4 steps per sample, and the damped ``J⁻ᵀ``'s ``singular_threshold`` and
    ``damping`` (m)."""

    L: Matrix
    order: int
    theta: Vector
    dt: float = 1e-3
    substeps: int = 2
    singular_threshold: float = 0.05
    damping: float = 0.05


@dataclass(frozen=True, slots=True)
class EsoState:
    """Time ``t`` (s), the state ``z`` ((2 + S) n,) and the last usable sample ``y`` (rad)."""

    t: float
    z: Vector
    y: Vector


@njit
def eso_work(n, m, order):
    """Scratch arrays of `eso_step` and `eso_estimate`."""
    nz = (2 + order) * n
    return (np.empty((4, nz)), np.empty(nz), np.empty(n), np.empty(n), np.empty((m, n)))


@njit
def eso_step(model, z, dt, tau, y0, y, L, theta, order, substeps, work, n):
    """Integrate the ESO (module docstring) over ``dt`` in place on ``z``, the torque ``tau``
    held and the sample going linearly from ``y0`` (the last) to ``y`` (RK4, ``substeps``
    steps); ``n`` joints."""
    K, zs, e, b, _ = work
    nz = (2 + order) * n
    if dt > 0.0:
        h = dt / substeps
        for k in range(substeps):
            for s in range(4):
                p = z
                if s:
                    rk4_point(z, K[s - 1], NODES[s] * h, zs, nz)
                    p = zs
                # where the stage is in the sample period (0 … 1)
                w = (k + NODES[s]) / substeps
                for i in range(n):
                    e[i] = y0[i] + w * (y[i] - y0[i]) - p[i]
                    # q̂̇ = v̂; the force chain d̂̇ = d̂₁ (S = 2), d̂₁̇ = 0
                    K[s, i] = p[n + i]
                    K[s, 2 * n + i] = p[3 * n + i] if order == 2 else 0.0
                    if order == 2:
                        K[s, 3 * n + i] = 0.0
                    b[i] = tau[i] + p[2 * n + i]
                # v̂̇ = FD(q̂, v̂, τ + d̂, θ)
                forward_dynamics(model, p[:n], p[n:2 * n], b, theta, K[s, n:2 * n])
                # + L e
                for r in range(nz):
                    acc = 0.0
                    for j in range(n):
                        acc += L[r, j] * e[j]
                    K[s, r] += acc
            rk4_combine(z, K, h, nz)


@njit
def eso_estimate(model, z, tau, theta, sign, threshold, damping, work, f, a, n, m):
    """``f̂ = s J(q̂)⁻ᵀ d̂`` into ``f`` and the model acceleration ``FD(q̂, v̂, τ + d̂, θ)`` into
    ``a``; ``n`` joints, ``m`` task axes."""
    _, _, _, b, J = work
    for i in range(n):
        b[i] = z[2 * n + i]
    jacobian(model, z[:n], J)
    damped_inverse_transpose(J, b, threshold, damping, f)
    for i in range(m):
        f[i] = sign * f[i]
    for i in range(n):
        b[i] = tau[i] + z[2 * n + i]
    forward_dynamics(model, z[:n], z[n:2 * n], b, theta, a)


class EsoObserver:
    """The ESO on one arm (module docstring). Inputs: `Measurement`; outputs: `ForceEstimate`
    (``theta`` is the fixed nominal one); state: `EsoState`."""

    #: θ is the nominal one: ``ForceEstimate.theta`` is not an estimate
    estimates_theta = False

    def __init__(self, model: ManipulatorModel, settings: EsoSettings, force_sign: float):
        self.model = model
        self.settings = settings
        self.force_sign = float(force_sign)
        n = model.nq
        if settings.order not in ORDERS:
            raise ValueError(f"EsoSettings.order = {settings.order}: expected one of {ORDERS}")
        check_shapes("EsoSettings", L=(settings.L, ((2 + settings.order) * n, n)),
                     theta=(settings.theta, (model.n_theta,)))
        self._step = driver_for(eso_step, model)
        self._estimate = driver_for(eso_estimate, model)
        self._L = np.ascontiguousarray(settings.L, dtype=float)
        self._theta = np.ascontiguousarray(settings.theta, dtype=float)

    @staticmethod
    def speed(sc: Any, s: float) -> dict[str, Any]:
        """`teleobs compare`'s tuning scalar: ``eso.bandwidth`` times ``s``."""
        return {"eso.bandwidth": float(sc.eso.bandwidth) * s}

    @classmethod
    def from_scenario(cls, sc: Any, model: ManipulatorModel, side: str,
                      force_sign: float) -> EsoObserver:
        """The ESO of one side as a scenario's ``eso`` section says: bandwidth gains at
        ``robot.q0`` with the nominal θ (``model.theta_scale`` times the true θ)."""
        cfg = sc.eso
        theta = sc.model.theta_scale * np.array(sc.robot.theta, dtype=float)
        M0 = model.mass_matrix(np.array(sc.robot.q0, dtype=float), theta)
        settings = EsoSettings(
            L=eso_gains(M0, cfg.bandwidth, cfg.order), order=cfg.order, theta=theta, dt=sc.dt,
            substeps=cfg.substeps, **map_settings(sc.cartesian))
        return cls(model, settings, force_sign)

    def init(self, q0: Vector, v0: Vector, t0: float = 0.0) -> EsoState:
        """Start at the given positions and velocities, no external torque."""
        n = self.model.nq
        z = np.zeros((2 + self.settings.order) * n)
        z[:n], z[n:2 * n] = q0, v0
        return EsoState(t0, z, np.array(q0, dtype=float))

    def step(self, state: EsoState, meas: Measurement) -> tuple[EsoState, ForceEstimate]:
        """Integrate from ``state.t`` to ``meas.t`` (the sample interpolated from the last),
        then the estimate. A missing sample is replaced by the last usable one."""
        st, model = self.settings, self.model
        n, m = model.nq, model.n_task
        y, sample = usable_sample(meas, state.y)
        tau = np.ascontiguousarray(meas.tau, dtype=float)
        z = state.z.copy()
        work = eso_work(n, m, st.order)
        self._step(model.params, z, float(meas.t - state.t), tau, state.y, y, self._L,
                   self._theta, int(st.order), int(st.substeps), work, n)
        f, a = np.empty(m), np.empty(n)
        self._estimate(model.params, z, tau, self._theta, self.force_sign,
                       float(st.singular_threshold), float(st.damping), work, f, a, n, m)
        est = ForceEstimate(q=z[:n].copy(), v=z[n:2 * n].copy(), a=a, f=f,
                            theta=self._theta.copy(), sample=sample)
        return EsoState(meas.t, z, np.array(y, dtype=float)), est


__all__ = ["ORDERS", "PEAK", "T50_TIMES_OMEGA", "EsoObserver", "EsoSettings", "EsoState",
           "eso_estimate", "eso_gains", "eso_step", "eso_work"]
