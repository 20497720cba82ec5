r"""The Extended Active Observer (EAOB), Sections 3.2 and 4.2.1, eqs. (5)-(8), (17)-(19).

State layout (``n`` joints, ``m`` force axes, ``p`` inertial parameters, active state of order
``S``; ``nx = 2n + S m + p``)::

    x = [ q (n) | v (n) | f (m) | θ (p) | f⁽¹⁾ (m) … f⁽ˢ⁻¹⁾ (m) ]   units: rad, rad/s, N, θ's,
                                                                   N/s, N/s²

``S = 1`` (the paper's simulations, the default) is a random walk on ``f``; ``S = 2, 3`` make
``ḟ`` (and ``f̈``) states whose last derivative is the white noise (`force_chain`, where the
chain's rows of the drift and ``F`` are, and its exact discrete model).

Drift (17a), ``s = +1`` on the master (``f = f_h``), ``s = −1`` on the slave (``f = f_e``)::

    f(x, T) = [ v ;  M(q,θ)⁻¹ (T − C(q,v,θ) v − g(q,θ) + s J(q)ᵀ f) ;  0 ;  0 ]     (S = 1)

Its exact Jacobian (19), with ``a`` the drift's acceleration and ``τ = T + s Jᵀ f``::

    F = [[ 0,      I,      0,         0      ],
         [ ∂a/∂q,  ∂a/∂v,  s M⁻¹ Jᵀ,  ∂a/∂θ  ],
         [ 0,      0,      0,         0      ],
         [ 0,      0,      0,         0      ]]
    ∂a/∂q = −M⁻¹(∂M/∂q a + ∂(Cv)/∂q + ∂g/∂q) + s M⁻¹ ∂(Jᵀ f)/∂q,   ∂a/∂θ = −M⁻¹ Y(q, v, a)

Measurement (17b): ``y = H x + η``, ``H = [I 0 0 0]``. The ``∓`` signs printed in (9) and (19)
are not used: ``F`` is the derivative of this drift, checked against finite differences.

The step is one compiled driver, `eaob_kernels.eaob_step` (the filter operations in
`ekf_kernels`, the model's rows of (19) from its kernels); this class is its readable interface.
`observers.ekf` is a dense numpy EKF kept as the tests' oracle.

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
    continuous filter absorbs samples only over time, so the first sample changes nothing. The
    innovation gate uses the sampled equivalent ``R / Ts``.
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
from typing import Any

import numpy as np
from scipy.special import chdtri

from .._types import Matrix, Vector, as_matrix, check_shapes
from ..model import ManipulatorModel, driver_for
from ..model.base import is_closed_form
from .base import USED, ForceEstimate, Measurement
from .eaob_kernels import (
    eaob_step,
    eaob_step_closed_form,
    eaob_step_sqrt,
    eaob_step_sqrt_closed_form,
    eaob_work,
    sqrt_work,
)
from .force_chain import ORDERS, chain_size, chain_states, expand

DISCRETISATIONS = ("kalman-bucy", "cd-ekf", "discrete")  # codes of `eaob_kernels`
#: how the covariance is carried: ``P`` itself, or its Cholesky factor (`eaob_step_sqrt`)
FORMS = ("standard", "sqrt")


def gate_threshold(probability: float, n: int) -> float:
    """The chi²(n) quantile at ``probability``: the largest normalised innovation squared a
    sample may have (``inf`` for ``probability = 1``, no gate)."""
    return float(chdtri(n, 1.0 - probability)) if probability < 1.0 else math.inf


@dataclass(frozen=True, slots=True)
class EaobSettings:
    """Tuning of one EAOB. ``Q``, ``P0`` (2n + m + p, 2n + m + p) in the paper's layout,
    ``R`` (n, n); ``dt`` the sample period (s); ``substeps`` RK4 steps per sample; ``theta0``
    (p,) and ``f0`` (m,) the initial estimates of the parameters and the force; ``gate`` the
    largest normalised innovation squared a sample may have to be used (``inf``: no gate);
    ``theta_min``, ``theta_max`` (p,) bounds of θ̂ (``None``: none, the paper's), kept by an
    estimate projection at the end of each step (`ekf_kernels.project_box`); ``order`` the
    active state's ``S``: for ``S > 1`` ``Q``'s force block is the intensity of the force's
    ``S``-th derivative and each derivative's prior is ``P0``'s force block
    (`force_chain.expand`); ``form`` the covariance's (`FORMS`): ``"sqrt"`` carries its
    Cholesky factor ``S`` (``P = S Sᵀ``, kept positive definite by construction; needs a
    positive-definite ``P0``)."""

    Q: Matrix
    R: Matrix
    P0: Matrix
    theta0: Vector
    f0: Vector
    dt: float = 1e-3
    discretisation: str = "cd-ekf"
    substeps: int = 4
    gate: float = math.inf
    order: int = 1
    form: str = "standard"
    theta_min: Vector | None = None
    theta_max: Vector | None = None


@dataclass(frozen=True, slots=True)
class EaobState:
    """Time ``t`` (s) of the estimate, mean ``x`` (nx,) and covariance ``P`` (nx, nx); in the
    square-root form also ``S``, the lower-triangular factor the filter carries
    (``P = S Sᵀ``)."""

    t: float
    x: Vector
    P: Matrix
    S: Matrix | None = None


def scaled_force_noise(Q: Any, sc: Any, s: float) -> Any:
    """A scenario's ``Q`` (diagonal or full, layout ``[q, v, f, θ]``) with the force rows and
    columns scaled so that the force block is ``s`` times as large (``D Q D``, ``D`` = √s on f)."""
    Qm = as_matrix(Q)
    n, p = len(sc.robot.q0), len(sc.robot.theta)
    d = np.ones(Qm.shape[0])
    d[2 * n:Qm.shape[0] - p] = np.sqrt(s)
    out = d[:, None] * Qm * d[None, :]
    if np.ndim(Q) == 1:
        return [float(x) for x in np.diag(out)]
    return [[float(x) for x in row] for row in out]


class ExtendedActiveObserver:
    """EAOB on one arm (module docstring). Inputs: `Measurement`; outputs: `ForceEstimate`;
    state: `EaobState`, passed in and returned (the object keeps only its settings; its model,
    a Pinocchio arm, keeps scratch data: one observer is not for concurrent use).

    Parameters
    ----------
    model : the observer's model of the arm (its own, possibly wrong, ``θ`` is a state).
    settings : `EaobSettings`.
    force_sign : +1 on the master (estimates ``f_h``), −1 on the slave (estimates ``f_e``).
    """

    #: θ is a state: ``ForceEstimate.theta`` is an estimate
    estimates_theta = True
    #: f is a state: no map from joint torques (`cartesian`'s "native")
    native_force = True

    def __init__(self, model: ManipulatorModel, settings: EaobSettings, force_sign: float):
        if settings.discretisation not in DISCRETISATIONS:
            raise ValueError(f"unknown EAOB discretisation {settings.discretisation!r}; "
                             f"choose one of {', '.join(DISCRETISATIONS)}")
        if settings.order not in ORDERS:
            raise ValueError(f"EAOB order {settings.order!r}: must be one of "
                             f"{', '.join(map(str, ORDERS))}")
        if settings.form not in FORMS:
            raise ValueError(f"unknown EAOB form {settings.form!r}; choose one of "
                             f"{', '.join(FORMS)}")
        self.model = model
        self.settings = settings
        self.force_sign = float(force_sign)
        n, m, p = model.nq, model.n_task, model.n_theta
        self.n, self.m, self.p = n, m, p
        self.order = int(settings.order)
        self.nx = chain_size(n, m, p, self.order)
        base = 2 * n + m + p
        check_shapes("EaobSettings", Q=(settings.Q, (base, base)), R=(settings.R, (n, n)),
                     P0=(settings.P0, (base, base)), theta0=(settings.theta0, (p,)),
                     f0=(settings.f0, (m,)))
        #: the bounds of θ̂ the step keeps (∓inf: none)
        self.theta_min, self.theta_max = self._bounds(settings, p)
        self.code = DISCRETISATIONS.index(settings.discretisation)
        self.R_inv = np.linalg.inv(settings.R)
        # the sampled measurement covariance: R read as an intensity unless "discrete"
        self.R_d = settings.R if settings.discretisation == "discrete" else settings.R / settings.dt
        #: the process noise and the prior of the whole state (nx, nx)
        Q, P0 = expand(np.asarray(settings.Q, dtype=float), np.asarray(settings.P0, dtype=float),
                       n, m, p, self.order, settings.dt, settings.discretisation == "discrete")
        self.Q, self.P0 = np.ascontiguousarray(Q), np.ascontiguousarray(P0)
        self._closed_form = is_closed_form(model)
        self.sqrt = settings.form == "sqrt"
        if self.sqrt:
            self._sqrt_factors()
            kernels = (eaob_step_sqrt_closed_form, eaob_step_sqrt)
        else:
            kernels = (eaob_step_closed_form, eaob_step)
        self._step = kernels[0] if self._closed_form else driver_for(kernels[1], model)

    @staticmethod
    def _bounds(settings: EaobSettings, p: int) -> tuple[Vector, Vector]:
        """``(lo, hi)`` (p,) of θ̂, ∓inf where none; θ̂(0) must lie within them."""
        out = []
        for name, value, none in (("theta_min", settings.theta_min, -np.inf),
                                  ("theta_max", settings.theta_max, np.inf)):
            if value is None:
                out.append(np.full(p, none))
                continue
            check_shapes("EaobSettings", **{name: (value, (p,))})
            out.append(np.array(value, dtype=float))
        lo, hi = out
        theta0 = np.asarray(settings.theta0, dtype=float)
        if np.isnan(lo).any() or np.isnan(hi).any() or np.any(lo > theta0) or np.any(
                hi < theta0):
            raise ValueError(f"EaobSettings: theta0 = {theta0} must lie within theta_min = "
                             f"{lo} and theta_max = {hi}")
        return lo, hi

    def _sqrt_factors(self) -> None:
        """The square-root form's constant factors: ``S0`` of ``P0``, ``R½`` of ``R_d`` (lower
        triangular) and ``B`` with ``B Bᵀ = Q`` (any square root: ``Q`` may be singular)."""
        try:
            self.S0: Matrix = np.linalg.cholesky(self.P0).astype(float)
        except np.linalg.LinAlgError:
            raise ValueError("EAOB form 'sqrt': P0 must be positive definite (it carries P0's "
                             "Cholesky factor; a frozen state needs form 'standard')") from None
        self.Rh: Matrix = np.linalg.cholesky(self.R_d).astype(float)
        lam, V = np.linalg.eigh(self.Q)
        self.B = np.ascontiguousarray(V * np.sqrt(np.clip(lam, 0.0, None)))

    @classmethod
    def from_scenario(cls, sc: Any, model: ManipulatorModel, side: str,
                      force_sign: float) -> ExtendedActiveObserver:
        """The EAOB of one side (``"master"``, ``"slave"``) as a scenario's ``eaob`` section
        says; its θ̂ starts at ``model.theta_scale`` times the true θ."""
        cfg = getattr(sc.eaob, side)
        settings = EaobSettings(
            Q=as_matrix(cfg.Q), R=as_matrix(cfg.R), P0=as_matrix(cfg.P0),
            theta0=sc.model.theta_scale * np.array(sc.robot.theta, dtype=float),
            f0=np.array(cfg.f0, dtype=float), dt=sc.dt, discretisation=sc.eaob.discretisation,
            substeps=sc.eaob.substeps, gate=gate_threshold(sc.eaob.gate, model.nq),
            order=sc.eaob.order, form=sc.eaob.form,
            theta_min=np.array(sc.eaob.theta_min, dtype=float) if sc.eaob.theta_min else None,
            theta_max=np.array(sc.eaob.theta_max, dtype=float) if sc.eaob.theta_max else None)
        return cls(model, settings, force_sign)

    @staticmethod
    def speed(sc: Any, s: float) -> dict[str, Any]:
        """`teleobs compare`'s tuning scalar: both sides' force process noise, the f entries of
        ``eaob.master.Q`` and ``eaob.slave.Q``, times ``s`` (the estimate is faster and noisier
        for ``s > 1``)."""
        return {f"eaob.{side}.Q": scaled_force_noise(getattr(sc.eaob, side).Q, sc, s)
                for side in ("master", "slave")}

    def split(self, x: Vector) -> tuple[Vector, Vector, Vector, Vector]:
        """``(q, v, f, θ)`` views of a state vector (the chain's derivatives left out)."""
        n, m = self.n, self.m
        return x[:n], x[n:2 * n], x[2 * n:2 * n + m], x[2 * n + m:2 * n + m + self.p]

    def _chain(self, x: Vector, fx: Vector, F: Matrix | None) -> None:
        """The force chain's rows of the drift ``fx`` and of ``F``: ``ḟ⁽ʲ⁾ = f⁽ʲ⁺¹⁾``."""
        idx = chain_states(self.n, self.m, self.p, self.order)
        for j in range(self.order - 1):
            fx[idx[j]] = x[idx[j + 1]]
            if F is not None:
                F[idx[j], idx[j + 1]] = 1.0

    def drift_and_jacobian(self, x: Vector, tau: Vector) -> tuple[Vector, Matrix]:
        """``f(x, T)`` of (17a) and its exact Jacobian ``F`` (19), dense (for the tests' oracle
        and the benchmark's filterpy peer; `step` never forms ``F``)."""
        n = self.n
        q, v, f, theta = self.split(x)
        d = self.model.force_dynamics_derivatives(q, v, tau, f, theta, self.force_sign)
        F = np.zeros((self.nx, self.nx))
        F[:n, n:2 * n] = np.eye(n)
        F[n:2 * n, :d.da_dx.shape[1]] = d.da_dx
        fx = np.zeros(self.nx)
        fx[:n] = v
        fx[n:2 * n] = d.a
        self._chain(x, fx, F)
        return fx, F

    def drift(self, x: Vector, tau: Vector) -> Vector:
        """``f(x, T)`` of (17a) by the model's forward dynamics (no derivatives)."""
        n = self.n
        q, v, f, theta = self.split(x)
        fx = np.zeros(self.nx)
        fx[:n] = v
        fx[n:2 * n] = self.model.force_forward_dynamics(q, v, tau, f, theta, self.force_sign)
        self._chain(x, fx, None)
        return fx

    def init(self, q0: Vector, v0: Vector, t0: float = 0.0) -> EaobState:
        """Prior at ``t0``: ``x̂ = [q0, v0, f0, θ0, 0 …]`` (the force's derivatives 0),
        ``P = P0``."""
        st = self.settings
        chain = np.zeros((self.order - 1) * self.m)
        x = np.concatenate((q0, v0, st.f0, st.theta0, chain)).astype(float)
        if self.sqrt:
            return EaobState(t0, x, self.P0.copy(), self.S0.copy())
        return EaobState(t0, x, self.P0.copy())

    def step(self, state: EaobState, meas: Measurement) -> tuple[EaobState, ForceEstimate]:
        """Predict from ``state.t`` to ``meas.t`` under ``meas.tau``, then use ``meas.q``
        (`eaob_kernels.eaob_step`). A missing sample (any non-finite entry) or one whose
        normalised innovation squared exceeds ``settings.gate`` is not used: the step predicts
        only. A θ̂ outside ``settings.theta_min``, ``theta_max`` is projected onto them."""
        st = self.settings
        x = np.array(state.x, dtype=float)  # new, contiguous: the driver works in place
        # the square-root form works on S (from P if the state has none), the standard on P
        if self.sqrt:
            P = np.array(np.linalg.cholesky(state.P) if state.S is None else state.S,
                         dtype=float)
        else:
            P = np.array(state.P, dtype=float)
        tau = np.ascontiguousarray(meas.tau, dtype=float)
        y = np.ascontiguousarray(meas.q, dtype=float)
        args = (self.model.params, x, P, float(meas.t - state.t), tau, y, self.force_sign)
        noise = (self.Q, self.B, self.Rh) if self.sqrt else (self.Q,)
        tail = (*noise, self.R_d, self.R_inv, self.code, int(st.substeps), float(st.gate),
                self.theta_min, self.theta_max)
        if self._closed_form:
            sample = self._step(*args, self.order, *tail)
        else:
            work = sqrt_work if self.sqrt else eaob_work
            sample = self._step(*args, self.n, self.m, self.nx, self.order, *tail,
                                work(self.n, self.nx))
        if self.sqrt:
            PP = P @ P.T
            new = EaobState(meas.t, x, 0.5 * (PP + PP.T), P)
        else:
            new = EaobState(meas.t, x, P)
        return new, self.estimate(x, tau, int(sample))

    def estimate(self, x: Vector, tau: Vector, sample: int = USED) -> ForceEstimate:
        """The named estimate of state ``x``; ``a`` is the model acceleration under ``tau``;
        ``sample`` what became of the measurement (`ForceEstimate`)."""
        # one copy, so that the estimate shares no memory with the state
        q, v, f, theta = self.split(x.copy())
        a = self.model.force_forward_dynamics(q, v, tau, f, theta, self.force_sign)
        return ForceEstimate(q=q, v=v, a=a, f=f, theta=theta, sample=sample)


__all__ = ["DISCRETISATIONS", "FORMS", "EaobSettings", "EaobState", "ExtendedActiveObserver",
           "gate_threshold"]
