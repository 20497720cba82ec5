r"""The unscented EAOB (observer ``eaob-ukf``): the EAOB's model and tuning, (17a)-(17b), with
the unscented transform in place of the Jacobian (19), and θ kept positive by its
parametrisation.

State ``z = [q (n) | v (n) | f (m) | φ (p)]`` with ``θᵢ = exp(φᵢ)`` for every parameter whose
initial estimate is positive (the paper's arm: all of them, so no sigma point ever has a
negative inertia); a parameter that starts at 0 (a payload the model does not know, as on
`panda/payload`) cannot be log-parametrised and stays ``θᵢ = φᵢ``. The EAOB's ``Q`` and ``P0``
are carried to ``φ`` to first order at ``θ₀`` (``σ_φ = σ_θ / θ₀``).

Each step (`ukf_kernels.ukf_step`): the sigma points of ``(ẑ, P)``, each integrated over the
sample period under the torque held (RK4, the EAOB's ``substeps``), their weighted moments,
plus ``Q_d``; then the unscented update with the sample. θ̂ is the log-normal mean
``exp(φ̂ + P_φφ/2)``. ``eaob.discretisation``: ``"cd-ekf"``
reads ``Q``, ``R`` as intensities (``Q_d = Q Ts``, ``R_d = R / Ts``), ``"discrete"`` as
per-sample covariances. Sigma-point spread ``ukf.alpha``, ``ukf.beta``, ``ukf.kappa``
(defaults 0.5, 2, 0: the points at ``±0.5 √nx σ``; weights Wm₀ = −3, Wc₀ = −0.25). At α = 1
the points of a parameter that starts at 0 and stays linear (the Panda's payload, σ = 2 kg)
reach −8 kg, where the arm's mass matrix is not one, and the filter stops after 0.13 s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._types import Matrix, Vector, as_matrix, check_shapes
from ..model import ManipulatorModel, driver_for
from .base import ForceEstimate, Measurement
from .eaob import ExtendedActiveObserver, gate_threshold
from .ukf_kernels import ukf_step, ukf_work, unscented_weights

#: the EAOB discretisations the unscented form has
DISCRETISATIONS = ("cd-ekf", "discrete")


@dataclass(frozen=True, slots=True)
class UkfSettings:
    """Tuning in the EAOB's layout and units: ``Q``, ``P0`` (2n + m + p, 2n + m + p), ``R``
    (n, n), ``theta0`` (p,), ``f0`` (m,), ``dt`` (s), ``discretisation`` (`DISCRETISATIONS`),
    ``substeps`` RK4 steps per sample, ``gate`` the largest normalised innovation squared,
    and the sigma points' ``alpha``, ``beta``, ``kappa``."""

    Q: Matrix
    R: Matrix
    P0: Matrix
    theta0: Vector
    f0: Vector
    dt: float = 1e-3
    discretisation: str = "cd-ekf"
    substeps: int = 2
    gate: float = np.inf
    alpha: float = 0.5
    beta: float = 2.0
    kappa: float = 0.0


@dataclass(frozen=True, slots=True)
class UkfState:
    """Time ``t`` (s), mean ``z`` (nx,) with φ in place of θ, covariance ``P`` (nx, nx)."""

    t: float
    z: Vector
    P: Matrix


