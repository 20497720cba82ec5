r"""The super-twisting observer of Daly and Wang (IEEE TCST 22(1), 2014), the paper's own
teleoperation reference: the second-order sliding-mode observer of Davila, Fridman and Levant
(IEEE TAC 50(11), 2005) for a mechanical system, the external torque from its equivalent output
injection. Position samples only.

State ``x = [q̂, v̂, w₁, w₂, w₃]`` (5n,); per joint, with ``e = y − q̂``::

    q̂̇ = v̂ + λ |e|^½ sgn(e)
    v̂̇ = FD(y, v̂, τ, θ) + α sgn(e)                 (Davila's form: the model at the sample)
    ẇ₁ = ω_c (α sgn(e) − w₁),  ẇ₂ = ω_c (w₁ − w₂),  ẇ₃ = ω_c (w₂ − w₃)
    τ̂_ext = M(y) w₃,   f̂ = s J(q̂)⁻ᵀ τ̂_ext           (`eso.eso_estimate`: damped J⁻ᵀ)

In the sliding mode (``e = ė = 0`` in finite time, when ``α`` bounds the unknown
acceleration, ``M⁻¹ τ_ext`` included) the mean of ``α sgn(e)`` is that acceleration, and the
third-order low-pass ``ω_c³/(s + ω_c)³`` at ``cutoff`` recovers it (t50 of a step about
2.674/ω_c once sliding). Integrated between samples by explicit Euler, as written (``substeps``
steps per sample, the sample interpolated linearly from the last one, as the ESO does: holding
the newest left a moving arm off the sliding surface, 1.1e-3 rad, measured); a missing sample
is replaced by the last usable one.
Explicit Euler makes the sign chatter: at rest under a 0.4 N·m torque, noise-free, one step per
1 ms sample leaves a 0.48 N·m standard deviation on τ̂ after the low-pass, ten steps 0.0013
(measured; a scenario's default is ten). The nominal θ is
not adapted. A scenario's defaults are the ilVecc implementation's 2-DOF master's at 1 ms
(α = 25, λ = 7.5, on both sides; its slave's are α = 16.5, λ = 3) and ω_c = 44 rad/s (7 Hz).

The equations are the drivers `sta_step` and `sta_torque`; the compiled loop calls them too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import njit
from .._types import Vector, check_shapes
from ..model import ManipulatorModel, driver_for
from ..model.planar2r_kernels import forward_dynamics, inverse_dynamics
from .base import ForceEstimate, Measurement, usable_sample
from .cartesian import map_settings
from .eso import eso_estimate, eso_work


@dataclass(frozen=True, slots=True)
class StaSettings:
    """Per-joint gains ``alpha`` α (rad/s²) and ``lam`` λ (rad^½/s), (n,); ``cutoff`` ω_c of the
    equivalent injection's low-pass (rad/s); nominal ``theta`` (p,); ``dt`` (s); ``substeps``
    Euler steps per sample; the damped ``J⁻ᵀ``'s ``singular_threshold`` and ``damping`` (m)."""

    alpha: Vector
    lam: Vector
    theta: Vector
    cutoff: float = 44.0
    dt: float = 1e-3
    substeps: int = 1
    singular_threshold: float = 0.05
    damping: float = 0.05


@dataclass(frozen=True, slots=True)
class StaState:
    """Time ``t`` (s), the state ``x = [q̂, v̂, w₁, w₂, w₃]`` (5n,) and the last usable sample
    ``y`` (rad)."""

    t: float
    x: Vector
    y: Vector


@njit
def sta_work(n, m):
    """Scratch arrays of `sta_step`, `sta_torque` and the estimate (`eso.eso_work`'s)."""
    return np.empty(n), np.empty(n), np.zeros(n), np.empty(3 * n), eso_work(n, m, 1)


@njit
def sta_step(model, x, dt, tau, y0, y, alpha, lam, cutoff, theta, substeps, work, n):
    """Integrate the observer (module docstring) over ``dt`` in place on ``x`` (explicit Euler,
    ``substeps`` steps), the torque ``tau`` held and the sample going linearly from ``y0`` (the
    last) to ``y``; ``n`` joints."""
    a, yk, _, _, _ = work
    if dt <= 0.0:
        return
    h = dt / substeps
    for k in range(substeps):
        # the sample where this step starts
        for i in range(n):
            yk[i] = y0[i] + (k / substeps) * (y[i] - y0[i])
        # the model's acceleration at the sample: v̂̇ without the injection
        forward_dynamics(model, yk, x[n:2 * n], tau, theta, a)
        for i in range(n):
            e = yk[i] - x[i]
            sgn = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
            u = alpha[i] * sgn
            w1, w2, w3 = x[2 * n + i], x[3 * n + i], x[4 * n + i]
            x[i] += h * (x[n + i] + lam[i] * math.sqrt(abs(e)) * sgn)
            x[n + i] += h * (a[i] + u)
            # the equivalent injection's low-pass ω_c³/(s + ω_c)³, stage by stage
            x[2 * n + i] = w1 + h * cutoff * (u - w1)
            x[3 * n + i] = w2 + h * cutoff * (w1 - w2)
            x[4 * n + i] = w3 + h * cutoff * (w2 - w3)


