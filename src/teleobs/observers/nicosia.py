r"""The Nicosia observer, Section 4.2.2, eqs. (20)-(21), with a nominal (non-adapted) model.

State ``(q̂, v̂)``; ``e = y − q̂`` with ``y`` the measured position::

    q̂̇ = v̂ + K1 e                                                   (20a)
    v̂̇ = M(q̂,θ)⁻¹ (T − C(q̂,v̂,θ) v̂ − g(q̂,θ) + K2 e)                (20b)
    f̂ = s J(q̂)⁻ᵀ K2 e,   s = +1 (master, f̂_h), −1 (slave, f̂_e)      (21)

(20) is integrated between samples by RK4 with the newest sample held, like the EAOB's
Kalman–Bucy form. ``g`` is added to (20b) so the observer also holds in a vertical plane.

``J⁻ᵀ`` at singular configurations
    The paper starts both arms at ``q = 0``, where ``det J = l1 l2 sin q2 = 0``. (21) is solved
    by the map every torque observer shares (`cartesian`: damped least squares by default,
    ``cartesian.map``, ``cartesian.singular_threshold``, ``cartesian.damping``).

Only the estimate of the force uses ``J⁻ᵀ``; the EAOB needs ``Jᵀ`` alone.

The equations are the drivers `nicosia_step`, `nicosia_estimate` and the kernel
`damped_inverse_transpose`, which the compiled loop calls too.

Bias at rest
    With the arm at rest, (20) settles where ``v̂ = −K1 e`` (a phantom velocity) and
    ``K2 e = −T + C(q̂, v̂) v̂``: the Coriolis term of the phantom velocity biases ``f̂`` by an
    amount quadratic in the force (``tests/observers/test_nicosia.py`` checks this fixed point).
    That is (20) as printed, kept as the paper's baseline.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._jit import njit
from .._linalg import mv
from .._types import Matrix, Vector, as_matrix, check_shapes
from ..model import ManipulatorModel, driver_for
from ..model.planar2r_kernels import forward_dynamics, jacobian
from ..plant.integrators import NODES, rk4_combine, rk4_point
from .base import ForceEstimate, Measurement, usable_sample
from .cartesian import damped_inverse_transpose, map_settings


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


@njit
def nicosia_work(n, m):
    """Scratch arrays of `nicosia_step` and `nicosia_estimate`."""
    return (np.empty((4, 2 * n)), np.empty(2 * n), np.empty(n), np.empty(n), np.empty((m, n)))


@njit
def nicosia_step(model, x, dt, tau, y, K1, K2, theta, substeps, work, n):
    """Integrate (20) over ``dt`` in place on ``x = [q̂, v̂]`` (2n,), the sample ``y`` and the
    torque ``tau`` held (RK4, ``substeps`` steps); ``n`` joints."""
    K, xs, e, b, _ = work
    if dt > 0.0:
        h = dt / substeps
        for _ in range(substeps):
            for s in range(4):
                p = x
                if s:
                    rk4_point(x, K[s - 1], NODES[s] * h, xs, 2 * n)
                    p = xs
                for i in range(n):
                    e[i] = y[i] - p[i]
                # (20a) q̂̇ = v̂ + K1 e
                mv(K1, e, K[s, :n], n, n)
                for i in range(n):
                    K[s, i] = p[n + i] + K[s, i]
                # (20b) v̂̇ = M⁻¹ (T − C v̂ − g + K2 e)
                mv(K2, e, b, n, n)
                for i in range(n):
                    b[i] = tau[i] + b[i]
                forward_dynamics(model, p[:n], p[n:], b, theta, K[s, n:])
            rk4_combine(x, K, h, 2 * n)


@njit
def nicosia_estimate(model, x, tau, y, K2, theta, sign, threshold, damping, work, f, a, n, m):
    """(21) ``f̂ = s J(q̂)⁻ᵀ K2 e`` into ``f`` and the model acceleration of (20b) into ``a``,
    at ``x = [q̂, v̂]``, ``e = y − q̂``; ``n`` joints, ``m`` task axes."""
    _, _, e, b, J = work
    for i in range(n):
        e[i] = y[i] - x[i]
    mv(K2, e, b, n, n)
    jacobian(model, x[:n], J)
    damped_inverse_transpose(J, b, threshold, damping, f)
    for i in range(m):
        f[i] = sign * f[i]
    for i in range(n):
        b[i] = tau[i] + b[i]
    forward_dynamics(model, x[:n], x[n:], b, theta, a)


class NicosiaObserver:
    """Nicosia observer on one arm (module docstring). Inputs: `Measurement`; outputs:
    `ForceEstimate` (``theta`` is the fixed nominal one); state: `NicosiaState`."""

    #: θ is the nominal one: ``ForceEstimate.theta`` is not an estimate
    estimates_theta = False

    def __init__(self, model: ManipulatorModel, settings: NicosiaSettings, force_sign: float):
        self.model = model
        self.settings = settings
        self.force_sign = float(force_sign)
        n = model.nq
        check_shapes("NicosiaSettings", K1=(settings.K1, (n, n)), K2=(settings.K2, (n, n)),
                     theta=(settings.theta, (model.n_theta,)))
        self._step = driver_for(nicosia_step, model)
        self._estimate = driver_for(nicosia_estimate, model)
        self._K1 = np.ascontiguousarray(settings.K1, dtype=float)
        self._K2 = np.ascontiguousarray(settings.K2, dtype=float)
        self._theta = np.ascontiguousarray(settings.theta, dtype=float)

    @staticmethod
    def speed(sc: Any, s: float) -> dict[str, Any]:
        """`teleobs compare`'s tuning scalar: both sides' ``K1`` times ``s`` and ``K2`` times
        ``s²``; the poles of the error of (20) move by the factor ``s``."""
        out: dict[str, Any] = {}
        for side in ("master", "slave"):
            g = getattr(sc.nicosia, side)
            out[f"nicosia.{side}.K1"] = [float(k) * s for k in g.K1]
            out[f"nicosia.{side}.K2"] = [float(k) * s * s for k in g.K2]
        return out

    @classmethod
    def from_scenario(cls, sc: Any, model: ManipulatorModel, side: str,
                      force_sign: float) -> NicosiaObserver:
        """The Nicosia observer of one side as a scenario's ``nicosia`` section says; its
        nominal θ is ``model.theta_scale`` times the true θ."""
        cfg = getattr(sc.nicosia, side)
        settings = NicosiaSettings(
            K1=as_matrix(cfg.K1), K2=as_matrix(cfg.K2),
            theta=sc.model.theta_scale * np.array(sc.robot.theta, dtype=float), dt=sc.dt,
            substeps=sc.nicosia.substeps, **map_settings(sc.cartesian))
        return cls(model, settings, force_sign)

    def init(self, q0: Vector, v0: Vector, t0: float = 0.0) -> NicosiaState:
        """Start at the given positions and velocities."""
        return NicosiaState(t0, np.array(q0, dtype=float), np.array(v0, dtype=float),
                            np.array(q0, dtype=float))

    def step(self, state: NicosiaState, meas: Measurement) -> tuple[NicosiaState, ForceEstimate]:
        """Integrate (20) from ``state.t`` to ``meas.t`` with ``meas.q`` held, then (21).

        A missing sample (any non-finite entry) is replaced by the last usable one: (20) has no
        separate prediction, so holding the sample is its predict-only step. No gate: Nicosia
        has no innovation covariance to test against.
        """
        st, model = self.settings, self.model
        n, m = model.nq, model.n_task
        y, sample = usable_sample(meas, state.y)
        tau = np.ascontiguousarray(meas.tau, dtype=float)
        x = np.concatenate((state.q, state.v)).astype(float)
        work = nicosia_work(n, m)
        self._step(model.params, x, float(meas.t - state.t), tau, y, self._K1, self._K2,
                   self._theta, int(st.substeps), work, n)
        f, a = np.empty(m), np.empty(n)
        self._estimate(model.params, x, tau, y, self._K2, self._theta, self.force_sign,
                       float(st.singular_threshold), float(st.damping), work, f, a, n, m)
        est = ForceEstimate(q=x[:n].copy(), v=x[n:].copy(), a=a, f=f, theta=self._theta.copy(),
                            sample=sample)
        return NicosiaState(meas.t, x[:n].copy(), x[n:].copy(), np.array(y, dtype=float)), est


__all__ = ["NicosiaObserver", "NicosiaSettings", "NicosiaState", "damped_inverse_transpose"]
