r"""The Extended Active Observer (EAOB), S = 1, Sections 3.2 and 4.2.1, eqs. (17)-(19).

State layout (``n`` joints, ``m`` force axes, ``p`` inertial parameters; ``nx = 2n + m + p``)::

    x = [ q (n) | v (n) | f (m) | θ (p) ]      units: rad, rad/s, N, model units of θ

Drift (17a), ``s = +1`` on the master (``f = f_h``), ``s = −1`` on the slave (``f = f_e``)::

    f(x, T) = [ v ;  M(q,θ)⁻¹ (T − C(q,v,θ) v − g(q,θ) + s J(q)ᵀ f) ;  0 ;  0 ]

Its exact Jacobian (19), with ``a`` the drift's acceleration and ``τ = T + s Jᵀ f``::

    F = [[ 0,      I,      0,         0      ],
         [ ∂a/∂q,  ∂a/∂v,  s M⁻¹ Jᵀ,  ∂a/∂θ  ],
         [ 0,      0,      0,         0      ],
         [ 0,      0,      0,         0      ]]
    ∂a/∂q = −M⁻¹(∂M/∂q a + ∂(Cv)/∂q + ∂g/∂q) + s M⁻¹ ∂(Jᵀ f)/∂q,   ∂a/∂θ = −M⁻¹ Y(q, v, a)

Measurement (17b): ``y = H x + η``, ``H = [I 0 0 0]``. The ``∓`` signs printed in (9) and (19)
are not used: ``F`` is the derivative of this drift, checked against finite differences.

Discretisations (``discretisation``), all with the torque held over the sample period:

``"cd-ekf"`` (default)
    Continuous–discrete EKF: ``x̂̇ = f``, ``Ṗ = F P + P Fᵀ + Q`` integrated between samples
    (RK4), then a Joseph-form update with each sample and ``R_d = R / Ts``. ``Q`` and ``R``
    are the paper's numbers read as the continuous intensities of (8b); ``R / Ts`` is the
    sampled covariance equivalent to a measurement intensity ``R`` (Jazwinski 1970, §7.2).
    The default because the measurements *are* samples: this is the standard filter for a
    continuous model observed at discrete times, it agrees with ``"kalman-bucy"`` to first
    order in ``Ts``, and with the paper's numbers it is the only one of the three under which
    ``paper/nominal`` settles (the reproduction's discretisation study shows all three).
``"kalman-bucy"``
    (18a)-(18b) as printed: the continuous filter integrated between samples, with the newest
    sample ``y_k`` held over the interval that ends at it. ``Q``, ``R`` are intensities. A
    continuous filter absorbs samples only over time, so the first sample changes nothing.
    Explicit RK4 on this Riccati ODE is stable only while ``h λ_max(P_qq R⁻¹)`` stays below
    about 2.8 (``h`` the RK4 step): a prior far above ``R / h`` blows up, and the run stops as
    diverged (the other two forms take any prior).
``"discrete"``
    The paper's ``Q`` and ``R`` read as per-sample covariances: ``P⁻ = Φ P Φᵀ + Q``,
    ``R_d = R`` (``Φ`` from integrating ``Φ̇ = F Φ``). Gains far higher and noisier.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._types import Matrix, Vector
from ..model import ManipulatorModel
from . import ekf
from .base import MISSING, REJECTED, USED, ForceEstimate, Measurement

DISCRETISATIONS = ("kalman-bucy", "cd-ekf", "discrete")


@dataclass(frozen=True, slots=True)
class EaobSettings:
    """Tuning of one EAOB. ``Q`` (nx, nx), ``R`` (n, n), ``P0`` (nx, nx); ``dt`` the sample
    period (s); ``substeps`` RK4 steps per sample; ``theta0`` (p,) and ``f0`` (m,) the initial
    estimates of the parameters and the force; ``gate`` the largest normalised innovation
    squared a sample may have to be used (``inf``: no gate)."""

    Q: Matrix
    R: Matrix
    P0: Matrix
    theta0: Vector
    f0: Vector
    dt: float = 1e-3
    discretisation: str = "cd-ekf"
    substeps: int = 4
    gate: float = math.inf


@dataclass(frozen=True, slots=True)
class EaobState:
    """Time ``t`` (s) of the estimate, mean ``x`` (nx,) and covariance ``P`` (nx, nx)."""

    t: float
    x: Vector
    P: Matrix


class ExtendedActiveObserver:
    """EAOB on one arm (module docstring). Inputs: `Measurement`; outputs: `ForceEstimate`;
    state: `EaobState`.

    Parameters
    ----------
    model : the observer's model of the arm (its own, possibly wrong, ``θ`` is a state).
    settings : `EaobSettings`.
    force_sign : +1 on the master (estimates ``f_h``), −1 on the slave (estimates ``f_e``).

    `step` is written in four filter operations, `_predict`, `_absorb`, `_nis` and `_correct`
    (the `observers.ekf` functions on this model); a compiled twin overrides those alone
    (`teleobs.fast.arm.ArmEaob`).
    """

    def __init__(self, model: ManipulatorModel, settings: EaobSettings, force_sign: float):
        if settings.discretisation not in DISCRETISATIONS:
            raise ValueError(f"unknown EAOB discretisation {settings.discretisation!r}; "
                             f"choose one of {', '.join(DISCRETISATIONS)}")
        self.model = model
        self.settings = settings
        self.force_sign = float(force_sign)
        n, m, p = model.nq, model.n_task, model.n_theta
        self.n, self.m, self.p = n, m, p
        self.nx = 2 * n + m + p
        self.H = np.hstack((np.eye(n), np.zeros((n, self.nx - n))))
        self.R_inv = np.linalg.inv(settings.R)
        # sampled measurement covariance of each discretisation
        self.R_d = settings.R / settings.dt if settings.discretisation == "cd-ekf" else settings.R
        self._zero_Q = np.zeros((self.nx, self.nx))
        self._F0 = np.zeros((self.nx, self.nx))
        self._F0[:n, n:2 * n] = np.eye(n)
        self._f0 = np.zeros(self.nx)

    def split(self, x: Vector) -> tuple[Vector, Vector, Vector, Vector]:
        """``(q, v, f, θ)`` views of a state vector."""
        n, m = self.n, self.m
        return x[:n], x[n:2 * n], x[2 * n:2 * n + m], x[2 * n + m:]

    def drift(self, x: Vector, tau: Vector) -> Vector:
        """``f(x, T)`` of (17a)."""
        n = self.n
        q, v, f, theta = self.split(x)
        fx = self._f0.copy()
        fx[:n] = v
        fx[n:2 * n] = self.model.force_forward_dynamics(q, v, tau, f, theta, self.force_sign)
        return fx

    def drift_and_jacobian(self, x: Vector, tau: Vector) -> tuple[Vector, Matrix]:
        """``f(x, T)`` of (17a) and its exact Jacobian ``F`` (19)."""
        n = self.n
        q, v, f, theta = self.split(x)
        d = self.model.force_dynamics_derivatives(q, v, tau, f, theta, self.force_sign)
        F = self._F0.copy()  # holds the constant block ∂q̇/∂v = I
        # the acceleration rows [∂a/∂q, ∂a/∂v, ∂a/∂f, ∂a/∂θ]
        F[n:2 * n] = d.da_dx
        fx = self._f0.copy()
        fx[:n] = v
        fx[n:2 * n] = d.a
        return fx, F

    def init(self, q0: Vector, v0: Vector, t0: float = 0.0) -> EaobState:
        """Prior at ``t0``: ``x̂ = [q0, v0, f0, θ0]``, ``P = P0``."""
        st = self.settings
        x = np.concatenate((q0, v0, st.f0, st.theta0)).astype(float)
        return EaobState(t0, x, np.array(st.P0, dtype=float))

    def step(self, state: EaobState, meas: Measurement) -> tuple[EaobState, ForceEstimate]:
        """Predict from ``state.t`` to ``meas.t`` under ``meas.tau``, then use ``meas.q``.

        A missing sample (any non-finite entry) or one whose normalised innovation squared
        exceeds ``settings.gate`` is not used: the step predicts only. The gate is tested
        against the predicted state (``kalman-bucy``: the state at the interval's start, with
        the sampled equivalent ``R / Ts`` of the intensity).
        """
        st = self.settings
        x, P = state.x, state.P
        dt = meas.t - state.t
        tau, y = meas.tau, meas.q
        sample = USED if np.isfinite(y).all() else MISSING
        if st.discretisation == "kalman-bucy":
            if (sample == USED and dt > 0.0 and st.gate < math.inf
                    and self._nis(x, P, y, st.R / dt) > st.gate):
                sample = REJECTED
            # a continuous filter absorbs a sample only over time: none at the first sample
            if dt > 0.0:
                if sample == USED:
                    x, P = self._absorb(x, P, tau, y, dt)
                else:
                    x, P = self._predict(x, P, tau, st.Q, dt)
        else:
            if dt > 0.0:
                Q = st.Q if st.discretisation == "cd-ekf" else self._zero_Q
                x, P = self._predict(x, P, tau, Q, dt)
                if st.discretisation == "discrete":
                    P = P + st.Q
            if (sample == USED and st.gate < math.inf
                    and self._nis(x, P, y, self.R_d) > st.gate):
                sample = REJECTED
            if sample == USED:
                x, P = self._correct(x, P, y)
        return EaobState(meas.t, x, P), self.estimate(x, tau, sample)

    # -- the four filter operations of `step` ------------------------------------------------

    def _predict(self, x: Vector, P: Matrix, tau: Vector, Q: Matrix, dt: float
                 ) -> tuple[Vector, Matrix]:
        """`ekf.propagate` over ``dt`` under ``tau`` (``Q`` an intensity; zero: ``Φ P Φᵀ``)."""
        return ekf.propagate(x, P, lambda xx: self.drift_and_jacobian(xx, tau), Q, dt,
                             self.settings.substeps)

    def _absorb(self, x: Vector, P: Matrix, tau: Vector, y: Vector, dt: float
                ) -> tuple[Vector, Matrix]:
        """`ekf.kalman_bucy` over ``dt`` with ``y`` held (18a)-(18b)."""
        st = self.settings
        return ekf.kalman_bucy(x, P, lambda xx: self.drift_and_jacobian(xx, tau), st.Q, self.H,
                               self.R_inv, y, dt, st.substeps)

    def _nis(self, x: Vector, P: Matrix, y: Vector, R: Matrix) -> float:
        """`ekf.nis` of ``y`` against ``x`` with measurement covariance ``R``."""
        return ekf.nis(x, P, y, self.H, R)

    def _correct(self, x: Vector, P: Matrix, y: Vector) -> tuple[Vector, Matrix]:
        """`ekf.correct` with ``y`` and ``R_d``."""
        x, P, _ = ekf.correct(x, P, y, self.H, self.R_d)
        return x, P

    def estimate(self, x: Vector, tau: Vector, sample: int = USED) -> ForceEstimate:
        """The named estimate of state ``x``; ``a`` is the model acceleration under ``tau``;
        ``sample`` what became of the measurement (`ForceEstimate`)."""
        # one copy, so that the estimate shares no memory with the state
        q, v, f, theta = self.split(x.copy())
        a = self.model.force_forward_dynamics(q, v, tau, f, theta, self.force_sign)
        return ForceEstimate(q=q, v=v, a=a, f=f, theta=theta, sample=sample)


__all__ = ["DISCRETISATIONS", "EaobSettings", "EaobState", "ExtendedActiveObserver"]