@njit
def sta_torque(model, x, y, theta, work, z, n):
    """``z = [q̂, v̂, τ̂_ext]`` (3n,) with ``τ̂_ext = M(y) w₃`` (as ``ID(y, 0, w₃) − ID(y, 0, 0)``)."""
    _, g, zero, _, _ = work
    # (g is free here: the steps are done)
    inverse_dynamics(model, y, zero, x[4 * n:5 * n], theta, z[2 * n:])
    inverse_dynamics(model, y, zero, zero, theta, g)
    for i in range(n):
        z[i], z[n + i] = x[i], x[n + i]
        z[2 * n + i] -= g[i]


class StaObserver:
    """The super-twisting observer on one arm (module docstring). Inputs: `Measurement`;
    outputs: `ForceEstimate` (``theta`` the fixed nominal one); state: `StaState`."""

    #: θ is the nominal one: ``ForceEstimate.theta`` is not an estimate
    estimates_theta = False

    def __init__(self, model: ManipulatorModel, settings: StaSettings, force_sign: float):
        self.model = model
        self.settings = settings
        self.force_sign = float(force_sign)
        n = model.nq
        check_shapes("StaSettings", alpha=(settings.alpha, (n,)), lam=(settings.lam, (n,)),
                     theta=(settings.theta, (model.n_theta,)))
        self._step = driver_for(sta_step, model)
        self._torque = driver_for(sta_torque, model)
        self._estimate = driver_for(eso_estimate, model)
        self._alpha = np.ascontiguousarray(settings.alpha, dtype=float)
        self._lam = np.ascontiguousarray(settings.lam, dtype=float)
        self._theta = np.ascontiguousarray(settings.theta, dtype=float)

    @staticmethod
    def speed(sc: Any, s: float) -> dict[str, Any]:
        """`teleobs compare`'s tuning scalar: the low-pass ``sta.cutoff`` times ``s`` (α and λ,
        the sliding mode's, stay)."""
        return {"sta.cutoff": float(sc.sta.cutoff) * s}

    @classmethod
    def from_scenario(cls, sc: Any, model: ManipulatorModel, side: str,
                      force_sign: float) -> StaObserver:
        """The observer of one side as a scenario's ``sta`` section says, nominal θ
        (``model.theta_scale`` times the true θ)."""
        cfg, n = getattr(sc.sta, side), model.nq
        settings = StaSettings(
            alpha=np.full(n, float(cfg.alpha)), lam=np.full(n, float(cfg.lam)),
            theta=sc.model.theta_scale * np.array(sc.robot.theta, dtype=float),
            cutoff=sc.sta.cutoff, dt=sc.dt, substeps=sc.sta.substeps,
            **map_settings(sc.cartesian))
        return cls(model, settings, force_sign)

    def init(self, q0: Vector, v0: Vector, t0: float = 0.0) -> StaState:
        """Start at the given positions and velocities, no external torque."""
        n = self.model.nq
        x = np.zeros(5 * n)
        x[:n], x[n:2 * n] = q0, v0
        return StaState(t0, x, np.array(q0, dtype=float))

    def step(self, state: StaState, meas: Measurement) -> tuple[StaState, ForceEstimate]:
        """Integrate from ``state.t`` to ``meas.t``, the sample interpolated from the last one,
        then the estimate. A missing sample is replaced by the last usable one."""
        st, model = self.settings, self.model
        n, m = model.nq, model.n_task
        y, sample = usable_sample(meas, state.y)
        tau = np.ascontiguousarray(meas.tau, dtype=float)
        x = state.x.copy()
        work = sta_work(n, m)
        self._step(model.params, x, float(meas.t - state.t), tau, state.y, y, self._alpha,
                   self._lam, float(st.cutoff), self._theta, int(st.substeps), work, n)
        z, f, a = work[3], np.empty(m), np.empty(n)
        self._torque(model.params, x, y, self._theta, work, z, n)
        self._estimate(model.params, z, tau, self._theta, self.force_sign,
                       float(st.singular_threshold), float(st.damping), work[4], f, a, n, m)
        est = ForceEstimate(q=x[:n].copy(), v=x[n:2 * n].copy(), a=a, f=f,
                            theta=self._theta.copy(), sample=sample)
        return StaState(meas.t, x, np.array(y, dtype=float)), est


__all__ = ["StaObserver", "StaSettings", "StaState", "sta_step", "sta_torque", "sta_work"]
