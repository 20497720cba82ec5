r"""The generalized-momentum observer (De Luca and Mattone 2003; Haddadin, De Luca and
Albu-Schäffer, T-RO 33(6), 2017), the standard external-torque estimator of torque-controlled
arms, here fed by position samples alone.

With ``p = M(q) v`` the arm's momentum obeys ``ṗ = τ + τ_ext + C(q, v)ᵀ v − g(q)``
(``Ṁ = C + Cᵀ``), so no acceleration is needed. Over one sample interval of length ``h`` the
external torque's mean is measured as::

    ū = (p₊ − p)/h − (1/h)∫τ dt − ½ (d + d₊),     d = Cᵀ v − g   (`momentum_drift`)

(the trapezoid for the configuration terms, the torque's own integral), and filtered:

- order 1: ``r = ω/(s + ω) τ_ext``, exactly discretised for ``ū`` held over the interval,
  ``r₊ = a r + (1 − a) ū``, ``a = e^{−ωh}`` (``"euler"``: ``r₊ = r + ωh (ū − r)``);
- order 2: ``r = ω²/(s + ω)² τ_ext``, a critically damped chain ``ẋ = ω(ū − x)``,
  ``ṙ = ω(x − r)``: ``r₊ = a r + (1 − a) ū + ωh a (x − ū)``, ``x₊ = a x + (1 − a) ū``
  (Haddadin et al.'s second-order observer with its two gains ``2ω`` and ``ω/2``).

A step's t50 is ``ln 2/ω`` (order 1) and ``1.6783/ω`` (order 2). ``f̂ = s J(q)⁻ᵀ r`` as the ESO
(damped near singularities, `eso.eso_estimate`).

The velocity is the problem with q only (``velocity_source``):

- ``"difference"``: ``q`` is the sample itself and ``v`` its backward difference low-passed
  at ``velocity_cutoff`` (``v₊ = b v + (1 − b) Δy/h``, ``b = e^{−ω_v h}``); a missing sample
  skips the update (the next interval is longer, the torque's integral kept);
- ``"nicosia"``, ``"eso"``, ``"eaob"``: that observer's ``q̂, v̂`` (it runs alongside, with its
  own scenario section and its own handling of missing samples).

The nominal θ is not adapted. The equations are `momentum_drift` (the model's), the driver
`momentum_step` and `velocity_difference`; the compiled loop calls them too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import njit
from .._linalg import all_finite
from .._types import Vector, check_shapes
from ..model import ManipulatorModel, driver_for
from ..model.planar2r_kernels import inverse_dynamics, momentum_drift
from .base import MISSING, USED, ForceEstimate, Measurement
from .cartesian import map_settings
from .eso import eso_estimate, eso_work

#: the filter's orders
ORDERS = (1, 2)
#: how the filter is discretised: exact for a torque held over the interval, or Euler
DISCRETISATIONS = ("exact", "euler")
#: where the velocity comes from (module docstring); the others are registered observers
SOURCES = ("difference", "nicosia", "eso", "eaob")
#: t50 of a step at rest, times ω, per order (ln 2; the root of 1 − (1 + x) e^{−x} = ½)
T50_TIMES_OMEGA = {1: math.log(2.0), 2: 1.6783470}


@dataclass(frozen=True, slots=True)
class MomentumSettings:
    """Per-joint gain ``K`` ω (1/s), (n,); filter ``order``; nominal ``theta`` (p,); ``dt``
    (s); ``discretisation`` (`DISCRETISATIONS`); ``velocity_source`` (`SOURCES`; here
    ``"difference"``, which needs no source observer; a scenario's default is ``"eso"``) and,
    for ``"difference"``, ``velocity_cutoff`` ω_v (rad/s); the damped ``J⁻ᵀ``'s
    ``singular_threshold`` and ``damping`` (m)."""

    K: Vector
    order: int
    theta: Vector
    dt: float = 1e-3
    discretisation: str = "exact"
    velocity_source: str = "difference"
    velocity_cutoff: float = 50.0
    singular_threshold: float = 0.05
    damping: float = 0.05


@dataclass(frozen=True, slots=True)
class MomentumState:
    """Time ``t`` of the last usable sample and ``t_seen`` of the last sample (s); ``r``
    (2n,) the filter ``[r, x]``; ``pd`` (2n,) ``[p, d]`` at the last usable sample; ``qv``
    (2n,) the ``[q, v]`` used there; ``acc`` (n,) ``∫τ dt`` since it (N·m·s); ``inner`` the
    velocity source's state (None: difference)."""

    t: float
    t_seen: float
    r: Vector
    pd: Vector
    qv: Vector
    acc: Vector
    inner: Any = None

    @property
    def P(self) -> Any:
        """The velocity source's covariance, if it has one (the EAOB's): the engines' health
        checks look at it."""
        return getattr(self.inner, "P", None)


@njit
def momentum_work(n, m):
    """Scratch arrays of `momentum_step` and of the estimate (`eso.eso_work`'s, order 1)."""
    return np.zeros(n), np.empty(n), np.empty(n), eso_work(n, m, 1), np.zeros(3 * n)


@njit
def momentum_at(model, q, v, theta, pd, work, n):
    """``pd = [M(q) v, C(q, v)ᵀ v − g(q)]`` (2n,): the momentum (as ``ID(q, 0, v) − ID(q, 0, 0)``)
    and the configuration terms of its rate."""
    zero, g, p = work[0], work[1], work[2]
    inverse_dynamics(model, q, zero, v, theta, p)
    inverse_dynamics(model, q, zero, zero, theta, g)
    for i in range(n):
        pd[i] = p[i] - g[i]
    momentum_drift(model, q, v, theta, pd[n:])


@njit
def momentum_step(model, r, pd, h, acc, q, v, K, theta, order, exact, work, n):
    """The filter (module docstring) over an interval of ``h`` s ending at ``(q, v)``, the
    torque's integral over it ``acc`` (n,): ``r`` (2n,) ``[r, x]`` and ``pd`` (2n,) ``[p, d]``
    in place (``pd`` from the interval's start to its end). ``h = 0``: ``pd`` only."""
    old = work[4]
    for i in range(2 * n):
        old[i] = pd[i]
    momentum_at(model, q, v, theta, pd, work, n)
    if h <= 0.0:
        return
    for i in range(n):
        # ū: the interval's mean external torque by the momentum balance
        u = (pd[i] - old[i] - acc[i]) / h - 0.5 * (old[n + i] + pd[n + i])
        kh = K[i] * h
        a = math.exp(-kh)
        if order == 1:
            r[i] = a * r[i] + (1.0 - a) * u if exact else r[i] + kh * (u - r[i])
        elif exact:
            x = r[n + i]
            r[i] = a * r[i] + (1.0 - a) * u + kh * a * (x - u)
            r[n + i] = a * x + (1.0 - a) * u
        else:
            x = r[n + i]
            r[i] = r[i] + kh * (x - r[i])
            r[n + i] = x + kh * (u - x)


@njit
def velocity_difference(qv, y, h, cutoff, n):
    """``qv = [y, b v + (1 − b) (y − q)/h]`` in place, ``b = e^{−ω_v h}`` (``h = 0``: ``q``
    only)."""
    b = math.exp(-cutoff * h)
    for i in range(n):
        if h > 0.0:
            qv[n + i] = b * qv[n + i] + (1.0 - b) * (y[i] - qv[i]) / h
        qv[i] = y[i]


class MomentumObserver:
    """The momentum observer on one arm (module docstring). Inputs: `Measurement`; outputs:
    `ForceEstimate` (``theta`` the fixed nominal one); state: `MomentumState`."""

    #: θ is the nominal one: ``ForceEstimate.theta`` is not an estimate
    estimates_theta = False

    def __init__(self, model: ManipulatorModel, settings: MomentumSettings, force_sign: float,
                 source: Any = None):
        """``source``: the observer whose ``q̂, v̂`` feed the filter (``velocity_source`` other
        than ``"difference"``), built on its own model instance."""
        self.model = model
        self.settings = settings
        self.force_sign = float(force_sign)
        n = model.nq
        for name, value, allowed in (("order", settings.order, ORDERS),
                                     ("discretisation", settings.discretisation,
                                      DISCRETISATIONS),
                                     ("velocity_source", settings.velocity_source, SOURCES)):
            if value not in allowed:
                raise ValueError(f"MomentumSettings.{name} = {value!r}: expected one of "
                                 f"{allowed}")
        if (source is None) != (settings.velocity_source == "difference"):
            raise ValueError(f"MomentumObserver: velocity_source = "
                             f"{settings.velocity_source!r} needs "
                             f"{'no' if source is None else 'a'} source observer")
        check_shapes("MomentumSettings", K=(settings.K, (n,)),
                     theta=(settings.theta, (model.n_theta,)))
        self.source = source
        self._step = driver_for(momentum_step, model)
        self._at = driver_for(momentum_at, model)
        self._estimate = driver_for(eso_estimate, model)
        self._K = np.ascontiguousarray(settings.K, dtype=float)
        self._theta = np.ascontiguousarray(settings.theta, dtype=float)

    @staticmethod
    def speed(sc: Any, s: float) -> dict[str, Any]:
        """`teleobs compare`'s tuning scalar: ``momentum.gain`` times ``s`` (the velocity
        source keeps its own tuning)."""
        return {"momentum.gain": float(sc.momentum.gain) * s}

    @classmethod
    def from_scenario(cls, sc: Any, model: ManipulatorModel, side: str,
                      force_sign: float) -> MomentumObserver:
        """The observer of one side as a scenario's ``momentum`` section says, nominal θ
        (``model.theta_scale`` times the true θ); a velocity source built from its own
        section."""
        from . import OBSERVERS

        cfg = sc.momentum
        n = model.nq
        settings = MomentumSettings(
            K=np.full(n, float(cfg.gain)), order=cfg.order,
            theta=sc.model.theta_scale * np.array(sc.robot.theta, dtype=float), dt=sc.dt,
            discretisation=cfg.discretisation, velocity_source=cfg.velocity_source,
            velocity_cutoff=cfg.velocity_cutoff,
            **map_settings(sc.cartesian))
        source = (None if cfg.velocity_source == "difference" else
                  OBSERVERS[cfg.velocity_source].from_scenario(sc, model.instance(), side,
                                                               force_sign))
        return cls(model, settings, force_sign, source)

    def init(self, q0: Vector, v0: Vector, t0: float = 0.0) -> MomentumState:
        """Start at the given positions and velocities, no external torque."""
        n = self.model.nq
        qv = np.concatenate([np.asarray(q0, dtype=float), np.asarray(v0, dtype=float)])
        pd = np.empty(2 * n)
        self._at(self.model.params, qv[:n], qv[n:], self._theta, pd,
                 momentum_work(n, self.model.n_task), n)
        inner = None if self.source is None else self.source.init(q0, v0, t0)
        return MomentumState(t0, t0, np.zeros(2 * n), pd, qv, np.zeros(n), inner)

    def step(self, state: MomentumState,
             meas: Measurement) -> tuple[MomentumState, ForceEstimate]:
        """The velocity source's step, then the filter over the interval since the last
        usable sample. A missing sample (difference source) only adds to the torque's
        integral: the estimate is held."""
        st, model = self.settings, self.model
        n, m = model.nq, model.n_task
        tau = np.ascontiguousarray(meas.tau, dtype=float)
        dt = float(meas.t - state.t)
        # ∫τ dt: the torque held over the period that ends at this sample
        acc = state.acc + tau * float(meas.t - state.t_seen)
        inner = state.inner
        qv = state.qv.copy()
        if self.source is None:
            y = np.ascontiguousarray(meas.q, dtype=float)
            sample = USED if all_finite(y, n) else MISSING
            if sample == USED:
                velocity_difference(qv, y, dt, float(st.velocity_cutoff), n)
        else:
            inner, est = self.source.step(state.inner, meas)
            qv[:n], qv[n:] = est.q, est.v
            sample = est.sample
        r, pd = state.r.copy(), state.pd.copy()
        work = momentum_work(n, m)
        if self.source is not None or sample == USED:
            self._step(model.params, r, pd, dt, acc, qv[:n], qv[n:], self._K, self._theta,
                       int(st.order), st.discretisation == "exact", work, n)
            new = MomentumState(meas.t, meas.t, r, pd, qv, np.zeros(n), inner)
        else:
            new = MomentumState(state.t, meas.t, r, pd, qv, acc, inner)
        f, a = np.empty(m), np.empty(n)
        z = np.concatenate([qv, r[:n]])
        self._estimate(model.params, z, tau, self._theta, self.force_sign,
                       float(st.singular_threshold), float(st.damping), work[3], f, a, n, m)
        est = ForceEstimate(q=qv[:n].copy(), v=qv[n:].copy(), a=a, f=f,
                            theta=self._theta.copy(), sample=sample)
        return new, est


__all__ = ["DISCRETISATIONS", "ORDERS", "SOURCES", "T50_TIMES_OMEGA", "MomentumObserver",
           "MomentumSettings", "MomentumState", "momentum_at", "momentum_step",
           "momentum_work", "velocity_difference"]