class UnscentedEaob:
    """The unscented EAOB on one arm (module docstring); the protocol of `base`."""

    #: θ is a state: ``ForceEstimate.theta`` is an estimate
    estimates_theta = True
    #: f is a state: no map from joint torques (`cartesian`'s "native")
    native_force = True

    def __init__(self, model: ManipulatorModel, settings: UkfSettings, force_sign: float):
        if settings.discretisation not in DISCRETISATIONS:
            raise ValueError(f"eaob-ukf: discretisation {settings.discretisation!r} is not one "
                             f"of {', '.join(DISCRETISATIONS)}")
        self.model, self.settings, self.force_sign = model, settings, float(force_sign)
        n, m, p = model.nq, model.n_task, model.n_theta
        self.n, self.m, self.p, self.nx = n, m, p, 2 * n + m + p
        nx = self.nx
        check_shapes("UkfSettings", Q=(settings.Q, (nx, nx)), R=(settings.R, (n, n)),
                     P0=(settings.P0, (nx, nx)), theta0=(settings.theta0, (p,)),
                     f0=(settings.f0, (m,)))
        theta0 = np.asarray(settings.theta0, dtype=float)
        #: which θ are exp(φ): those that start positive
        self.logmask = (theta0 > 0.0).astype(float)
        discrete = settings.discretisation == "discrete"
        Q = np.asarray(settings.Q, dtype=float)
        #: the per-sample process noise in θ's units; `ukf_step` carries it to φ at θ̂
        self.Qd = np.ascontiguousarray(Q if discrete else Q * settings.dt)
        self.P0 = np.ascontiguousarray(self._prior(np.asarray(settings.P0, float), theta0))
        R = np.asarray(settings.R, dtype=float)
        self.R_d = np.ascontiguousarray(R if discrete else R / settings.dt)
        self.Wm, self.Wc, self.gamma = unscented_weights(nx, settings.alpha, settings.beta,
                                                         settings.kappa)
        #: the share of Q_d added before the sigma points (`ukf_kernels.ukf_step`)
        self.before = 0.0 if discrete else 0.5
        self._step = driver_for(ukf_step, model)

    @staticmethod
    def speed(sc: Any, s: float) -> dict[str, Any]:
        """`teleobs compare`'s tuning scalar: both sides' force process noise times ``s``, as
        the EAOB's (`ExtendedActiveObserver.speed`)."""
        return ExtendedActiveObserver.speed(sc, s)

    @classmethod
    def from_scenario(cls, sc: Any, model: ManipulatorModel, side: str,
                      force_sign: float) -> UnscentedEaob:
        """The unscented EAOB of one side with the EAOB's tuning (the ``eaob`` section) and the
        ``ukf`` section's sigma points."""
        cfg = getattr(sc.eaob, side)
        settings = UkfSettings(
            Q=as_matrix(cfg.Q), R=as_matrix(cfg.R), P0=as_matrix(cfg.P0),
            theta0=sc.model.theta_scale * np.array(sc.robot.theta, dtype=float),
            f0=np.array(cfg.f0, dtype=float), dt=sc.dt, discretisation=sc.eaob.discretisation,
            substeps=sc.eaob.substeps, gate=gate_threshold(sc.eaob.gate, model.nq),
            alpha=sc.ukf.alpha, beta=sc.ukf.beta, kappa=sc.ukf.kappa)
        return cls(model, settings, force_sign)

    def _prior(self, P0: Matrix, theta0: Vector) -> Matrix:
        """``P0`` carried to φ: a log-normal θ with ``θ0``'s mean and ``P0``'s variance,
        ``σ_φ² = log(1 + σ_θ²/θ0²)``, its correlations kept (a first-order map would give
        ``σ_θ/θ0``, which overstates a wide prior: 2.2 against 1.3 at the paper's θ1)."""
        nx, k = self.nx, 2 * self.n + self.m
        sd = np.sqrt(np.diag(P0))
        new = sd.copy()
        for i in range(self.p):
            if self.logmask[i] > 0:
                new[k + i] = np.sqrt(np.log1p(P0[k + i, k + i] / theta0[i] ** 2))
        scale = np.divide(new, sd, out=np.ones(nx), where=sd > 0)
        return scale[:, None] * P0 * scale[None, :]

    def theta(self, z: Vector, P: Matrix) -> Vector:
        """θ̂ of a state: the mean ``exp(φ̂ + P_φφ/2)`` of a log-normal θ (its median
        ``exp(φ̂)`` would start the paper's θ1 at 0.41 for θ0 = 1), else ``φ̂`` (a new
        array)."""
        k = 2 * self.n + self.m
        phi = z[k:]
        return np.where(self.logmask > 0, np.exp(phi + 0.5 * np.diag(P)[k:]), phi)

    def init(self, q0: Vector, v0: Vector, t0: float = 0.0) -> UkfState:
        """Prior at ``t0``: ``[q0, v0, f0, log θ0]``, ``P0`` carried to φ."""
        st = self.settings
        theta0 = np.asarray(st.theta0, dtype=float)
        # the log-normal prior whose mean is θ0: μ_φ = log θ0 − σ_φ²/2
        k = 2 * self.n + self.m
        var = np.diag(self.P0)[k:]
        phi = np.where(self.logmask > 0,
                       np.log(np.where(theta0 > 0, theta0, 1.0)) - 0.5 * var, theta0)
        z = np.concatenate((q0, v0, st.f0, phi)).astype(float)
        return UkfState(t0, z, self.P0.copy())

    def step(self, state: UkfState, meas: Measurement) -> tuple[UkfState, ForceEstimate]:
        """Predict from ``state.t`` to ``meas.t`` under ``meas.tau``, then use ``meas.q`` (a
        missing or gated sample: predict only)."""
        st = self.settings
        z, P = np.array(state.z, dtype=float), np.array(state.P, dtype=float)
        tau = np.ascontiguousarray(meas.tau, dtype=float)
        y = np.ascontiguousarray(meas.q, dtype=float)
        sample = self._step(self.model.params, z, P, float(meas.t - state.t), tau, y,
                            self.force_sign, self.n, self.m, self.p, self.logmask, self.Qd,
                            self.before, self.R_d, self.Wm, self.Wc, self.gamma,
                            int(st.substeps), float(st.gate), ukf_work(self.n, self.p, self.nx))
        n, m = self.n, self.m
        q, v, f = z[:n].copy(), z[n:2 * n].copy(), z[2 * n:2 * n + m].copy()
        theta = self.theta(z, P)
        a = self.model.force_forward_dynamics(q, v, tau, f, theta, self.force_sign)
        return UkfState(meas.t, z, P), ForceEstimate(q=q, v=v, a=a, f=f, theta=theta,
                                                      sample=int(sample))


__all__ = ["DISCRETISATIONS", "UkfSettings", "UkfState", "UnscentedEaob"]
